"""Fault injection during a live synthetic-user session: SIGKILL each service in turn, then SIGSTOP one.

Whenever the command path breaks, the robot stops within the watchdog's
200 ms; the supervisor restarts the service; the session carries on (the
robot moves again); afterwards every file in the lake reads, and the lake
holds every message an independent subscriber saw, once, those published
while the logger was down included (the publishers' history), but for what
a killed service was putting as it died.
"""

from __future__ import annotations

import os
import re
import signal
import time
from collections.abc import Iterator
from pathlib import Path

import duckdb
import polars as pl
import pyarrow.parquet as pq
import pytest
from live_session import COMMAND_PATH, INSTANCES, LiveSession, Recorder, live, session_toml

from teleassist.bus import wait_until
from teleassist.lake import layout
from teleassist.runtime.health import check
from teleassist.schemas import Stream, keys

pytestmark = pytest.mark.slow

WATCHDOG_MS = 200.0
FRAME_MS = 20.0
"""The simulator publishes a robot state every 20 ms: a stop is seen at most one frame after it happens."""


@pytest.fixture
def session(tmp_path: Path) -> Iterator[tuple[LiveSession, Recorder]]:
    yield from live(tmp_path, session_toml())


def wait_moving(rec: Recorder, timeout_s: float = 60.0) -> None:
    t = time.time_ns()
    assert wait_until(lambda: rec.moving_since(t), timeout_s, 0.005), "the robot never moved"


def healthy(s: LiveSession, instances: tuple[str, ...] | list[str]) -> bool:
    try:
        return all(r.healthy for r in check(s.bus, s.session, list(instances), timeout_s=1.0))
    except Exception:
        return False


def watchdog_stops(s: LiveSession, silent: str) -> int:
    """Watchdog stops the simulator logged that name ``silent`` among the silent upstreams."""
    log = (s.log_dir / "simulator.log").read_text()
    return len(re.findall(rf'msg="watchdog: an upstream went silent; the robot stopped" silent=\S*\b{silent}\b', log))


def test_faults_stop_the_robot_restart_the_service_and_lose_nothing(session: tuple[LiveSession, Recorder]) -> None:
    s, rec = session
    stops_ms: dict[str, float] = {}
    logger_down: list[tuple[int, int]] = []
    killed: list[tuple[str, int]] = []
    for victim in (*COMMAND_PATH, "logger", "simulator"):
        wait_moving(rec)
        starts = len(s.starts(victim))
        t_kill = time.time_ns()
        os.kill(s.pid(victim), signal.SIGKILL)
        killed.append((victim, t_kill))
        if victim in COMMAND_PATH:
            assert wait_until(lambda: rec.first_stop_after(t_kill) is not None, 5.0), f"the robot did not stop after {victim} died"
            stop = rec.first_stop_after(t_kill)
            assert stop is not None
            stops_ms[victim] = (stop.t_ns - t_kill) / 1e6
        elif victim == "simulator":  # the robot is the simulator: no state is published until the new one starts, standing
            assert wait_until(lambda: len(s.starts("simulator")) > starts, 15.0)
            t_restart = time.time_ns()
            assert wait_until(lambda: (st := rec.last_state()) is not None and st.t_ns > t_restart, 30.0)
            first = next(st for st in rec.states if st.t_ns > t_restart)
            assert not first.moving
        assert wait_until(lambda: s.said(f"{victim} exited with signal 9"), 10.0), s.output()
        assert wait_until(lambda: len(s.starts(victim)) > starts, 15.0), s.output()
        assert wait_until(lambda: healthy(s, [victim]), 30.0, 0.2), f"{victim} did not come back"
        if victim == "logger":
            back = rec.beat_after("logger", t_kill)
            assert back is not None
            logger_down.append((t_kill, back))
    print(f"\nstop after SIGKILL, ms: {stops_ms}")

    # SIGSTOP: a stalled policy keeps its liveliness token but its heartbeats stop
    wait_moving(rec)
    victim = s.pid("policy")
    stalls_before = watchdog_stops(s, "policy")
    t_stall = time.time_ns()
    os.kill(victim, signal.SIGSTOP)
    try:
        assert wait_until(lambda: rec.first_stop_after(t_stall) is not None, 5.0), "the robot did not stop when policy stalled"
        stall_ms = (rec.first_stop_after(t_stall).t_ns - t_stall) / 1e6  # type: ignore[union-attr]
        (policy,) = check(s.bus, s.session, ["policy"], timeout_s=1.0)
        assert not policy.healthy, policy.describe()  # `teleassist health` (a compose healthcheck) sees the stall
        assert wait_until(lambda: watchdog_stops(s, "policy") > stalls_before, 5.0)  # and the simulator's watchdog named it
    finally:
        os.kill(victim, signal.SIGCONT)
    print(f"stop after SIGSTOP of policy: {stall_ms:.0f} ms")
    stops_ms["policy stalled"] = stall_ms
    assert wait_until(lambda: healthy(s, INSTANCES), 30.0, 0.2)
    wait_moving(rec)  # the session carries on

    assert s.stop() == 0
    check_lake(s, rec, logger_down, killed)
    assert all(ms <= WATCHDOG_MS for ms in stops_ms.values()), f"stop after the command path broke, ms: {stops_ms}"


def check_lake(s: LiveSession, rec: Recorder, logger_down: list[tuple[int, int]], killed: list[tuple[str, int]]) -> None:
    """Every file reads, and the lake holds exactly once every message an independent subscriber saw: what was
    published while the logger was down comes from the publishers' history. Only the last puts of a SIGKILLed
    service may be missing (see ``died_sending``)."""
    parts = list(layout.parts(s.lake))
    assert parts and not (s.lake / layout.QUARANTINE_DIR).exists()
    for part in parts:  # every file reads, by pyarrow, DuckDB and Polars
        pq.read_table(part)
    con = duckdb.connect()
    rows: list[tuple[str, str, int, int]] = []
    for stream in {p.parent.parent.name for p in parts}:
        glob = layout.glob(s.lake, stream)
        assert pl.scan_parquet(glob, hive_partitioning=True, missing_columns="insert").collect().height > 0
        rows += con.execute("SELECT key_expr, source, boot_ns, seq FROM read_parquet(?, union_by_name = true)", [glob]).fetchall()
    landed = set(rows)
    duplicated = len(rows) - len(landed)

    # A killed logger's own heartbeats of its last moment were in its memory and in its own cache, both gone with it;
    # and its farewell heartbeat is sent after it stopped recording.
    killed_logger = {b.boot_ns for t, b in rec.beats if b.instance == "logger" and any(t <= down for down, _ in logger_down)}

    def logger_cannot_have(h) -> bool:  # type: ignore[no-untyped-def]
        own = h.key_expr == keys.key(s.session, Stream.HEARTBEAT, "logger")
        return own and h.boot_ns in killed_logger and any(down - 1_000_000_000 <= h.t_ns <= down for down, _ in logger_down)

    farewell = {
        (keys.key(s.session, Stream.HEARTBEAT, "logger"), "logger", b.boot_ns, b.seq)
        for _, b in rec.beats
        if b.instance == "logger" and b.state == "stopping"
    }
    expected = {(h.key_expr, h.source, h.boot_ns, h.seq) for h in rec.headers if not logger_cannot_have(h)} - farewell
    missing = expected - landed

    # What a SIGKILLed service was putting when it died may have reached the recorder's link and not the logger's, and
    # its only other copy (the history) died with it (a killed adapter's last raw sample, in one of 11 runs under load).
    # Such a loss is the tail of the killed incarnation's messages on a key, sent in its last second; a hole elsewhere is a loss.
    boot_of = {
        (v, max(((t, b.boot_ns) for t, b in rec.beats if b.instance == v and t <= t_kill), default=(0, 0))[1]): t_kill
        for v, t_kill in killed
    }
    sent_ns = {(h.key_expr, h.source, h.boot_ns, h.seq): h.t_ns for h in rec.headers}
    top: dict[tuple[str, str, int], int] = {}
    for key_expr, source, boot_ns, seq in landed:
        top[(key_expr, source, boot_ns)] = max(seq, top.get((key_expr, source, boot_ns), -1))

    def died_sending(m: tuple[str, str, int, int]) -> bool:
        key_expr, source, boot_ns, seq = m
        t_kill = boot_of.get((source, boot_ns))
        return t_kill is not None and t_kill - 1_000_000_000 <= sent_ns[m] <= t_kill and seq > top.get((key_expr, source, boot_ns), -1)

    tails = {m for m in missing if died_sending(m)}
    print(f"last puts of killed services not in the lake: {sorted(tails)}")
    missing -= tails
    by_stream: dict[str, int] = {}
    for key_expr, *_ in missing:
        by_stream[keys.parse(key_expr)[1].value] = by_stream.get(keys.parse(key_expr)[1].value, 0) + 1
    assert len(expected) > 1000
    assert not missing, f"{len(missing)} of {len(expected)} messages are not in the lake ({by_stream}), e.g. {sorted(missing)[:5]}"
    assert duplicated == 0, f"{duplicated} messages landed twice"
