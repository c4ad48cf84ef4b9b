"""A session out of the lake for other tools: CSV (spreadsheets, R) and MCAP (Foxglove).

CSV: one file per stream, ``<out>/<stream>.csv``, every column of the
stream's Parquet schema plus ``session``; list columns (``posterior``,
``axes`` …) as JSON arrays, so a cell stays one value.

MCAP: one file for the session, written with the reference ``mcap`` writer
(zstd chunks, with a summary and message index so Foxglove seeks). Each
message type is a ``jsonschema`` schema (the committed JSON Schema of
``schemas/json/``, field docs included) and each message is JSON, so
Foxglove shows and plots every field. One channel per key expression and
message type: topic ``/<key_expr>``, or ``/<key_expr>/<type>`` on streams
that carry more than one message type. ``log_time`` is the logger's
``recv_ns``, ``publish_time`` the header's ``t_ns``, ``sequence`` its ``seq``.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import duckdb
import msgspec
import pyarrow as pa
import pyarrow.csv as pacsv

from teleassist import __version__
from teleassist.lake import layout, reader
from teleassist.schemas import STREAM_TYPES, Header, Stream, stream_of, tag_of
from teleassist.schemas.jsonschema import JSON_DIR


def _quoted(name: str) -> str:
    return '"' + name.replace('"', '""') + '"'


def to_csv(lake: Path, session: str, out_dir: Path, streams: Iterable[Stream]) -> dict[Stream, int]:
    """Write ``<out_dir>/<stream>.csv`` per stream; rows written per stream."""
    out_dir.mkdir(parents=True, exist_ok=True)
    con = duckdb.connect()
    written: dict[Stream, int] = {}
    for stream in streams:
        files = [str(p) for p in layout.parts(lake, stream, session)]
        if not files:
            continue
        schema = reader.arrow_table(
            con.sql("select * from read_parquet(?, union_by_name = true, hive_partitioning = false) limit 0", params=[files])
        ).schema
        cols = [f"to_json({_quoted(f.name)}) as {_quoted(f.name)}" if pa.types.is_list(f.type) else _quoted(f.name) for f in schema]
        sql = (
            f"select ? as session, {', '.join(cols)} from read_parquet(?, union_by_name = true, hive_partitioning = false) order by recv_ns"
        )
        table = reader.arrow_table(con.sql(sql, params=[session, files]))
        path = out_dir / f"{stream.value}.csv"
        layout.write_atomic(path, lambda tmp, t=table: pacsv.write_csv(t, tmp))
        written[stream] = table.num_rows
    return written


def _topic(key_expr: str, msg: Header) -> str:
    many = len(STREAM_TYPES[stream_of(msg)]) > 1
    return f"/{key_expr}/{tag_of(msg)}" if many else f"/{key_expr}"


def to_mcap(lake: Path, session: str, out: Path, streams: Iterable[Stream], start_ns: int = 0, end_ns: int = 2**63 - 1) -> int:
    """Write the session's messages in receive order to one MCAP file; returns the message count."""
    from mcap.writer import CompressionType, Writer

    streams = list(streams)
    enc = msgspec.json.Encoder()
    count = 0

    def write(tmp: Path) -> None:
        nonlocal count
        with tmp.open("wb") as f:
            w = Writer(f, compression=CompressionType.ZSTD)
            w.start(profile="", library=f"teleassist {__version__}")
            schemas: dict[type, int] = {}
            channels: dict[str, int] = {}
            for recv_ns, key, msg in reader.read_session(lake, session, streams, start_ns, end_ns):
                cls = type(msg)
                if cls not in schemas:
                    schemas[cls] = w.register_schema(
                        name=f"teleassist.{cls.__name__}", encoding="jsonschema", data=(JSON_DIR / f"{tag_of(cls)}.json").read_bytes()
                    )
                topic = _topic(key, msg)
                if topic not in channels:
                    channels[topic] = w.register_channel(
                        topic=topic, message_encoding="json", schema_id=schemas[cls], metadata={"key_expr": key}
                    )
                w.add_message(channels[topic], log_time=recv_ns, data=enc.encode(msg), publish_time=msg.t_ns, sequence=msg.seq & 0xFFFFFFFF)
                count += 1
            w.finish()

    layout.write_atomic(out, write)
    return count
