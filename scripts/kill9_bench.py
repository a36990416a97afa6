#!/usr/bin/env python3
"""kill -9 at seeded random moments of `viewsphere replay` and `viewsphere capture`.

For each trial a fresh session is recorded from a small synthetic input (a
replayed folder of 320x240 JPEGs; the synthetic camera), the process group is
sent SIGKILL after a seeded random delay, and then
  1. the session is re-opened and checked (`viewsphere session info --json`),
  2. it is resumed (`viewsphere resume --no-colmap`) and checked again,
and every shot the killed run printed as saved ("shot N saved shots/NNNN.jpg",
complete lines on the run's terminal only: a line cut by the kill was never
shown) must be in the session, unchanged (session info verifies size and
checksum), after both.

  scripts/kill9_bench.py [--viewsphere build/viewsphere] [--trials 100] [--seed 1]
                         [--modes replay,capture] [--resume-every 10] [--keep DIR]

Prints per mode: kills (during the run / after it ended), sessions that
re-open, sessions that resume, shots printed as saved, shots lost. Exits 1 when
any session fails to re-open or resume, or any printed shot is lost.
See docs/benchmarks.md.
"""
import argparse
import json
import os
import pty
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time

SAVED = re.compile(r"^shot \d+(/\d+)? saved (shots/\d+\.jpg)")
SYNTHETIC = "synthetic:textured?width=320&height=240&msaa=1"
SHOTS = 6
CAPTURE_RESUME_S = 6.0  # a resumed capture runs this long before Ctrl-C


def printed_saved(data):
    """Shot files named in complete "saved" lines of what a run printed."""
    lines = data.decode("utf-8", "replace").split("\n")[:-1]  # the last piece has no newline: cut by the kill
    return {m.group(2) for m in (SAVED.search(line.strip("\r")) for line in lines) if m}


def start_on_terminal(argv):
    """Starts `argv` with stdout and stderr on a pseudo-terminal, as a user runs it (line-buffered
    output: what the terminal shows is what was printed), in a process group of its own.
    Returns the child and a function that collects its output once it has ended."""
    master, slave = pty.openpty()
    child = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=slave, stderr=slave, start_new_session=True)
    os.close(slave)
    chunks = []

    def read():
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:  # EIO: every writer has closed the terminal
                break
            if not data:
                break
            chunks.append(data)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()

    def collect():
        reader.join(timeout=30)
        os.close(master)
        return b"".join(chunks)

    return child, collect


def run(argv, timeout):
    return subprocess.run(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, timeout=timeout,
                          start_new_session=True)


def session_info(exe, session):
    """(reopens, shot files) from `session info --json`; (None, set()) when there is no session yet."""
    if not os.path.exists(os.path.join(session, "session.json")):
        return None, set()
    r = run([exe, "session", "info", session, "--json"], 60)
    try:
        j = json.loads(r.stdout)
    except ValueError:
        return False, set()
    return r.returncode == 0 and j.get("ok") is True, {s["file"] for s in j.get("shots", [])}


def record_argv(exe, mode, walk, session):
    if mode == "replay":
        return [exe, "replay", walk, "--session", session, "--camera-params", "PINHOLE 280,280,160,120",
                "--no-colmap"]
    return [exe, "capture", "--camera", SYNTHETIC, "--session", session, "--count", str(SHOTS), "--interval",
            "0.05", "--no-colmap"]


def resume(exe, mode, session):
    """Resumes a killed session; (exit code, output). A resumed replay ends with its folder; a resumed
    capture goes on with its camera until stopped, so it is stopped as a user does, with Ctrl-C
    (SIGINT), once it has caught up and taken a shot or two."""
    argv = [exe, "resume", session, "--no-colmap"]
    if mode == "replay":
        r = run(argv, 300)
        return r.returncode, r.stderr
    child, collect = start_on_terminal(argv)
    deadline = time.monotonic() + CAPTURE_RESUME_S
    while time.monotonic() < deadline and child.poll() is None:
        time.sleep(0.1)
    if child.poll() is None:
        os.killpg(child.pid, signal.SIGINT)
    try:
        code = child.wait(timeout=120)
    except subprocess.TimeoutExpired:
        os.killpg(child.pid, signal.SIGKILL)
        code = child.wait()
        return code, b"resume ignored Ctrl-C for 120 s: " + collect()
    return code, collect()


def main():
    here = os.path.dirname(os.path.abspath(__file__))
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--viewsphere", default=os.path.join(here, "..", "build", "viewsphere"))
    parser.add_argument("--trials", type=int, default=100, help="kills per mode")
    parser.add_argument("--seed", type=int, default=1, help="seed of the kill moments")
    parser.add_argument("--modes", default="replay,capture")
    parser.add_argument("--resume-every", type=int, default=10,
                        help="also resume every k-th killed session (1: all; resuming re-runs the SfM)")
    parser.add_argument("--keep", help="work in DIR and keep it (default: a temporary folder, removed)")
    args = parser.parse_args()
    exe = os.path.abspath(args.viewsphere)
    if not os.access(exe, os.X_OK):
        sys.exit(f"kill9_bench: {exe} is not an executable; build the viewsphere target or pass --viewsphere")
    work = args.keep or tempfile.mkdtemp(prefix="vs_kill9_")
    os.makedirs(work, exist_ok=True)
    rng = random.Random(args.seed)
    failed = False
    try:
        # The replayed folder: shots of the synthetic camera.
        source = os.path.join(work, "source")
        shutil.rmtree(source, ignore_errors=True)
        run([exe, "capture", "--camera", SYNTHETIC, "--session", source, "--count", str(SHOTS), "--interval", "0",
             "--no-colmap"], 300)
        walk = os.path.join(source, "shots")
        if len([n for n in os.listdir(walk) if n.endswith(".jpg")]) != SHOTS:
            sys.exit(f"kill9_bench: making the replay input in {walk} failed")
        for mode in args.modes.split(","):
            # The whole uninterrupted run sets the range of the kill moments.
            probe = os.path.join(work, f"{mode}_probe")
            shutil.rmtree(probe, ignore_errors=True)
            t0 = time.monotonic()
            run(record_argv(exe, mode, walk, probe), 300)
            full_s = time.monotonic() - t0
            kills_mid = kills_after = reopened = resumed = resume_tried = printed_total = lost = 0
            failures = []
            for trial in range(args.trials):
                delay = rng.uniform(0.0, full_s)
                session = os.path.join(work, f"{mode}_{trial:03d}")
                shutil.rmtree(session, ignore_errors=True)
                child, collect = start_on_terminal(record_argv(exe, mode, walk, session))
                time.sleep(delay)
                try:
                    os.killpg(child.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                code = child.wait()
                output = collect()
                if code == -signal.SIGKILL:
                    kills_mid += 1
                else:
                    kills_after += 1
                printed = printed_saved(output)
                printed_total += len(printed)
                ok, files = session_info(exe, session)
                if ok is None:  # killed before the session existed
                    if printed:
                        failures.append(f"{session}: no session, but {sorted(printed)} were printed as saved")
                        lost += len(printed)
                    else:
                        reopened += 1
                        resumed += 1
                        resume_tried += 1
                    continue
                missing = printed - files
                if ok:
                    reopened += 1
                else:
                    failures.append(f"{session}: does not re-open after the kill at {delay:.2f} s")
                if trial % args.resume_every == 0:
                    resume_tried += 1
                    code, err = resume(exe, mode, session)
                    ok_after, files_after = session_info(exe, session)
                    # A resume may fail for the SfM (a static camera registers nothing), never for the session.
                    damaged = code == 4 or b"being written" in err
                    if ok_after and not damaged:
                        resumed += 1
                    else:
                        failures.append(f"{session}: resume exit {code}: "
                                        f"{err.decode('utf-8', 'replace')[-300:]}")
                    missing |= printed - files_after
                if missing:
                    failures.append(f"{session}: printed as saved but lost: {sorted(missing)}")
                    lost += len(missing)
            print(f"{mode}: {args.trials} kills in [0, {full_s:.2f}] s (seed {args.seed}): "
                  f"{kills_mid} during the run, {kills_after} after it ended; "
                  f"re-open {reopened}/{args.trials}, resume {resumed}/{resume_tried}; "
                  f"shots printed as saved {printed_total}, lost {lost}")
            for f in failures:
                print("  FAIL " + f)
            failed = failed or bool(failures)
    finally:
        if not args.keep:
            shutil.rmtree(work, ignore_errors=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
