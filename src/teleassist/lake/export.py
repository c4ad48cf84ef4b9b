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

ROS 2 channels (``ros2="also"``, the default, or ``"only"``; needs the
``ros2`` extra) add what has a ROS 2 equivalent, in the MCAP ROS 2 profile's
encodings (schema ``ros2msg``: the type's .msg text with its dependencies, as
ros2 bag writes it; messages ``cdr``), so a session opens in Foxglove's ROS
panels and in ROS 2 bag tooling (see :mod:`teleassist.ros2.convert`):

- robot state → ``/teleassist[/<name>]/odom`` (``nav_msgs/msg/Odometry``) and
  ``/teleassist[/<name>]/cmd_vel`` (``geometry_msgs/msg/Twist``, the motion
  applied under the command), one of each per state;
- raw samples → ``/teleassist/<interface>/joy`` (``sensor_msgs/msg/Joy``).

ROS names allow only ``[A-Za-z0-9_]``: other characters of a name become
``_``. The session is left out (an MCAP file holds one session). With
``"only"`` the file holds nothing else and declares the ``ros2`` profile:
that is the file for ROS 2 tooling (rosbag2's MCAP storage, rosbags), which
reads the ROS 2 profile only. ``"also"`` keeps both kinds of channel in one
file for Foxglove, which shows JSON and CDR channels side by side.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Literal

import duckdb
import msgspec
import pyarrow as pa
import pyarrow.csv as pacsv

from teleassist import __version__
from teleassist.lake import layout, reader
from teleassist.ros2.typestore import DEFAULT_DISTRO, Distro
from teleassist.schemas import STREAM_TYPES, Header, RobotState, Stream, stream_of, tag_of
from teleassist.schemas.jsonschema import JSON_DIR

Ros2Channels = Literal["off", "also", "only"]
ROS2_CHANNELS: tuple[Ros2Channels, ...] = ("off", "also", "only")
DEFAULT_ROS2: Ros2Channels = "also"
_NOT_IN_A_ROS_NAME = re.compile(r"[^A-Za-z0-9_]")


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


def ros_topic(key_expr: str, leaf: str) -> str:
    """The ROS 2 topic of a teleassist key's ROS channel: ``teleassist/s1/raw/snp`` + ``joy`` → ``/teleassist/snp/joy``."""
    parts = key_expr.split("/")
    names = [_NOT_IN_A_ROS_NAME.sub("_", p) for p in (parts[0], *parts[3:], leaf)]
    return "/" + "/".join(n if not n[:1].isdigit() else "_" + n for n in names)


def _ros2_converters(distro: Distro) -> Callable[[str, Header], list[tuple[str, str, bytes]]]:
    """``(key_expr, msg) -> [(topic, ROS type, CDR bytes)]`` for the messages that have a ROS 2 equivalent."""
    from teleassist.ros2 import JOY, ODOMETRY, TWIST, encode_joy, encode_odometry, encode_twist
    from teleassist.ros2.convert import joy_of, odometry_of, stamp_of, twist_of
    from teleassist.ros2.typestore import typestore

    typestore(distro)  # a missing rosbags fails here, before anything is written
    raw = STREAM_TYPES[Stream.RAW]

    def convert(key: str, msg: Header) -> list[tuple[str, str, bytes]]:
        if isinstance(msg, RobotState):
            linear, angular = twist_of(msg)
            return [
                (ros_topic(key, "odom"), ODOMETRY, encode_odometry(odometry_of(msg), distro=distro)),
                (ros_topic(key, "cmd_vel"), TWIST, encode_twist(linear, angular, distro=distro)),
            ]
        if isinstance(msg, raw):
            axes, buttons = joy_of(msg)  # type: ignore[arg-type]
            return [(ros_topic(key, "joy"), JOY, encode_joy(axes, buttons, stamp_ns=stamp_of(msg), frame_id=msg.interface, distro=distro))]  # type: ignore[arg-type, attr-defined]
        return []

    return convert


def to_mcap(
    lake: Path,
    session: str,
    out: Path,
    streams: Iterable[Stream],
    start_ns: int = 0,
    end_ns: int = 2**63 - 1,
    *,
    ros2: Ros2Channels = DEFAULT_ROS2,
    distro: Distro = DEFAULT_DISTRO,
) -> int:
    """Write the session's messages in receive order to one MCAP file; returns the message count (every channel's)."""
    from mcap.writer import CompressionType, Writer

    if ros2 not in ROS2_CHANNELS:
        raise ValueError(f"ros2 must be one of {', '.join(ROS2_CHANNELS)} (got {ros2!r})")
    streams = list(streams)
    enc = msgspec.json.Encoder()
    convert = _ros2_converters(distro) if ros2 != "off" else None
    count = 0

    def write(tmp: Path) -> None:
        nonlocal count
        from teleassist.ros2.typestore import message_definition

        with tmp.open("wb") as f:
            w = Writer(f, compression=CompressionType.ZSTD)
            w.start(profile="ros2" if ros2 == "only" else "", library=f"teleassist {__version__}")
            schemas: dict[type | str, int] = {}
            channels: dict[str, int] = {}
            for recv_ns, key, msg in reader.read_session(lake, session, streams, start_ns, end_ns):
                if ros2 != "only":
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
                    w.add_message(
                        channels[topic], log_time=recv_ns, data=enc.encode(msg), publish_time=msg.t_ns, sequence=msg.seq & 0xFFFFFFFF
                    )
                    count += 1
                for topic, typename, data in convert(key, msg) if convert else ():
                    if typename not in schemas:
                        schemas[typename] = w.register_schema(
                            name=typename, encoding="ros2msg", data=message_definition(typename, distro).encode()
                        )
                    if topic not in channels:
                        channels[topic] = w.register_channel(
                            topic=topic, message_encoding="cdr", schema_id=schemas[typename], metadata={"key_expr": key}
                        )
                    w.add_message(channels[topic], log_time=recv_ns, data=data, publish_time=msg.t_ns, sequence=msg.seq & 0xFFFFFFFF)
                    count += 1
            w.finish()

    layout.write_atomic(out, write)
    return count
