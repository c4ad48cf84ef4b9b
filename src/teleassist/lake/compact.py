"""Compaction: many small parts of a partition become a few large ones, and no reader ever sees both.

Rotation every few seconds leaves many small files; queries pay per file.
Replacing N files by one is not atomic with renames of files, so compaction
swaps whole partition folders:

1. under the partition lock (the live logger takes it to commit a part),
   build the new folder in ``<lake>/_staging/``: hard links of the parts that
   stay, plus the merged parts (written atomically);
2. exchange the two folders in one ``renameat2(RENAME_EXCHANGE)``;
3. delete the staging folder, which now holds the old parts.

A reader that lists the folder sees the old set or the new set, never a mix
(so never a row twice) and never a half-written file. A query that listed
the old set and opens a merged-away part after the swap fails with "file not
found" and can simply be retried. A crash leaves at most a staging folder,
always safe to delete (:func:`clean_staging`).

A merged part records the names it replaced (``teleassist.compacted_from``,
transitively), so a logger recovering a WAL segment whose part was already
compacted does not land it twice (:func:`compacted_names`).
"""

from __future__ import annotations

import ctypes
import errno
import json
import os
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from teleassist.lake import layout
from teleassist.lake.locks import partition_lock
from teleassist.lake.tables import DATASETS, partitions

STAGING_DIR = "_staging"
COMPACT_WRITER = "compact"
COMPACTED_FROM = b"teleassist.compacted_from"

_AT_FDCWD = -100
_RENAME_EXCHANGE = 2
_libc = ctypes.CDLL(None, use_errno=True)


@dataclass(frozen=True)
class CompactPolicy:
    min_files: int = 16
    """Compact a partition once it has at least this many small parts."""
    small_bytes: int = 16 << 20
    """A part smaller than this is small."""
    target_bytes: int = 128 << 20
    """Merged parts grow up to about this size (input bytes)."""
    compression: str = "zstd"


@dataclass
class CompactResult:
    partition: Path
    merged: list[Path] = field(default_factory=list)
    """The new parts."""
    replaced: int = 0
    """How many parts they replaced."""
    rows: int = 0


def _exchange(a: Path, b: Path) -> None:
    """Swap two folders atomically; without kernel/filesystem support, two renames (a brief gap, never a mix)."""
    if _libc.renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return
    err = ctypes.get_errno()
    if err not in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        raise OSError(err, os.strerror(err), str(b))
    aside = a.with_name(a.name + ".old")
    os.rename(b, aside)
    os.rename(a, b)
    os.rename(aside, a)


def compacted_names(partition: Path) -> set[str]:
    """Every part name that a merged part of ``partition`` replaced (directly or through earlier merges)."""
    names: set[str] = set()
    for p in partition.glob(f"part-*-{COMPACT_WRITER}-*.parquet"):
        meta = pq.read_schema(p).metadata or {}
        names.update(json.loads(meta.get(COMPACTED_FROM, b"[]")))
    return names


def _chunks(small: list[Path], target_bytes: int) -> list[list[Path]]:
    chunks: list[list[Path]] = [[]]
    size = 0
    for p in small:
        n = p.stat().st_size
        if chunks[-1] and size + n > target_bytes:
            chunks.append([])
            size = 0
        chunks[-1].append(p)
        size += n
    return [c for c in chunks if len(c) > 1]


def _merge(chunk: list[Path], out: Path, compression: str) -> int:
    """Write the parts of ``chunk`` as one, sorted by ``recv_ns``; returns its rows.

    A writer's parts follow each other in time and are sorted inside, so
    they are streamed batch by batch into the merged file: memory is one
    batch, not the chunk. (The chunk is up to ``target_bytes`` of
    compressed Parquet, and its first part is the partition merged so far:
    held in Arrow, the live logger's memory grew with the session.) Parts
    whose times overlap or are out of order (two writers, a recovery) are
    merged in memory and sorted.
    """
    schemas = [pq.read_schema(p) for p in chunk]
    replaced: list[str] = []
    for p, schema in zip(chunk, schemas, strict=True):
        replaced.append(p.name)
        replaced.extend(json.loads((schema.metadata or {}).get(COMPACTED_FROM, b"[]")))
    meta = dict(schemas[-1].metadata or {})  # the newest part describes the current schema
    meta[COMPACTED_FROM] = json.dumps(sorted(replaced)).encode()
    schema = pa.unify_schemas([s.remove_metadata() for s in schemas], promote_options="default").with_metadata(meta)
    try:
        return _stream(chunk, out, schema, compression)
    except _Unsorted:
        merged = pa.concat_tables([pq.ParquetFile(p).read(use_threads=False) for p in chunk], promote_options="default").sort_by("recv_ns")
        merged = merged.select(schema.names).cast(schema)
        layout.write_atomic(out, lambda tmp: pq.write_table(merged, tmp, compression=compression))
        return merged.num_rows


class _Unsorted(Exception):
    """The parts' rows are not in ``recv_ns`` order as they stand: they must be sorted in memory."""


_GROUP_ROWS = 65_536
"""Rows per row group of a merged part (and so the rows a streaming merge holds)."""


def _stream(chunk: list[Path], out: Path, schema: pa.Schema, compression: str) -> int:
    """Copy the parts' rows in order through a ParquetWriter; raises _Unsorted at the first row out of order.

    Read on this thread: Arrow's dataset reader and thread pools would stay in the live logger's resident memory
    (``benchmarks/notes.md``).
    """
    rows, last = 0, None

    def write(tmp: Path) -> None:
        nonlocal rows, last
        group: list[pa.Table] = []
        with pq.ParquetWriter(tmp, schema, compression=compression) as writer:
            for p in chunk:
                for batch in pq.ParquetFile(p).iter_batches(batch_size=_GROUP_ROWS, use_threads=False):
                    recv = batch.column("recv_ns")
                    if len(recv):
                        in_order = pc.all(pc.greater_equal(recv[1:], recv[:-1])).as_py() is not False  # None: one row
                        if not in_order or (last is not None and recv[0].as_py() < last):
                            raise _Unsorted
                        last = recv[-1].as_py()
                    group.append(_conform(pa.Table.from_batches([batch]), schema))
                    rows += batch.num_rows
                    if sum(t.num_rows for t in group) >= _GROUP_ROWS:
                        writer.write_table(pa.concat_tables(group))
                        group = []
            if group:
                writer.write_table(pa.concat_tables(group))

    layout.write_atomic(out, write)
    return rows


def _conform(table: pa.Table, schema: pa.Schema) -> pa.Table:
    """``table`` with the merged schema's columns, in its order (nulls for columns appended after it was written)."""
    columns = [table.column(f.name).cast(f.type) if f.name in table.column_names else pa.nulls(table.num_rows, f.type) for f in schema]
    return pa.Table.from_arrays(columns, schema=schema)


def _first_t(p: Path) -> int:
    return int(p.name.split("-", 2)[1])


def compact_partition(lake: Path, partition: Path, policy: CompactPolicy = CompactPolicy()) -> CompactResult | None:
    """Merge the small parts of one partition if there are enough of them; None when nothing was done."""
    with partition_lock(partition):
        parts = sorted(p for p in partition.glob("*.parquet") if layout.is_part(p))
        small = [p for p in parts if p.stat().st_size < policy.small_bytes]
        if len(small) < policy.min_files:
            return None
        chunks = _chunks(small, policy.target_bytes)
        if not chunks:
            return None
        staging = Path(lake) / STAGING_DIR / f"{partition.parent.name}.{partition.name}.{time.time_ns()}"
        staging.mkdir(parents=True)
        merged_away = {p for c in chunks for p in c}
        for p in parts:
            if p not in merged_away:
                os.link(p, staging / p.name)
        result = CompactResult(partition)
        stamp = time.time_ns()
        for i, chunk in enumerate(chunks):
            out = staging / layout.part_name(_first_t(chunk[0]), COMPACT_WRITER, stamp + i)
            result.rows += _merge(chunk, out, policy.compression)
            result.merged.append(partition / out.name)
            result.replaced += len(chunk)
        layout.fsync_path(staging)
        _exchange(staging, partition)
        layout.fsync_path(partition.parent)
        shutil.rmtree(staging)
        return result


def compact_lake(
    lake: Path, policy: CompactPolicy = CompactPolicy(), *, dataset: str | None = None, session: str | None = None
) -> list[CompactResult]:
    """Compact every partition (optionally of one dataset and/or session) that needs it."""
    clean_staging(lake)
    results = []
    for part_dir in partitions(lake, dataset, session):
        r = compact_partition(lake, part_dir, policy)
        if r is not None:
            results.append(r)
    return results


def clean_staging(lake: Path) -> list[Path]:
    """Delete staging folders left by a crashed compaction (each under its partition's lock); returns them."""
    root = Path(lake) / STAGING_DIR
    removed = []
    for d in sorted(root.glob("*")) if root.is_dir() else []:
        dataset, _, rest = d.name.partition(".")
        partition_name = rest.rsplit(".", 1)[0]
        if dataset not in DATASETS or not partition_name.startswith("session="):
            continue
        part_dir = Path(lake) / dataset / partition_name
        with partition_lock(part_dir):
            if d.exists():
                shutil.rmtree(d)
                removed.append(d)
    return removed
