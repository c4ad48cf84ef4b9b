"""Export a session's lake as MCAP and read it back with the ``mcap`` library (and its ROS 2 decoder) and with rosbags: channels and counts equal the lake's."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import duckdb
from mcap.reader import make_reader

from teleassist.cli import main
from teleassist.schemas import STREAM_TYPES, Stream, keys

ROS_TYPES = {"odom": "nav_msgs/msg/Odometry", "cmd_vel": "geometry_msgs/msg/Twist", "joy": "sensor_msgs/msg/Joy"}


def lake_rows(lake: Path, session: str) -> Counter[tuple[str, str]]:
    """(key_expr, message type tag) → rows, straight from the session's Parquet files with DuckDB."""
    files = sorted(str(p) for p in lake.glob(f"*/session={session}/*.parquet"))
    rows = duckdb.sql(
        "select key_expr, type, count(*) from read_parquet(?, union_by_name = true, hive_partitioning = false) group by all", params=[files]
    ).fetchall()
    return Counter({(k, t): n for k, t, n in rows})


def expected_channels(rows: Counter[tuple[str, str]]) -> tuple[Counter[str], Counter[str]]:
    """teleassist's own channels (topic /key_expr, plus /type on streams of several types) and the ROS 2 ones, with their counts."""
    own: Counter[str] = Counter()
    ros: Counter[str] = Counter()
    for (key, tag), n in rows.items():
        _, stream, name = keys.parse(key)
        own[f"/{key}/{tag}" if len(STREAM_TYPES[stream]) > 1 else f"/{key}"] += n
        if stream is Stream.STATE:
            prefix = "/teleassist" + (f"/{name}" if name else "")
            ros[f"{prefix}/odom"] += n
            ros[f"{prefix}/cmd_vel"] += n
        elif stream is Stream.RAW:
            ros[f"/teleassist/{name.replace('-', '_')}/joy"] += n
    return own, ros


def mcap_channels(path: Path) -> tuple[dict[str, str], Counter[str], Counter[str], str]:
    """topic → message encoding; counts by the summary; counts by reading every message; the profile."""
    with path.open("rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None
        encodings = {c.topic: c.message_encoding for c in summary.channels.values()}
        by_summary = Counter({summary.channels[i].topic: n for i, n in summary.statistics.channel_message_counts.items()})
        read = Counter(channel.topic for _, channel, _ in reader.iter_messages())
        return encodings, by_summary, read, reader.get_header().profile


def check_mcap_against_lake(lake: Path, session: str, out: Path) -> Counter[str]:
    """Export ``also`` and ``only``; every channel and count must match the lake; returns the ROS 2 channels' counts."""
    from mcap_ros2.decoder import DecoderFactory
    from rosbags.highlevel import AnyReader

    own, ros = expected_channels(lake_rows(lake, session))
    also, only = out / "also.mcap", out / "only.mcap"
    for path, mode in ((also, "also"), (only, "only")):
        assert (
            main(["lake", "export", "--lake", str(lake), "--session", session, "--format", "mcap", "--out", str(path), "--ros2", mode]) == 0
        )
    encodings, by_summary, read, profile = mcap_channels(also)
    assert profile == "" and by_summary == read == own + ros
    assert {t for t, e in encodings.items() if e == "cdr"} == set(ros) and {t for t, e in encodings.items() if e == "json"} == set(own)
    with also.open("rb") as f:  # the mcap library's own ROS 2 decoder reads the ROS 2 channels of the mixed file
        decoded = Counter()
        for _, channel, _, message in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=sorted(ros)):
            assert type(message).__name__ == ROS_TYPES[channel.topic.rsplit("/", 1)[1]].rsplit("/", 1)[1]
            decoded[channel.topic] += 1
    assert decoded == ros
    encodings, by_summary, read, profile = mcap_channels(only)
    assert profile == "ros2" and by_summary == read == ros and set(encodings.values()) == {"cdr"}
    with AnyReader([only]) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {t: ROS_TYPES[t.rsplit("/", 1)[1]] for t in ros}
        bagged = Counter()
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            bagged[connection.topic] += 1
    assert bagged == ros
    return ros
