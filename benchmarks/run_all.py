"""Run every benchmark under benchmarks/ and collect its figures into one table (`make bench`).

Each script prints, besides its own report, one machine-readable line per figure::

    BENCH name=<id> target=<text> measured=<number> unit=<unit> ratio=<number or ->

This runner starts each script (``benchmarks/*.py`` except this file and
``_``-prefixed helpers) in its own process, one after another so that they do
not compete for the two cores, shows its output as it goes, and writes the
table (figure, target, measured, ratio) to stdout and to
``benchmarks/summary.md``, followed by ``benchmarks/notes.md`` (figures behind
design choices, kept by hand). A script that fails, times out or prints no
BENCH line is listed under the table and makes the exit code 1.

    python benchmarks/run_all.py [--only NAME ...] [--timeout SECONDS] [--out FILE]
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
NOTES = HERE / "notes.md"
"""Appended to every summary: the measured figures behind design choices, which no script re-measures."""
_FIELD = re.compile(r"(\w+)=(\S+)")


@dataclass(frozen=True)
class Figure:
    script: str
    name: str
    target: str
    measured: str
    unit: str
    ratio: str


@dataclass
class Run:
    script: str
    seconds: float = 0.0
    code: int | None = None
    figures: list[Figure] = field(default_factory=list)
    problem: str = ""


def parse_bench(line: str, script: str) -> Figure | None:
    """The figure of one ``BENCH …`` line; None for any other line."""
    if not line.startswith("BENCH "):
        return None
    f = dict(_FIELD.findall(line))
    if "name" not in f or "measured" not in f:
        return None
    return Figure(script, f["name"], f.get("target", "-").replace("_", " "), f["measured"], f.get("unit", ""), f.get("ratio", "-"))


def scripts(only: list[str] | None) -> list[Path]:
    found = sorted(p for p in HERE.glob("*.py") if not p.name.startswith("_") and p.name != Path(__file__).name)
    if only:
        wanted = {o.removesuffix(".py") for o in only}
        unknown = wanted - {p.stem for p in found}
        if unknown:
            raise SystemExit(f"run_all: no benchmark named {', '.join(sorted(unknown))}; have {', '.join(p.stem for p in found)}")
        found = [p for p in found if p.stem in wanted]
    return found


def run(script: Path, timeout_s: float) -> Run:
    """Run one script, echoing its output; its BENCH lines become figures."""
    result = Run(script.name)
    started = time.monotonic()
    proc = subprocess.Popen(
        [sys.executable, str(script)], cwd=HERE.parent, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, bufsize=1
    )
    assert proc.stdout is not None
    timer = threading.Timer(timeout_s, proc.kill)  # a script that hangs silently is killed too
    timer.start()
    try:
        for line in proc.stdout:
            print(f"  {line}", end="", flush=True)
            figure = parse_bench(line.strip(), script.name)
            if figure is not None:
                result.figures.append(figure)
        result.code = proc.wait()
    finally:
        timer.cancel()
    if time.monotonic() - started >= timeout_s:
        result.problem = f"timed out after {timeout_s:.0f} s"
    result.seconds = time.monotonic() - started
    if not result.problem and result.code != 0:
        result.problem = f"exited with code {result.code}"
    if not result.problem and not result.figures:
        result.problem = "printed no BENCH line"
    return result


def _git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=HERE, capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def table(runs: list[Run]) -> str:
    """The summary in Markdown: one row per figure, then the scripts that did not deliver."""
    rows = [("figure", "target", "measured", "ratio", "script")]
    for r in runs:
        rows += [(f.name, f.target, f"{f.measured} {f.unit}".strip(), f.ratio, f.script) for f in r.figures]
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    lines = ["| " + " | ".join(v.ljust(w) for v, w in zip(row, widths)) + " |" for row in rows]
    lines.insert(1, "|" + "|".join("-" * (w + 2) for w in widths) + "|")
    failed = [r for r in runs if r.problem]
    if failed:
        lines += ["", "Did not deliver:"] + [f"- {r.script}: {r.problem}" for r in failed]
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", action="append", metavar="NAME", help="run only this benchmark, e.g. bus_latency (repeatable; default: all)")
    ap.add_argument("--timeout", type=float, default=1800.0, metavar="SECONDS", help="time limit per benchmark script (default: 1800)")
    ap.add_argument(
        "--out",
        type=Path,
        default=HERE / "summary.md",
        metavar="FILE",
        help="where the Markdown summary goes (default: benchmarks/summary.md)",
    )
    args = ap.parse_args()
    runs = []
    for script in scripts(args.only):
        print(f"[bench] {script.name}", flush=True)
        r = run(script, args.timeout)
        print(f"[bench] {script.name}: {r.seconds:.1f} s, {len(r.figures)} figures{', ' + r.problem if r.problem else ''}", flush=True)
        runs.append(r)
    summary = table(runs)
    when = time.strftime("%Y-%m-%d %H:%M", time.localtime())
    header = f"# Benchmark summary\n\n{when}, commit {_git_commit()}, {platform.python_implementation()} {platform.python_version()}, {os.cpu_count()} cores, {platform.machine()}.\nRegenerate with `make bench`.\n\n"
    notes = "\n" + NOTES.read_text(encoding="utf-8") if NOTES.exists() else ""
    args.out.write_text(header + summary + "\n" + notes, encoding="utf-8")
    print("\n" + summary)
    print(f"\n[bench] summary written to {args.out}")
    return 1 if any(r.problem for r in runs) else 0


if __name__ == "__main__":
    sys.exit(main())
