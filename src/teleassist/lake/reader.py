"""A session's messages back out of the lake, in the order the logger received them (replay, export).

Each stream is read by DuckDB (``union_by_name``, so files of older and newer
schema versions read together) ordered by ``recv_ns``, in record batches so
memory stays bounded, and the streams are merged into one time-ordered
sequence. Messages come back as the original Structs, with the session
restored from the partition.
"""

from __future__ import annotations

import heapq
from collections.abc import Iterable, Iterator
from pathlib import Path

import duckdb
import pyarrow as pa

from teleassist.errors import LakeError
from teleassist.lake import layout
from teleassist.lake.arrow import from_table
from teleassist.schemas import Header, Stream

Logged = tuple[int, str, Header]
"""``(recv_ns, key_expr, message)``."""

_BATCH = 8192


def arrow_table(rel: duckdb.DuckDBPyRelation) -> pa.Table:
    """A relation's result as Arrow (DuckDB 2 renamed ``fetch_arrow_table``; 1.x has only the old name)."""
    return (getattr(rel, "to_arrow_table", None) or rel.fetch_arrow_table)()


def arrow_reader(rel: duckdb.DuckDBPyRelation, batch_rows: int) -> pa.RecordBatchReader:
    """A relation's result as Arrow batches (``to_arrow_reader`` in DuckDB 2, ``fetch_arrow_reader`` in 1.x)."""
    return (getattr(rel, "to_arrow_reader", None) or rel.fetch_arrow_reader)(batch_rows)


def session_streams(lake: Path, session: str) -> list[Stream]:
    """The streams that have parts for ``session``."""
    return [s for s in Stream if any(layout.parts(lake, s, session))]


def _files(lake: Path, stream: Stream, session: str) -> list[str]:
    return [str(p) for p in layout.parts(lake, stream, session)]


def span(lake: Path, session: str, streams: Iterable[Stream]) -> tuple[int, int]:
    """``(first, last)`` recv_ns over ``streams`` of ``session``; LakeError when it has none."""
    lo, hi = None, None
    con = duckdb.connect()
    for s in streams:
        files = _files(lake, s, session)
        if files:
            a, b = con.execute(
                "select min(recv_ns), max(recv_ns) from read_parquet(?, union_by_name = true, hive_partitioning = false)", [files]
            ).fetchone()  # type: ignore[misc]
            lo = a if lo is None else min(lo, a)
            hi = b if hi is None else max(hi, b)
    if lo is None or hi is None:
        raise LakeError(f"session {session!r} has no messages in {lake} (streams: {', '.join(s.value for s in streams) or 'none'})")
    return int(lo), int(hi)


def keys(lake: Path, session: str, stream: Stream, start_ns: int, end_ns: int) -> list[str]:
    """The distinct key expressions of one stream in a time window."""
    files = _files(lake, stream, session)
    if not files:
        return []
    rows = (
        duckdb.connect()
        .execute(
            "select distinct key_expr from read_parquet(?, union_by_name = true, hive_partitioning = false) where recv_ns between ? and ? order by 1",
            [files, start_ns, end_ns],
        )
        .fetchall()
    )
    return [r[0] for r in rows]


def read_stream(lake: Path, session: str, stream: Stream, start_ns: int = 0, end_ns: int = 2**63 - 1) -> Iterator[Logged]:
    """One stream's messages with ``start_ns <= recv_ns <= end_ns``, in receive order."""
    files = _files(lake, stream, session)
    if not files:
        return
    con = duckdb.connect()
    rel = con.sql(
        "select * from read_parquet(?, union_by_name = true, hive_partitioning = false) where recv_ns between ? and ? order by recv_ns, key_expr, seq",
        params=[files, start_ns, end_ns],
    )
    reader = arrow_reader(rel, _BATCH)
    for batch in reader:
        table = pa.Table.from_batches([batch])
        recv = table["recv_ns"].to_pylist()
        key = table["key_expr"].to_pylist()
        for r, k, msg in zip(recv, key, from_table(table), strict=True):
            msg.session = session
            yield r, k, msg


def read_session(lake: Path, session: str, streams: Iterable[Stream], start_ns: int = 0, end_ns: int = 2**63 - 1) -> Iterator[Logged]:
    """All ``streams`` of a session merged in receive order."""
    iters = [read_stream(lake, session, s, start_ns, end_ns) for s in streams]
    return heapq.merge(*iters, key=lambda x: (x[0], x[1]))
