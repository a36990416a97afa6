#!/usr/bin/env bash
# One case of scripts/check_skips.py: run_case.sh SCRIPT EXPECTED_RC PATTERN JUNIT ALLOWED
# Passes when the script exits EXPECTED_RC and its output matches PATTERN (grep -E).
set -u
script=$1 expected=$2 pattern=$3 junit=$4 allowed=$5
out=$(python3 "$script" "$junit" "$allowed" 2>&1)
rc=$?
echo "$out"
if [ "$rc" -ne "$expected" ]; then echo "run_case: exit $rc, expected $expected" >&2; exit 1; fi
if ! grep -qE -- "$pattern" <<<"$out"; then echo "run_case: output does not match: $pattern" >&2; exit 1; fi
