"""The lake's row format and layout: every message survives Parquet → DuckDB and Polars with its session."""

from __future__ import annotations

from pathlib import Path

import duckdb
import msgspec
import polars as pl
import pyarrow.parquet as pq
import pytest

from teleassist.lake import layout
from teleassist.lake.arrow import from_table, stream_schema, to_table
from teleassist.schemas import Stream, stream_of, tag_of
from teleassist.schemas.examples import EXAMPLES


@pytest.mark.parametrize("example", EXAMPLES, ids=tag_of)
def test_every_message_round_trips_through_parquet(tmp_path: Path, example) -> None:
    stream = stream_of(example)
    path = layout.partition_dir(tmp_path, stream, "s1") / layout.part_name(example.t_ns, "test", 0)
    layout.write_atomic(path, lambda tmp: pq.write_table(to_table(stream, [("teleassist/s1/x", 42, example)]), tmp))
    assert not list(path.parent.glob(".*.tmp"))
    table = pq.read_table(path, partitioning=None)
    assert table.schema.metadata[b"teleassist.stream"] == stream.value.encode()
    (back,) = from_table(table)
    assert back == msgspec.structs.replace(example, session="")
    con = duckdb.connect()
    row = con.execute(
        "select session, type, recv_ns from read_parquet(?, hive_partitioning = true)", [layout.glob(tmp_path, stream)]
    ).fetchone()
    assert row == ("s1", tag_of(example), 42)
    df = pl.read_parquet(layout.glob(tmp_path, stream), hive_partitioning=True)
    assert df["session"].to_list() == ["s1"]


def test_each_stream_schema_is_the_union_of_its_message_fields() -> None:
    raw = stream_schema(Stream.RAW)
    for name in ("pressure", "axes", "pads", "buttons", "switch"):
        assert name in raw.names
    assert "session" not in raw.names  # it is the partition


def test_layout_lists_sessions_and_parts(tmp_path: Path) -> None:
    e = next(x for x in EXAMPLES if stream_of(x) is Stream.MEASURED)
    for session in ("a", "b"):
        p = layout.partition_dir(tmp_path, Stream.MEASURED, session) / layout.part_name(1, "w", 0)
        layout.write_atomic(p, lambda tmp: pq.write_table(to_table(Stream.MEASURED, [("k", 1, e)]), tmp))
    assert layout.sessions(tmp_path) == ["a", "b"]
    assert [p.parent.name for p in layout.parts(tmp_path, Stream.MEASURED)] == ["session=a", "session=b"]
    with pytest.raises(ValueError, match="invalid session id"):
        layout.partition_dir(tmp_path, Stream.MEASURED, "../etc")


def test_a_session_is_a_plain_segment_never_a_glob(tmp_path: Path) -> None:
    for session in ("a", "ab"):
        d = layout.partition_dir(tmp_path, Stream.MEASURED, session)
        d.mkdir(parents=True)
        (d / layout.part_name(1, "w", 0)).write_bytes(b"")
    assert [p.parent.name for p in layout.parts(tmp_path, Stream.MEASURED, session="a")] == ["session=a"]
    for pattern in ("*", "a*", "[ab]*", "../x"):
        with pytest.raises(ValueError, match="invalid session id"):
            list(layout.parts(tmp_path, Stream.MEASURED, session=pattern))


def test_a_tuple_field_maps_to_a_list_column_only_when_its_items_agree() -> None:
    import msgspec.inspect as mi
    import pyarrow as pa

    from teleassist.lake.arrow import _arrow_type

    assert _arrow_type(mi.type_info(tuple[float, float]), "T.xy") == pa.list_(pa.float64())
    assert _arrow_type(mi.type_info(tuple[int, ...]), "T.ids") == pa.list_(pa.int64())
    with pytest.raises(TypeError, match=r"T.mixed: a tuple of int64, string has no single Arrow list type"):
        _arrow_type(mi.type_info(tuple[int, str]), "T.mixed")
