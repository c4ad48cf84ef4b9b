"""`teleassist echo`, `spy` and `replay` as processes on a private bus, replay checked against a logged session."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import msgspec
import polars as pl
import pytest
from lake_helpers import deployment_file, read_all

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.schemas import MeasuredAction, RobotState, Stream

_VARIED_ACTIONS = ["Soft Puff", "Hard Puff", "", "Soft Sip", "Hard Sip"]


def tool(tmp_path: Path, bus: BusConfig, session: str, *argv: str) -> list[str]:
    return [
        sys.executable,
        "-m",
        "teleassist",
        *argv,
        "--config",
        str(deployment_file(tmp_path, session)),
        "--session",
        session,
        "--rendezvous",
        bus.rendezvous,
    ]


def action(i: int) -> MeasuredAction:
    return MeasuredAction(
        interface="snp",
        action=_VARIED_ACTIONS[i % 5],
        label=f"band{i % 3}",
        event_id=i // 4,
        magnitude=(i % 7) / 7,
        end=i % 4 == 3,
        saturated=i % 11 == 0,
    )


def test_echo_prints_one_stream_as_json_lines(tmp_path: Path, bus: BusConfig, session_id: str) -> None:
    proc = subprocess.Popen(
        tool(tmp_path, bus, session_id, "echo", "measured", "--count", "5", "--meta"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    with Node(service="pub", session=session_id, bus=bus) as node:
        pub = node.publisher(Stream.MEASURED, "snp")
        other = node.publisher(Stream.STATE, "sim")
        assert pub.wait_matched(20.0), proc.stderr
        sent = []
        for i in range(5):
            other.publish(RobotState(x=0.0, y=0.0, theta=0.0, mode="x"))  # another stream: not printed
            sent.append(msgspec.to_builtins(pub.publish(action(i))))
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    lines = [json.loads(line) for line in out.splitlines()]
    assert [x["msg"] for x in lines] == sent
    assert {x["key_expr"] for x in lines} == {f"teleassist/{session_id}/measured/snp"} and all(x["recv_ns"] > 0 for x in lines)


def test_spy_once_reports_rate_bandwidth_and_last_message_per_key(tmp_path: Path, bus: BusConfig, session_id: str) -> None:
    proc = subprocess.Popen(
        tool(tmp_path, bus, session_id, "spy", "--once", "--json", "--duration", "3"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    with Node(service="pub", session=session_id, bus=bus) as node:
        pub = node.publisher(Stream.MEASURED, "snp")
        assert pub.wait_matched(20.0)
        for i in range(50):
            pub.publish(action(i))
        node.put_raw(pub.key_expr, b"\xc1 not msgpack")
        out, err = proc.communicate(timeout=30)
    assert proc.returncode == 0, err
    rows = {r["key_expr"]: r for r in map(json.loads, out.splitlines())}
    row = rows[f"teleassist/{session_id}/measured/snp"]
    assert (row["count"], row["errors"], row["type"]) == (51, 1, "measured_action")
    assert row["rate_hz"] > 0 and row["bandwidth_bps"] > 0
    assert json.loads(row["last"])["seq"] == 49


def logged_session(tmp_path: Path, bus: BusConfig, logger_factory, n: int = 300) -> tuple[Path, pl.DataFrame]:
    """A session 'orig' with n measured actions and some robot states, logged by a real logger; the logger is stopped."""
    lake = tmp_path / "lake"
    logger = logger_factory("orig", lake, "all_sessions=true")
    with Node(service="adapter", session="orig", bus=bus) as node:
        logger.start(node)
        pub = node.publisher(Stream.MEASURED, "snp")
        state = node.publisher(Stream.STATE, "sim")
        assert pub.wait_matched(10.0)
        for i in range(n):
            pub.publish(action(i), origin_ns=time.time_ns() - 1_000)
            if i % 10 == 0:
                state.publish(RobotState(x=i * 0.01, y=0.0, theta=0.0, mode="x"))
            time.sleep(0.001)
        assert wait_until(lambda: logger.received() >= n + n // 10, 20.0)
    assert logger.stop() == 0
    return lake, read_all(lake, Stream.MEASURED).sort("seq")


FIELDS = [
    "type",
    "schema_version",
    "source",
    "boot_ns",
    "seq",
    "t_ns",
    "origin_ns",
    "interface",
    "action",
    "label",
    "event_id",
    "magnitude",
    "end",
    "saturated",
]


@pytest.mark.slow
def test_replay_reproduces_a_logged_session_exactly_and_restamps_loops_and_windows(tmp_path: Path, bus: BusConfig, logger_factory) -> None:
    lake, original = logged_session(tmp_path, bus, logger_factory)
    logger = logger_factory("orig", lake, "all_sessions=true", instance="logger2")
    with Node(service="probe", session="orig", bus=bus) as probe:
        logger.start(probe)
        first = original["recv_ns"].min()
        window = original.filter((pl.col("recv_ns") >= first + 100_000_000) & (pl.col("recv_ns") <= first + 200_000_000))
        for argv in (
            ["--as-session", "copy", "--streams", "measured", "--fast"],
            ["--as-session", "loop", "--streams", "measured", "--fast", "--restamp", "--loop", "2"],
            ["--as-session", "window", "--streams", "measured", "--speed", "4", "--start", "0.1", "--end", "0.2"],
            [
                "--as-session",
                "over",
                "--streams",
                "measured",
                "--fast",
                "--override",
                "measured.label=replayed",
                "--override",
                "measured.magnitude=0.5",
            ],
        ):
            done = subprocess.run(
                [*tool(tmp_path, bus, "orig", "replay", "--lake", str(lake), *argv)], capture_output=True, text=True, timeout=60
            )
            assert done.returncode == 0, done.stderr
            assert "no subscriber" not in done.stderr
        expected = original.height * 5 + window.height
        assert wait_until(lambda: logger.received() >= expected, 20.0)
    assert logger.stop() == 0
    measured = read_all(lake, Stream.MEASURED)
    by = {s: measured.filter(pl.col("session") == s).sort("recv_ns") for s in ("orig", "copy", "loop", "window", "over")}
    assert by["orig"].height == original.height  # nothing was replayed into the original session

    # verbatim: every field of every message, in order; only the session (key and partition) differs
    assert by["copy"].select(FIELDS).equals(original.select(FIELDS))
    assert by["copy"]["key_expr"].unique().to_list() == ["teleassist/copy/measured/snp"]

    # restamped loop: the inputs twice, with fresh continuous headers, so no consumer drops the second pass
    loop = by["loop"]
    assert loop["seq"].to_list() == list(range(2 * original.height))
    assert loop["source"].unique().to_list()[0].startswith("replay-")
    assert loop["action"].to_list() == original["action"].to_list() * 2
    # origin_ns is shifted with the message, so t_ns - origin_ns (the latency it had) is kept, up to the stamping delay
    kept = (loop["t_ns"] - loop["origin_ns"]).to_numpy() - ((original["t_ns"] - original["origin_ns"]).to_list() * 2)
    assert (kept >= 0).all() and (kept < 50_000_000).all()

    # a time window selects by receive time
    assert by["window"]["seq"].to_list() == window["seq"].to_list()

    # overrides change exactly the named fields (replacing a live source with a variant of it)
    assert by["over"]["label"].unique().to_list() == ["replayed"] and by["over"]["magnitude"].unique().to_list() == [0.5]
    same = [f for f in FIELDS if f not in ("label", "magnitude")]
    assert by["over"].select(same).equals(original.select(same))
