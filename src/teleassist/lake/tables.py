"""The lake's datasets: one per stream, plus the logger's own record of what was *not* a clean message.

::

    <lake>/_gaps/session=<id>/part-….parquet       sequence anomalies the logger saw
    <lake>/_rejected/session=<id>/part-….parquet   payloads kept byte for byte that did not land as rows

A dataset folder holds Hive partitions by session exactly like a stream's
(see :mod:`teleassist.lake.layout`), so the same tools read, list, check and
compact all of them. The underscore marks a folder that is not a bus stream.

``_gaps`` rows (``kind``): each says what is missing or odd, for which key and publisher
(``source``, ``boot_ns``), ``count`` messages, published between ``from_ns`` and ``to_ns``
(wall clock; the window an analysis checks its trials against):

* ``gap`` — ``missing`` sequence numbers between ``prev_seq`` and ``seq`` never reached the logger,
  not even from the publisher's history (it was older than the cache, or the publisher died with it);
* ``joined`` — the first message the logger has from this publisher had ``seq`` > 0:
  the ``missing`` = ``seq`` messages before it were sent before the logger listened and are not in
  the publisher's history any more (``from_ns`` is the publisher's boot);
* ``overflow`` — the logger received ``missing`` messages of the stream but had to drop them, its
  write-ahead log having fallen behind (a stalled disk); ``source`` is the logger, ``from_ns`` and
  ``to_ns`` the first and last drop. The publishers' ``gap`` rows say whose messages they were;
* ``duplicate``, ``out_of_order`` — ``count`` messages with ``seq`` from ``prev_seq`` to ``seq`` had
  been landed already (recovered history overlapping what the logger had, or a repeat on the bus):
  not landed again;
* ``stale`` — from an older incarnation of the publisher than one seen before: landed, and this row
  says why a live consumer would have dropped it.

``_rejected`` rows keep ``payload`` exactly as received, with ``reason``:
``undecodable`` (not MessagePack of a known message), ``invalid`` (a field fails
validation), ``bad_key`` (not ``teleassist/<session>/<stream>[/<name>]``),
``session_mismatch`` (header session differs from the key's), and
``newer_schema`` (the message *did* land, but its publisher's schema is newer
than this logger's, so fields unknown here are only in these bytes).
"""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa

from teleassist import __version__
from teleassist.lake.layout import partition_glob, partition_name
from teleassist.schemas import Stream

GAPS = "_gaps"
REJECTED = "_rejected"
UNKNOWN_SESSION = "_unknown"
"""Partition of rejected payloads whose key names no valid session."""


def _meta(name: str) -> dict[bytes, bytes]:
    return {b"teleassist.table": name.encode(), b"teleassist.version": __version__.encode()}


GAPS_SCHEMA = pa.schema(
    [
        ("key_expr", pa.string()),
        ("stream", pa.string()),
        ("source", pa.string()),
        ("boot_ns", pa.int64()),
        ("kind", pa.string()),
        ("prev_seq", pa.int64()),
        ("seq", pa.int64()),
        ("missing", pa.int64()),
        ("recv_ns", pa.int64()),
        ("from_ns", pa.int64()),
        ("to_ns", pa.int64()),
        ("count", pa.int64()),
    ],
    metadata=_meta(GAPS),
)

REJECTED_SCHEMA = pa.schema(
    [("key_expr", pa.string()), ("recv_ns", pa.int64()), ("reason", pa.string()), ("detail", pa.string()), ("payload", pa.binary())],
    metadata=_meta(REJECTED),
)

LOSS_KINDS = ("gap", "joined", "overflow")
"""``_gaps`` kinds that mean messages are missing from the lake."""

DATASETS: tuple[str, ...] = (*(s.value for s in Stream), GAPS, REJECTED)
"""Every dataset folder name: the streams, then the logger's tables."""


def partition(lake: Path, dataset: str, session: str) -> Path:
    """``<lake>/<dataset>/session=<session>`` for a stream or a table."""
    if dataset not in DATASETS:
        raise ValueError(f"unknown dataset {dataset!r}; one of {', '.join(DATASETS)}")
    return Path(lake) / dataset / partition_name(session)


def partitions(lake: Path, dataset: str | None = None, session: str | None = None) -> list[Path]:
    """Existing partition folders, optionally of one dataset and/or session, in name order."""
    names = [dataset] if dataset else list(DATASETS)
    return [p for name in names for p in sorted((Path(lake) / name).glob(partition_glob(session))) if p.is_dir()]


def table(schema: pa.Schema, rows: list[tuple[object, ...]]) -> pa.Table:
    """A table of ``rows`` (tuples in schema order)."""
    columns = list(zip(*rows, strict=True)) if rows else [() for _ in schema]
    return pa.table([pa.array(list(c), type=f.type) for c, f in zip(columns, schema, strict=True)], schema=schema)
