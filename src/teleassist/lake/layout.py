"""Where things live in a lake folder.

::

    <lake>/<stream>/session=<session>/part-<first_t_ns>-<writer>-<n>.parquet
    <lake>/_wal/            the logger's write-ahead log (not data yet; see teleassist.lake.wal)
    <lake>/_quarantine/     files `teleassist lake doctor` could not read
    <lake>/_gaps/, _rejected/   the logger's tables (see teleassist.lake.tables)
    <lake>/_staging/        compaction's work folders (see teleassist.lake.compact)

One folder per stream (``measured``, ``decision``, … as in
:class:`teleassist.schemas.Stream`), one Hive partition per session, so
DuckDB and Polars read ``<lake>/<stream>/*/*.parquet`` with the session as a
column. Files are immutable once renamed into place; a reader never sees a
half-written one (:func:`write_atomic`).
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterator
from pathlib import Path

from teleassist.schemas import Stream, keys

WAL_DIR = "_wal"
QUARANTINE_DIR = "_quarantine"
_PART = re.compile(r"^part-(\d+)-([A-Za-z0-9_.\-]+)-(\d+)\.parquet$")


def stream_dir(lake: Path, stream: Stream | str) -> Path:
    return Path(lake) / Stream(stream).value


def partition_name(session: str) -> str:
    """``session=<id>``; an id is a plain segment, never a pattern (an empty or wildcard id is refused)."""
    return f"session={keys.check_segment(session, 'session id')}"


def partition_glob(session: str | None = None) -> str:
    """The folder glob of one session's partition, or of every session's (None or empty)."""
    return partition_name(session) if session else "session=*"


def session_of(partition: Path) -> str:
    """The session id of a partition folder (``session=<id>``)."""
    return partition.name.split("=", 1)[1]


def partition_dir(lake: Path, stream: Stream | str, session: str) -> Path:
    return stream_dir(lake, stream) / partition_name(session)


def part_name(first_t_ns: int, writer: str, n: int) -> str:
    """File name of one part; sorting names sorts parts by time within a writer."""
    return f"part-{first_t_ns:019d}-{keys.check_segment(writer, 'writer')}-{n:06d}.parquet"


def glob(lake: Path, stream: Stream | str) -> str:
    """The read pattern of one stream (all sessions), for DuckDB ``read_parquet``/Polars ``scan_parquet``."""
    return str(stream_dir(lake, stream) / "*" / "*.parquet")


def sessions(lake: Path) -> list[str]:
    """Every session with at least one file in any stream."""
    found = set()
    for stream in Stream:
        d = stream_dir(lake, stream)
        if d.is_dir():
            found.update(session_of(p) for p in d.glob(partition_glob()) if any(p.glob("*.parquet")))
    return sorted(found)


def parts(lake: Path, stream: Stream | str | None = None, session: str | None = None) -> Iterator[Path]:
    """Every data file, optionally of one stream and/or session, in name order."""
    streams = [Stream(stream)] if stream is not None else list(Stream)
    pattern = partition_glob(session)
    for s in streams:
        d = stream_dir(lake, s)
        yield from sorted(d.glob(f"{pattern}/part-*.parquet"))


def is_part(path: Path) -> bool:
    return bool(_PART.match(path.name))


def write_atomic(path: Path, data_writer: Callable[[Path], None]) -> Path:
    """Write through ``data_writer(tmp)`` to a hidden temporary name, fsync, rename, fsync the folder.

    A crash at any point leaves either no file or the whole file under ``path``.
    """
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    data_writer(tmp)
    fsync_path(tmp)
    os.replace(tmp, path)
    fsync_path(path.parent)
    return path


def fsync_path(path: Path) -> None:
    """Make a file's data, or the names in a folder (a rename, a new or deleted file), survive a power cut."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
