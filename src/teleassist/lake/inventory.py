"""What a lake holds, from Parquet footers alone: sessions, datasets, rows, bytes, time spans, gaps, rejects, WAL.

Row counts and ``recv_ns`` ranges come from each file's footer (row-group
statistics), so ``teleassist lake info`` on a large lake reads kilobytes, not
the data. Only the small ``_gaps`` and ``_rejected`` tables are read.
"""

from __future__ import annotations

from collections import defaultdict
from pathlib import Path

import msgspec
import pyarrow.compute as pc
import pyarrow.parquet as pq

from teleassist.lake import layout
from teleassist.lake.ingest import wal_dir, writers
from teleassist.lake.locks import writer_is_live
from teleassist.lake.tables import GAPS, REJECTED, partitions
from teleassist.lake.wal import segments


class DatasetSummary(msgspec.Struct, kw_only=True):
    dataset: str
    files: int = 0
    rows: int = 0
    bytes: int = 0
    first_ns: int = 0
    """Smallest ``recv_ns`` (0 when unknown)."""
    last_ns: int = 0


class SessionSummary(msgspec.Struct, kw_only=True):
    session: str
    datasets: list[DatasetSummary] = []
    first_ns: int = 0
    last_ns: int = 0
    gap_events: int = 0
    """``_gaps`` rows of kind ``gap``."""
    missing: int = 0
    """Sequence numbers never received, summed over the gaps."""
    joined_late: int = 0
    """Messages sent before the logger listened (``joined`` rows, summed)."""
    overflow: dict[str, int] = {}
    """Messages the logger received but dropped (its WAL fell behind), per stream (``overflow`` rows)."""
    anomalies: dict[str, int] = {}
    """Other ``_gaps`` kinds (duplicate, out_of_order, stale) by count."""
    rejected: dict[str, int] = {}
    """``_rejected`` rows by reason."""

    @property
    def duration_s(self) -> float:
        return (self.last_ns - self.first_ns) / 1e9 if self.last_ns else 0.0


class WalSummary(msgspec.Struct, kw_only=True):
    writer: str
    live: bool
    """A logger holds this WAL now."""
    segments: int
    bytes: int


class LakeSummary(msgspec.Struct, kw_only=True):
    lake: str
    sessions: list[SessionSummary] = []
    wal: list[WalSummary] = []
    quarantined: int = 0
    """Files in ``_quarantine/``."""


def _footer(path: Path) -> tuple[int, int, int]:
    """(rows, min recv_ns, max recv_ns) of one part, from its footer."""
    md = pq.ParquetFile(path).metadata
    names = md.schema.names
    lo, hi = 0, 0
    if "recv_ns" in names:
        col = names.index("recv_ns")
        for i in range(md.num_row_groups):
            st = md.row_group(i).column(col).statistics
            if st is not None and st.has_min_max:
                lo = st.min if not lo else min(lo, st.min)
                hi = max(hi, st.max)
    return md.num_rows, lo, hi


def _gap_counts(files: list[Path]) -> dict[str, tuple[int, int]]:
    """kind -> (rows, summed ``missing``) over ``_gaps`` parts."""
    out: dict[str, tuple[int, int]] = {}
    for f in files:
        t = (
            pq.read_table(f, columns=["kind", "missing"], partitioning=None)
            .group_by("kind")
            .aggregate([("missing", "count"), ("missing", "sum")])
        )
        for kind, n, missing in zip(t["kind"].to_pylist(), t["missing_count"].to_pylist(), t["missing_sum"].to_pylist(), strict=True):
            a, b = out.get(kind, (0, 0))
            out[kind] = (a + n, b + missing)
    return out


def overflow_counts(files: list[Path]) -> dict[str, int]:
    """stream -> messages dropped by the logger, over ``_gaps`` parts."""
    out: dict[str, int] = defaultdict(int)
    for f in files:
        t = pq.read_table(f, columns=["kind", "stream", "missing"], partitioning=None).filter(pc.field("kind") == "overflow")
        for stream, missing in zip(t["stream"].to_pylist(), t["missing"].to_pylist(), strict=True):
            out[stream] += missing
    return dict(out)


def _reason_counts(files: list[Path]) -> dict[str, int]:
    out: dict[str, int] = defaultdict(int)
    for f in files:
        for v in pc.value_counts(pq.read_table(f, columns=["reason"], partitioning=None)["reason"]).to_pylist():
            out[v["values"]] += v["counts"]
    return dict(out)


def summarize(lake: Path, session: str | None = None) -> LakeSummary:
    """Inventory of ``lake`` (optionally one session)."""
    lake = Path(lake)
    by_session: dict[str, SessionSummary] = {}
    for part_dir in partitions(lake, session=session):
        sid = layout.session_of(part_dir)
        s = by_session.setdefault(sid, SessionSummary(session=sid))
        files = sorted(p for p in part_dir.glob("*.parquet") if layout.is_part(p))
        if not files:
            continue
        d = DatasetSummary(dataset=part_dir.parent.name)
        for f in files:
            rows, lo, hi = _footer(f)
            d.files += 1
            d.rows += rows
            d.bytes += f.stat().st_size
            d.first_ns = lo if not d.first_ns else min(d.first_ns, lo or d.first_ns)
            d.last_ns = max(d.last_ns, hi)
        s.datasets.append(d)
        if d.dataset == GAPS:
            counts = _gap_counts(files)
            s.gap_events, s.missing = counts.pop("gap", (0, 0))
            s.joined_late = counts.pop("joined", (0, 0))[1]
            counts.pop("overflow", None)
            s.overflow = overflow_counts(files)
            s.anomalies = {kind: n for kind, (n, _) in counts.items()}
        elif d.dataset == REJECTED:
            s.rejected = _reason_counts(files)
        else:
            s.first_ns = d.first_ns if not s.first_ns else min(s.first_ns, d.first_ns or s.first_ns)
            s.last_ns = max(s.last_ns, d.last_ns)
    wal = []
    for w in writers(lake):
        segs = segments(wal_dir(lake, w))
        wal.append(
            WalSummary(writer=w, live=writer_is_live(wal_dir(lake, w)), segments=len(segs), bytes=sum(p.stat().st_size for _, p in segs))
        )
    q = lake / layout.QUARANTINE_DIR
    quarantined = sum(1 for p in q.rglob("*") if p.is_file() and not p.name.endswith(".why")) if q.is_dir() else 0
    sessions = [s for s in sorted(by_session.values(), key=lambda s: s.session) if s.datasets]
    return LakeSummary(lake=str(lake), sessions=sessions, wal=wal, quarantined=quarantined)
