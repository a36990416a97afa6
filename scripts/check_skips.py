#!/usr/bin/env python3
"""Fails when ctest skipped a test that is not on the reviewed list.

ctest counts a skipped test as passed, and GoogleTest reports every test of a
suite whose SetUpTestSuite failed as SKIPPED. This reads ctest's JUnit file
and exits 1 when a test did not run unless tests/allowed_skips.txt names it
(with its reason) and it was not a set-up failure.

  check_skips.py CTEST_JUNIT.xml tests/allowed_skips.txt
"""
import re
import sys
import xml.etree.ElementTree as ET


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__.strip(), file=sys.stderr)
        return 2
    junit, allowed_path = sys.argv[1], sys.argv[2]
    allowed = {}
    with open(allowed_path, encoding="utf-8") as f:
        for line in f:
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            name, _, reason = line.partition(" ")
            if not reason.strip():
                print(f"check_skips: {allowed_path}: '{name}' has no reason", file=sys.stderr)
                return 2
            allowed[name] = reason.strip()
    try:
        root = ET.parse(junit).getroot()
    except (OSError, ET.ParseError) as e:
        print(f"check_skips: cannot read ctest's JUnit file {junit}: {e}", file=sys.stderr)
        return 2
    bad = []
    listed = []
    total = 0
    for case in root.iter("testcase"):
        total += 1
        if case.get("status") != "notrun":
            continue
        name = case.get("name", "?")
        out = case.findtext("system-out") or ""
        setup_failed = re.search(r"FAILED TEST SUITE|SetUpTestSuite or TearDownTestSuite", out)
        if setup_failed:
            bad.append(f"{name}: its suite's set-up failed (GoogleTest reports that as SKIPPED)")
        elif name in allowed:
            listed.append(f"{name}: {allowed[name]}")
        else:
            reason = ""
            m = re.search(r": Skipped\n(.*)\n", out)
            if m and m.group(1).strip():
                reason = f" ({m.group(1).strip()})"
            bad.append(f"{name}: skipped{reason}, and tests/allowed_skips.txt does not list it")
    if total == 0:
        print(f"check_skips: {junit} lists no test", file=sys.stderr)
        return 1
    for line in listed:
        print(f"check_skips: allowed skip {line}")
    for line in bad:
        print(f"check_skips: FAIL {line}", file=sys.stderr)
    if bad:
        print(f"check_skips: {len(bad)} test(s) did not run; a skip is a failure here", file=sys.stderr)
        return 1
    print(f"check_skips: {total} tests, {len(listed)} allowed skips, no other test skipped")
    return 0


if __name__ == "__main__":
    sys.exit(main())
