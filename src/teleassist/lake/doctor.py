"""``teleassist lake doctor``: read every file of a lake, set aside what is broken, finish what a crash left.

What it does, in order (each step also in ``dry_run``, which only reports):

1. landing a WAL whose logger is gone (no process holds its writer lock), so
   data is never stranded in ``_wal/`` because a logger was not restarted;
2. deleting staging folders of crashed compactions and temporary files of
   crashed commits (under the partition lock, so never one in progress);
3. reading every part in full and checking it belongs where it is (its
   ``teleassist.stream``/``teleassist.table`` metadata names its folder, its
   name and partition are well formed); a part that fails is *moved* to
   ``_quarantine/<dataset>/session=<id>/`` with a ``.why`` note, never deleted;
4. reporting, per session and stream, the messages a logger received but had
   to drop because its write-ahead log fell behind (``overflow`` rows of
   ``_gaps``): they are not in the lake, and nothing can bring them back.
"""

from __future__ import annotations

import os
from pathlib import Path

import msgspec
import pyarrow.parquet as pq

from teleassist.errors import LakeError
from teleassist.lake import layout
from teleassist.lake.compact import STAGING_DIR, clean_staging
from teleassist.lake.ingest import SegmentLander, pending_segments, wal_dir, writers
from teleassist.lake.inventory import overflow_counts
from teleassist.lake.locks import WriterLock, partition_lock
from teleassist.lake.tables import DATASETS, GAPS, partitions
from teleassist.schemas import keys


class Finding(msgspec.Struct, kw_only=True):
    path: str
    problem: str
    action: str
    """What the doctor did: quarantined, removed, landed, or "none (dry run)"/"none (live logger)"."""


class DoctorReport(msgspec.Struct, kw_only=True):
    lake: str
    files_checked: int = 0
    rows_checked: int = 0
    findings: list[Finding] = []

    @property
    def healthy(self) -> bool:
        return not self.findings


def _expected_tag(dataset: str) -> tuple[bytes, bytes]:
    return (b"teleassist.table", dataset.encode()) if dataset.startswith("_") else (b"teleassist.stream", dataset.encode())


def _check_part(path: Path, dataset: str) -> tuple[int, str]:
    """(rows, problem); problem is "" for a good part."""
    if not layout.is_part(path):
        return 0, "file name is not part-<t0>-<writer>-<n>.parquet"
    try:
        table = pq.read_table(path, partitioning=None)
    except Exception as exc:  # pyarrow raises several types for a damaged file
        return 0, f"unreadable: {type(exc).__name__}: {exc}"
    key, value = _expected_tag(dataset)
    found = (table.schema.metadata or {}).get(key)
    if found != value:
        return table.num_rows, f"metadata {key.decode()} is {found!r}, expected {value.decode()!r}"
    if "recv_ns" not in table.schema.names:
        return table.num_rows, "no recv_ns column"
    return table.num_rows, ""


def _quarantine(lake: Path, path: Path, why: str) -> Path:
    rel = path.relative_to(lake)
    dest = lake / layout.QUARANTINE_DIR / rel
    dest.parent.mkdir(parents=True, exist_ok=True)
    os.replace(path, dest)
    dest.with_name(dest.name + ".why").write_text(why + "\n")
    return dest


def _land_orphans(lake: Path, report: DoctorReport, dry_run: bool) -> None:
    for writer in writers(lake):
        pending = pending_segments(lake, writer)
        if not pending:
            continue
        d = wal_dir(lake, writer)
        what = f"{len(pending)} WAL segment(s) not landed"
        try:
            lock = WriterLock(d)
        except LakeError:
            report.findings.append(Finding(path=str(d), problem=what, action="none (live logger; it lands them itself)"))
            continue
        try:
            if dry_run:
                report.findings.append(Finding(path=str(d), problem=what, action="none (dry run)"))
                continue
            lander = SegmentLander(lake, writer)
            rows = sum(sum(lander.land(n, p, recovering=True).rows.values()) for n, p in pending)
            report.findings.append(Finding(path=str(d), problem=what, action=f"landed ({rows} rows)"))
        finally:
            lock.release()


def _clean_leftovers(lake: Path, report: DoctorReport, dry_run: bool) -> None:
    staging = lake / STAGING_DIR
    leftovers = sorted(staging.iterdir()) if staging.is_dir() else []
    if dry_run:
        report.findings += [
            Finding(path=str(p), problem="staging folder of an interrupted compaction", action="none (dry run)") for p in leftovers
        ]
    else:
        report.findings += [
            Finding(path=str(p), problem="staging folder of an interrupted compaction", action="removed") for p in clean_staging(lake)
        ]
    for part_dir in partitions(lake):
        tmps = list(part_dir.glob(".*.tmp"))
        if not tmps:
            continue
        with partition_lock(part_dir):  # no commit in progress while we hold it
            for t in tmps:
                if t.exists():
                    if not dry_run:
                        t.unlink()
                    report.findings.append(
                        Finding(
                            path=str(t), problem="temporary file of an interrupted write", action="none (dry run)" if dry_run else "removed"
                        )
                    )


def examine(lake: Path, *, dry_run: bool = False) -> DoctorReport:
    """Check (and unless ``dry_run``, repair) ``lake``; see the module docstring."""
    lake = Path(lake)
    if not lake.is_dir():
        raise LakeError(f"lake folder {lake} does not exist")
    report = DoctorReport(lake=str(lake))
    _land_orphans(lake, report, dry_run)
    _clean_leftovers(lake, report, dry_run)
    for dataset in DATASETS:
        root = lake / dataset
        if not root.is_dir():
            continue
        for entry in sorted(root.iterdir()):
            if entry.name.startswith("."):
                continue  # partition locks
            if not entry.is_dir() or not entry.name.startswith("session="):
                report.findings.append(Finding(path=str(entry), problem="not a session=<id> partition folder", action="none"))
                continue
            try:
                keys.check_segment(entry.name.split("=", 1)[1], "session id")
            except ValueError as exc:
                report.findings.append(Finding(path=str(entry), problem=str(exc), action="none"))
                continue
            with partition_lock(entry):
                for f in sorted(entry.iterdir()):
                    if f.name.startswith("."):
                        continue
                    report.files_checked += 1
                    rows, problem = _check_part(f, dataset)
                    report.rows_checked += rows
                    if problem:
                        action = "none (dry run)" if dry_run else f"quarantined to {_quarantine(lake, f, problem)}"
                        report.findings.append(Finding(path=str(f), problem=problem, action=action))
    for part_dir in partitions(lake, GAPS):
        files = sorted(p for p in part_dir.glob("*.parquet") if layout.is_part(p))
        for stream, n in sorted(overflow_counts(files).items()):
            problem = f"the logger dropped {n} message(s) of stream {stream} in session {layout.session_of(part_dir)}: its WAL fell behind"
            report.findings.append(Finding(path=str(part_dir), problem=problem, action="none (recorded in _gaps; not recoverable)"))
    return report
