"""Run the whole test suite N times in a row while other processes keep every core busy (``make stress``).

A flaky test is a bug: this finds the ones that fail only when the host is
loaded, as a shared lab PC or a CI runner is. Each run is the README's test
command (``pytest``) with a wall-clock limit; a run that outlives it is a hang.
The load is one busy-looping process per core, at normal priority. At the end
it prints one line per run and every test that failed, with how often, and
exits 1 if anything failed or hung.

    python tests/stress.py --runs 20              # what make stress runs
    python tests/stress.py --runs 3 -- tests/bus  # a part of the suite; arguments after -- go to pytest
"""

from __future__ import annotations

import argparse
import collections
import multiprocessing
import os
import re
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
FAILED = re.compile(
    r"^(?:(\S+::\S+) (?:FAILED|ERROR)\b|\[gw\d+\] \[ *\d+%\] (?:FAILED|ERROR) (\S+::\S+))"
    r"|worker 'gw\d+' crashed while running '(\S+)'",
    re.M,
)
"""A failing test's verbose line, printed when it fails (pytest's, or a pytest-xdist worker's; a crashed worker
names the test it ran): a run killed at its limit still names its failures."""
SUMMARY = re.compile(r"^=+ (.*(?:passed|failed|error).*) in [\d.]+s", re.M)


def _spin() -> None:
    while True:
        pass


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--runs", type=int, default=20, metavar="N", help="whole-suite runs (default 20)")
    parser.add_argument(
        "--load", type=int, default=os.cpu_count() or 1, metavar="P", help="busy processes beside the suite (default: one per core)"
    )
    parser.add_argument(
        "--limit",
        type=float,
        default=7200.0,
        metavar="S",
        help="a run longer than this is a hang, seconds (default 7200: a backstop; each test has its own deadline)",
    )
    parser.add_argument(
        "--log-dir",
        type=Path,
        default=ROOT / ".teleassist" / "stress",
        metavar="DIR",
        help="each run's output (default .teleassist/stress)",
    )
    parser.add_argument("pytest_args", nargs="*", help="arguments for pytest (after --)")
    args = parser.parse_args(argv)
    args.log_dir.mkdir(parents=True, exist_ok=True)
    spinners = [multiprocessing.Process(target=_spin, daemon=True) for _ in range(args.load)]
    for p in spinners:
        p.start()
    failures: collections.Counter[str] = collections.Counter()
    bad_runs = 0
    try:
        for run in range(1, args.runs + 1):
            log = args.log_dir / f"run-{run:02d}.log"
            t0 = time.monotonic()
            cmd = [sys.executable, "-m", "pytest", "-v", "-p", "no:cacheprovider", *args.pytest_args]
            with log.open("w") as out:
                proc = subprocess.Popen(cmd, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)
                try:
                    code = proc.wait(args.limit)
                    verdict = "ok" if code == 0 else f"exit {code}"
                except subprocess.TimeoutExpired:
                    proc.kill()
                    proc.wait()
                    code, verdict = -1, "HANG"
            text = log.read_text(errors="replace")
            failed = [next(name for name in m if name) for m in FAILED.findall(text) if any(m)]
            failures.update(failed)
            bad_runs += code != 0
            summary = SUMMARY.findall(text)
            print(
                f"run {run:2d}/{args.runs}: {verdict:8} {time.monotonic() - t0:6.0f} s  {summary[-1] if summary else ''}  ({log})",
                flush=True,
            )
    finally:
        for p in spinners:
            p.terminate()
    print(f"\n{args.runs} runs under {args.load} busy processes: {bad_runs} failed or hung")
    for test, n in failures.most_common():
        print(f"  {n:2d}x {test}")
    return 1 if bad_runs else 0


if __name__ == "__main__":
    sys.exit(main())
