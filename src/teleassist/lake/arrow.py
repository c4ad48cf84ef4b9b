"""Messages as Arrow tables: one schema per stream, derived from the msgspec Structs.

A stream's schema is the union of the fields of every message type that
may be published on it (:data:`teleassist.schemas.STREAM_TYPES`), plus:

* ``type`` — the message tag (which Struct the row is);
* ``key_expr`` — the full key the message arrived on;
* ``recv_ns`` — when the writer received it (wall clock, ns).

The header's ``session`` is not stored in the file: it is the Hive
partition (``session=<id>``), so every reader gets it as a column.

Nested fields are stored as Arrow ``list<…>`` columns (``posterior``,
``labels``, ``axes``, ``buttons``, ``pads``), never as JSON strings, so
DuckDB can ``unnest`` them and Polars can ``explode`` them. Integers are
int64, floats float64. A field that a message type does not have is null.

Schema evolution follows the bus rule: a field appended to a Struct (with a
default) becomes a new nullable column in new files; read old and new files
together with ``union_by_name = true`` (DuckDB) or ``how="diagonal_relaxed"``
(Polars).
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from functools import cache
from typing import Any

import msgspec
import msgspec.inspect as mi
import pyarrow as pa

from teleassist import __version__
from teleassist.schemas import SCHEMA_VERSION, STREAM_TYPES, Header, Stream, tag_of

EXTRA_COLUMNS: tuple[tuple[str, pa.DataType], ...] = (("type", pa.string()), ("key_expr", pa.string()), ("recv_ns", pa.int64()))
"""Columns every stream has in front of the message fields."""

PARTITION_FIELDS = frozenset({"session"})
"""Header fields stored as the Hive partition instead of a column."""


def _arrow_type(t: mi.Type, where: str) -> pa.DataType:
    if isinstance(t, mi.Metadata):
        return _arrow_type(t.type, where)
    if isinstance(t, mi.UnionType):  # Optional[X]: every Arrow column is nullable anyway
        others = [u for u in t.types if not isinstance(u, mi.NoneType)]
        if len(others) == 1:
            return _arrow_type(others[0], where)
    if isinstance(t, mi.BoolType):
        return pa.bool_()
    if isinstance(t, mi.IntType):
        return pa.int64()
    if isinstance(t, mi.FloatType):
        return pa.float64()
    if isinstance(t, mi.StrType):
        return pa.string()
    if isinstance(t, mi.BytesType):
        return pa.binary()
    if isinstance(t, mi.LiteralType):
        kinds = {type(v) for v in t.values}
        return pa.string() if kinds == {str} else pa.int64()
    if isinstance(t, mi.TupleType):  # a fixed tuple is a list column only if every item has the same Arrow type
        items = [_arrow_type(item, f"{where}[{i}]") for i, item in enumerate(t.item_types)]
        if not items or any(item != items[0] for item in items):
            raise TypeError(
                f"{where}: a tuple of {', '.join(map(str, items)) or 'no items'} has no single Arrow list type; use a Struct or one item type"
            )
        return pa.list_(items[0])
    if isinstance(t, (mi.ListType, mi.VarTupleType)):
        return pa.list_(_arrow_type(t.item_type, where))
    raise TypeError(f"{where}: no Arrow mapping for {t!r}; extend teleassist.lake.arrow")


@cache
def stream_schema(stream: Stream) -> pa.Schema:
    """The Arrow schema of one stream's files (see the module docstring)."""
    fields: dict[str, pa.DataType] = dict(EXTRA_COLUMNS)
    for cls in STREAM_TYPES[Stream(stream)]:
        info = mi.type_info(cls)
        assert isinstance(info, mi.StructType)
        for f in info.fields:
            if f.name in PARTITION_FIELDS:
                continue
            typ = _arrow_type(f.type, f"{cls.__name__}.{f.name}")
            if fields.setdefault(f.name, typ) != typ:
                raise TypeError(f"stream {stream.value}: field {f.name!r} has two types ({fields[f.name]} and {typ})")
    metadata = {
        b"teleassist.stream": stream.value.encode(),
        b"teleassist.schema_version": str(SCHEMA_VERSION).encode(),
        b"teleassist.version": __version__.encode(),
        b"teleassist.messages": json.dumps(sorted(tag_of(c) for c in STREAM_TYPES[stream])).encode(),
    }
    return pa.schema([pa.field(n, t, nullable=True) for n, t in fields.items()], metadata=metadata)


def to_table(stream: Stream, rows: Sequence[tuple[str, int, Header]]) -> pa.Table:
    """A table of ``(key_expr, recv_ns, message)`` rows, all of one stream."""
    stream = Stream(stream)
    schema = stream_schema(stream)
    msgs = [m for _, _, m in rows]
    tags = _tags(stream)
    columns: dict[str, list[Any]] = {
        "type": [tags[type(m)] for m in msgs],
        "key_expr": [k for k, _, _ in rows],
        "recv_ns": [r for _, r, _ in rows],
    }
    for name in schema.names[len(EXTRA_COLUMNS) :]:  # one comprehension per column: every landed row passes here
        columns[name] = [getattr(m, name, None) for m in msgs]
    return pa.table({n: pa.array(columns[n], type=schema.field(n).type) for n in schema.names}, schema=schema)


@cache
def _tags(stream: Stream) -> dict[type, str]:
    return {cls: tag_of(cls) for cls in STREAM_TYPES[stream]}


def from_table(table: pa.Table) -> Iterable[Header]:
    """The messages of a table written by :func:`to_table` (replay, tests), session restored from the partition if present."""
    from teleassist.schemas import type_for_tag

    for row in table.to_pylist():
        cls = type_for_tag(row.pop("type"))
        names = _field_names(cls)
        yield msgspec.convert({k: v for k, v in row.items() if k in names and v is not None}, cls)


@cache
def _field_names(cls: type) -> frozenset[str]:
    """Once per Struct: ``msgspec.structs.fields`` evaluates the class's annotations each call (~1 ms, most of an export's time)."""
    return frozenset(f.name for f in msgspec.structs.fields(cls))
