"""The logger as a process on a real Zenoh bus: SIGKILL loses nothing, sessions stay apart, stop lands all."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import threading
import time
import tomllib
from collections.abc import Callable
from pathlib import Path

import duckdb
import msgspec
import polars as pl
import pytest
from lake_helpers import LoggerProcess, child_pids, read_all

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.lake import layout
from teleassist.lake.ingest import pending_segments
from teleassist.lake.tables import GAPS, LOSS_KINDS
from teleassist.schemas import MeasuredAction, RobotState, Stream


class Traffic:
    """Publishes measured actions and robot states continuously from a thread until stopped."""

    def __init__(self, node: Node, interval_s: float = 0.0002) -> None:
        self.measured = node.publisher(Stream.MEASURED, "snp")
        self.state = node.publisher(Stream.STATE, "sim")
        self.interval_s = interval_s
        self.sent = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self) -> None:
        i = 0
        while not self._stop.is_set():
            self.measured.publish(MeasuredAction(interface="snp", action="Soft Puff", event_id=i))
            if i % 10 == 0:
                self.state.publish(RobotState(trial_id=f"t{i}", x=0.1 * i, y=0.0, theta=0.0, mode="x"))
            i += 1
            self.sent = i
            time.sleep(self.interval_s)

    def __enter__(self) -> Traffic:
        # A put before the logger's subscription reached this node goes to nobody, and no history query comes for it:
        # the logger asks the publishers it finds when it declares its recording, and this one came later.
        assert self.measured.wait_matched(10.0) and self.state.wait_matched(10.0)
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._thread.join()


def quiet(logger: LoggerProcess, for_s: float = 1.0) -> Callable[[], bool]:
    """A predicate true once the logger's received count has not changed for ``for_s``."""
    last = [-1, time.monotonic()]

    def check() -> bool:
        n = logger.received()
        if n != last[0]:
            last[:] = [n, time.monotonic()]
        return time.monotonic() - last[1] >= for_s

    return check


def runs(seqs: list[int]) -> list[tuple[int, int]]:
    """Maximal runs of consecutive numbers as (first, length)."""
    out: list[tuple[int, int]] = []
    for s in seqs:
        if out and s == out[-1][0] + out[-1][1]:
            out[-1] = (out[-1][0], out[-1][1] + 1)
        else:
            out.append((s, 1))
    return out


BIG_HISTORY = "[bus.history.measured]\nsamples = 500000\n[bus.history.state]\nsamples = 50000\n"
"""Room for everything the test publishes, so that a slow restart on a busy host never outlasts the cache."""


@pytest.mark.slow
def test_sigkill_at_any_moment_loses_nothing_the_publishers_kept(tmp_path: Path, bus: BusConfig, session_id: str, logger_factory) -> None:
    """Three SIGKILLs while a publisher sends thousands of messages a second: each restarted logger recovers from
    the publishers' history what was published while it was down, so the lake holds every message exactly once."""
    lake = tmp_path / "lake"
    # rotate and compact constantly, so kills land during WAL writes, Parquet commits and folder swaps alike
    settings = ("rotate_s=0.05", "compact_min_files=3", "wal_fsync=never", "streams=['measured','state']")
    logger = logger_factory(session_id, lake, *settings, config=BIG_HISTORY)
    rng = random.Random(6)
    publisher_bus = msgspec.convert({**msgspec.to_builtins(bus), **tomllib.loads(BIG_HISTORY)["bus"]}, BusConfig)
    with Node(service="pub", session=session_id, bus=publisher_bus) as node:
        logger.start(node)
        with Traffic(node) as pub:
            for _ in range(3):
                assert wait_until(lambda: logger.received() > 200, 10.0), logger.output()
                time.sleep(rng.uniform(0.05, 0.6))
                logger.kill()
                assert pending_segments(lake, "logger"), "a killed logger leaves its WAL behind"
                logger.start(node)
            assert wait_until(lambda: logger.received() > 200, 10.0)
        sent = pub.sent
        assert wait_until(quiet(logger), 30.0), logger.output()  # the last incarnation has taken everything it will get
        assert logger.stop() == 0, logger.output()
    assert not pending_segments(lake, "logger"), "a clean stop lands the whole WAL"

    measured = read_all(lake, Stream.MEASURED)  # every file through DuckDB and Polars
    read_all(lake, Stream.STATE)
    seqs = measured.filter(pl.col("key_expr").str.ends_with("/measured/snp"))["seq"].sort().to_list()
    assert seqs == list(range(sent)), f"{len(runs(seqs))} runs: {runs(seqs)[:5]}"
    gaps = pl.read_parquet(str(lake / GAPS / "*" / "*.parquet")) if list(lake.glob(f"{GAPS}/*/*.parquet")) else pl.DataFrame()
    assert gaps.is_empty() or gaps.filter(pl.col("kind").is_in(LOSS_KINDS)).is_empty(), "nothing recovered is marked a gap"
    assert all(layout.is_part(p) for p in lake.glob("*/session=*/*") if not p.name.startswith("."))


def test_two_concurrent_sessions_land_in_their_own_partitions(tmp_path: Path, bus: BusConfig, logger_factory) -> None:
    lake = tmp_path / "lake"
    logger = logger_factory("a", lake, "all_sessions=true", "rotate_s=0.2")
    with Node(service="pa", session="a", bus=bus) as na, Node(service="pb", session="b", bus=bus) as nb:
        logger.start(na)
        pubs = {"a": na.publisher(Stream.MEASURED, "snp"), "b": nb.publisher(Stream.MEASURED, "snp")}
        for p in pubs.values():
            assert p.wait_matched(10.0)

        def send(session: str) -> None:
            for i in range(3000):
                pubs[session].publish(MeasuredAction(interface="snp", action=f"{session}-{i}", event_id=i))

        threads = [threading.Thread(target=send, args=(s,)) for s in pubs]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert wait_until(lambda: logger.received() >= 6000, 20.0)
        assert logger.stop() == 0, logger.output()
    assert layout.sessions(lake) == ["a", "b"]
    con = duckdb.connect()
    rows = con.execute(
        "select session, count(*), count(distinct seq), bool_and(starts_with(action, session || '-')), bool_and(key_expr = 'teleassist/' || session || '/measured/snp')"
        " from read_parquet(?, hive_partitioning = true) group by session order by session",
        [layout.glob(lake, Stream.MEASURED)],
    ).fetchall()
    assert rows == [("a", 3000, 3000, True, True), ("b", 3000, 3000, True, True)]


def test_a_second_logger_on_the_same_wal_refuses_to_start(tmp_path: Path, bus: BusConfig, session_id: str, logger_factory) -> None:
    lake = tmp_path / "lake"
    first = logger_factory(session_id, lake).start()
    second = logger_factory(session_id, lake)
    done = subprocess.run([*second.argv, "--set", "metrics_port=-1"], capture_output=True, text=True, timeout=60)
    assert done.returncode == 1
    assert "in use by another logger" in done.stderr
    assert first.stop() == 0


def _thread_niceness(pid: int) -> set[int]:
    """The niceness of every thread of a process (Linux keeps one per thread; /proc/PID/task/TID/stat field 19)."""
    found = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            found.add(int(task.joinpath("stat").read_text().rsplit(")", 1)[1].split()[16]))
        except (OSError, IndexError):  # a thread that ended meanwhile
            continue
    return found


def test_the_logger_and_its_landing_process_yield_the_cores(tmp_path: Path, bus: BusConfig, session_id: str, logger_factory) -> None:
    """Every thread of both, Zenoh's included, runs 10 nicer than it was started: the control path gets the cores first."""
    logger = logger_factory(session_id, tmp_path / "lake").start()
    assert logger.proc is not None
    pid = logger.proc.pid
    assert wait_until(lambda: len(child_pids(pid, "teleassist.lake.lander")) == 1, 10.0), logger.output()
    (lander,) = child_pids(pid, "teleassist.lake.lander")
    expected = {min(os.nice(0) + 10, 19)}
    assert _thread_niceness(pid) == expected
    assert _thread_niceness(lander) == expected
    assert logger.stop() == 0


def test_a_killed_landing_process_is_replaced_and_loses_nothing(tmp_path: Path, bus: BusConfig, session_id: str, logger_factory) -> None:
    lake = tmp_path / "lake"
    logger = logger_factory(session_id, lake, "rotate_s=0.1", "streams=['measured']")  # idle until we publish
    with Node(service="pub", session=session_id, bus=bus) as node:
        logger.start(node)
        assert logger.proc is not None
        pid = logger.proc.pid
        pub = node.publisher(Stream.MEASURED, "snp")
        assert pub.wait_matched(10.0)
        assert wait_until(lambda: len(child_pids(pid, "teleassist.lake.lander")) == 1, 10.0)
        (lander,) = child_pids(pid, "teleassist.lake.lander")
        os.kill(lander, signal.SIGKILL)
        for i in range(500):
            pub.publish(MeasuredAction(interface="snp", action="Soft Puff", event_id=i))
        assert wait_until(lambda: logger.received() >= 500, 20.0), logger.output()
        assert wait_until(lambda: logger.metric("teleassist_logger_segments_landed_total") >= 1, 20.0), logger.output()
        (replacement,) = child_pids(pid, "teleassist.lake.lander")
        assert replacement != lander
        assert logger.metric("teleassist_service_errors_total") == 1  # reported (the heartbeats carry the same count)
        assert "the landing process had died" in logger.output() and "exit_code=-9" in logger.output()
        assert logger.stop() == 0, logger.output()
    assert read_all(lake, Stream.MEASURED)["seq"].sort().to_list() == list(range(500))


def _rss_mb(pid: int) -> float:
    text = Path(f"/proc/{pid}/status").read_text()
    return int(next(line.split()[1] for line in text.splitlines() if line.startswith("VmRSS:"))) / 1024


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/status").exists(), reason="reads resident memory from /proc")
def test_the_loggers_memory_stays_flat_under_a_steady_stream(tmp_path: Path, bus: BusConfig, session_id: str, logger_factory) -> None:
    """Thousands of messages a second for 40 s: after a warm-up, the logger process's resident memory does not grow with
    what went through it (its landing process is another process, whose working set is one segment)."""
    logger = logger_factory(session_id, tmp_path / "lake", "rotate_s=0.5")
    samples: list[float] = []
    with Node(service="pub", session=session_id, bus=bus) as node:
        logger.start(node)
        assert logger.proc is not None
        with Traffic(node, interval_s=0.0003):
            t0 = time.monotonic()
            while time.monotonic() - t0 < 40.0:
                time.sleep(1.0)
                if time.monotonic() - t0 >= 10.0:  # warm-up: imports done, buffers at their working size
                    samples.append(_rss_mb(logger.proc.pid))
        assert logger.stop() == 0, logger.output()
    third = len(samples) // 3
    growth = sum(samples[-third:]) / third - sum(samples[:third]) / third
    print(f"\nlogger RSS after warm-up: {samples[0]:.1f} -> {samples[-1]:.1f} MB, growth {growth:+.2f} MB over {len(samples)} s")
    assert growth < 4.0, samples  # flat: a creep of even 0.2 MB/s would be over 5 MB here
