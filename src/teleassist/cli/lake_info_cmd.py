"""`teleassist lake info`: sessions, streams, rows, time span, gaps, rejects and unlanded WAL of a lake."""

from __future__ import annotations

import argparse
import sys
import time

from teleassist.cli import Command
from teleassist.cli.lake_cmd import add_lake_argument, lake_path


def _add(parser: argparse.ArgumentParser) -> None:
    add_lake_argument(parser)
    parser.add_argument("--session", metavar="ID", help="only this session (default: all)")
    parser.add_argument("--json", action="store_true", help="print the summary as JSON (default: tables)")


def _when(ns: int) -> str:
    if not ns:
        return "-"
    return time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime(ns / 1e9)) + f".{ns // 1_000_000 % 1000:03d}Z"


def _size(n: int) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000  # type: ignore[assignment]
    return str(n)


def _run(args: argparse.Namespace) -> int:
    import msgspec

    from teleassist.lake.inventory import summarize

    summary = summarize(lake_path(args), args.session)
    out = sys.stdout
    if args.json:
        out.write(msgspec.json.encode(summary).decode() + "\n")
        return 0
    out.write(f"lake {summary.lake}: {len(summary.sessions)} session(s)")
    out.write(f", {summary.quarantined} quarantined file(s)\n" if summary.quarantined else "\n")
    for w in summary.wal:
        if w.segments:
            state = "live logger" if w.live else "no logger running: `teleassist lake doctor` lands it"
            out.write(f"  WAL {w.writer}: {w.segments} segment(s), {_size(w.bytes)} not landed yet ({state})\n")
    for s in summary.sessions:
        out.write(f"\nsession {s.session}  {_when(s.first_ns)} .. {_when(s.last_ns)}  ({s.duration_s:.1f} s)\n")
        out.write(f"  {'DATASET':<14} {'FILES':>6} {'ROWS':>10} {'SIZE':>10}  {'FIRST':<24} {'LAST':<24}\n")
        for d in s.datasets:
            out.write(f"  {d.dataset:<14} {d.files:>6} {d.rows:>10} {_size(d.bytes):>10}  {_when(d.first_ns):<24} {_when(d.last_ns):<24}\n")
        out.write(f"  gaps: {s.gap_events} ({s.missing} messages missing)")
        if s.joined_late:
            out.write(f"; {s.joined_late} sent before the logger listened")
        if s.overflow:
            dropped = ", ".join(f"{k} {n}" for k, n in sorted(s.overflow.items()))
            out.write(f"; {sum(s.overflow.values())} dropped by the logger, its WAL behind ({dropped})")
        if s.anomalies:
            out.write("; " + ", ".join(f"{n} {k}" for k, n in sorted(s.anomalies.items())))
        out.write("\n")
        if s.rejected:
            out.write("  rejected: " + ", ".join(f"{n} {k}" for k, n in sorted(s.rejected.items())) + "\n")
    return 0


COMMAND = Command(help="list sessions, streams, rows, time spans and gaps of a lake", add_arguments=_add, run=_run)
