"""A logger that crashes or is down loses nothing the publishers' history covers, and records what it could not cover.

An independent subscriber records every message of a live session; the
lake is compared with it message by message (key, source, boot, seq):

* the logger SIGKILLed at random moments and restarted by the supervisor:
  0 missing, 0 duplicated, for every stream;
* the logger stopped for 5 s and started again (outside the supervisor):
  with the default history, 0 missing; with a history of a few samples,
  what is missing is exactly the gaps the lake records, per publisher and
  with their sequence ranges, and the analysis flags every trial that
  overlaps them.
"""

from __future__ import annotations

import csv
import os
import random
import signal
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import duckdb
import polars as pl
import pytest
from live_session import INSTANCES, LiveSession, Recorder, live, session_toml

from teleassist.analysis.report import analyze
from teleassist.analysis.views import UNMEASURED_STREAMS, connect
from teleassist.bus import wait_until
from teleassist.lake import layout
from teleassist.lake.tables import GAPS, LOSS_KINDS
from teleassist.schemas import Stream, keys

pytestmark = pytest.mark.slow

Message = tuple[str, str, int, int]
"""(key_expr, source, boot_ns, seq): a message's identity in the lake."""


def landed(lake: Path) -> list[Message]:
    con = duckdb.connect()
    rows: list[Message] = []
    for stream in Stream:
        if any(layout.parts(lake, stream)):
            rows += con.execute(
                "select key_expr, source, boot_ns, seq from read_parquet(?, union_by_name = true)", [layout.glob(lake, stream)]
            ).fetchall()
    return rows


def seen(s: LiveSession, rec: Recorder, *, logger_killed_at: list[int] = ()) -> set[Message]:  # type: ignore[assignment]
    """What the recorder saw that the logger can have: not its farewell beat (sent after it stopped recording), nor
    the beats of a killed logger's last second (in its memory and its own cache, both gone with it)."""
    own = keys.key(s.session, Stream.HEARTBEAT, "logger")
    farewell = {(own, "logger", b.boot_ns, b.seq) for _, b in rec.beats if b.instance == "logger" and b.state == "stopping"}
    dying = {
        (h.key_expr, h.source, h.boot_ns, h.seq)
        for h in rec.headers
        if h.key_expr == own and any(k - 1_000_000_000 <= h.t_ns <= k for k in logger_killed_at)
    }
    return {(h.key_expr, h.source, h.boot_ns, h.seq) for h in rec.headers} - farewell - dying


def per_stream(messages: set[Message]) -> dict[str, int]:
    return dict(Counter(keys.parse(k)[1].value for k, *_ in messages))


def recordings(s: LiveSession) -> int:
    """How often the session's logger has declared its recordings (each start that got that far)."""
    log = s.log_dir / "logger.log"
    return log.read_text().count("msg=recording") if log.exists() else 0


def wait_moving(rec: Recorder) -> None:
    t = time.time_ns()
    assert wait_until(lambda: rec.moving_since(t), 60.0, 0.01), "the robot never moved"


@pytest.fixture
def supervised(tmp_path: Path) -> Iterator[tuple[LiveSession, Recorder]]:
    yield from live(tmp_path, session_toml())


def test_a_logger_killed_at_random_moments_loses_nothing_and_lands_nothing_twice(supervised: tuple[LiveSession, Recorder]) -> None:
    s, rec = supervised
    rng = random.Random(22)
    kills = []
    for _ in range(3):
        wait_moving(rec)
        time.sleep(rng.uniform(0.0, 2.0))
        starts = len(s.starts("logger"))
        kills.append(time.time_ns())
        recording = recordings(s)
        os.kill(s.pid("logger"), signal.SIGKILL)  # perhaps still starting: a random moment
        assert wait_until(lambda: len(s.starts("logger")) > starts, 30.0), s.output()
    # the last one recovers what the others missed once it records; stopping the session before would end it first
    assert wait_until(lambda: recordings(s) > recording, 60.0), s.output()
    wait_moving(rec)
    time.sleep(2.0)
    # three crashes make an unstable session, and up says so (exit 1) though nothing was lost
    assert s.stop() == 1 and "logger exited 3 times" in s.output(), s.output()
    rows = landed(s.lake)
    missing = seen(s, rec, logger_killed_at=kills) - set(rows)
    assert len(rec.headers) > 1000
    assert not missing, f"not in the lake: {per_stream(missing)}, e.g. {sorted(missing)[:3]}"
    assert len(rows) == len(set(rows)), f"landed twice: {per_stream({r for r, n in Counter(rows).items() if n > 1})}"


@pytest.fixture
def unsupervised(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator[tuple[LiveSession, Recorder]]:
    """The session without its logger: the test runs it."""
    yield from live(tmp_path, session_toml(extra=request.param), instances=tuple(i for i in INSTANCES if i != "logger"))


def trial_markers_after(s: LiveSession, rec: Recorder, t_ns: int) -> int:
    key = keys.key(s.session, Stream.TRIAL)
    return sum(1 for h in list(rec.headers) if h.key_expr == key and h.t_ns > t_ns)


def logger_down(s: LiveSession, rec: Recorder, down_s: float, *, trials_after: int = 0) -> tuple[int, int]:
    """Run the logger, stop it (SIGINT) for ``down_s`` while the robot moves, start it again, wait for the markers of
    ``trials_after`` trials, stop the session; the outage's window, from the stop request to recording again."""
    logger = s.run_logger()
    wait_moving(rec)
    t_down = time.time_ns()  # it stops recording at once (its landing may take a while on a busy host)
    logger.send_signal(signal.SIGINT)
    assert logger.wait(60) == 0
    time.sleep(down_s)
    logger = s.run_logger()
    t_up = time.time_ns()  # recording again
    wait_moving(rec)
    assert wait_until(lambda: trial_markers_after(s, rec, t_up) >= 2 * trials_after, 180.0, 0.2), "the trials did not finish"
    time.sleep(2.0)
    assert s.stop() == 0
    logger.send_signal(signal.SIGINT)
    assert logger.wait(60) == 0
    return t_down, t_up


@pytest.mark.parametrize("unsupervised", [""], indirect=True)
def test_a_logger_down_for_5_s_loses_nothing_within_the_history(unsupervised: tuple[LiveSession, Recorder]) -> None:
    s, rec = unsupervised
    logger_down(s, rec, 5.0)
    rows = landed(s.lake)
    missing = seen(s, rec) - set(rows)
    assert not missing, f"not in the lake: {per_stream(missing)}, e.g. {sorted(missing)[:3]}"
    assert len(rows) == len(set(rows))
    gaps = list((s.lake / GAPS).glob("*/*.parquet"))
    assert not gaps or pl.read_parquet(gaps).filter(pl.col("kind").is_in(LOSS_KINDS)).is_empty()


TINY_HISTORY = "".join(f"[bus.history.{stream.value}]\nsamples = 8\n" for stream in Stream)
"""Eight messages per publisher: a 5 s outage is far beyond it."""


@pytest.mark.parametrize("unsupervised", [TINY_HISTORY], indirect=True)
def test_beyond_the_history_the_lake_records_each_gap_and_the_analysis_flags_its_trials(
    unsupervised: tuple[LiveSession, Recorder], tmp_path: Path
) -> None:
    s, rec = unsupervised
    t_down, t_up = logger_down(s, rec, 5.0, trials_after=2)
    rows = landed(s.lake)
    assert len(rows) == len(set(rows))
    missing = seen(s, rec) - set(rows)
    assert per_stream(missing).get("measured", 0) > 10 and per_stream(missing).get("state", 0) > 10
    # every missing message is inside a recorded gap of its publisher, and every recorded gap is missing
    # ("joined": the first logger came after the session started, and the history of 8 did not reach back to seq 0)
    gaps = pl.read_parquet(list((s.lake / GAPS).glob("*/*.parquet"))).filter(pl.col("kind").is_in(["gap", "joined"]))
    recorded = {
        (k, src, boot, seq)
        for k, src, boot, prev, last in gaps.select("key_expr", "source", "boot_ns", "prev_seq", "seq").iter_rows()
        for seq in range(prev + 1, last)
    }
    assert missing <= recorded, f"missing but in no gap: {per_stream(missing - recorded)}"
    assert not recorded & set(rows), f"in a gap but landed: {per_stream(recorded & set(rows))}"  # (the rest: before the recorder)
    # the gaps' publication windows are the outage
    outage = gaps.filter(pl.col("kind") == "gap")
    assert outage["from_ns"].min() >= t_down - 2_000_000_000 and outage["to_ns"].max() <= t_up + 10_000_000_000

    out = tmp_path / "analysis"
    analysis = analyze(s.lake, out, figures=False)
    with open(out / "trials.csv", newline="") as f:
        trials = list(csv.DictReader(f))
    measured = outage.filter(~pl.col("stream").is_in(list(UNMEASURED_STREAMS)))
    spans = list(zip(measured["from_ns"], measured["to_ns"], strict=True))
    windows = connect(s.lake).sql("select trial_id, start_ns, end_ns from trials where end_ns is not null").fetchall()
    overlapping = {t for t, a, b in windows if any(lo <= b and hi >= a for lo, hi in spans)}
    flagged = {r["trial_id"] for r in trials if r["incomplete"] == "true"}
    assert overlapping, "a 5 s outage in the middle of a session overlaps a trial"
    assert flagged == overlapping
    assert all(int(r["missing_messages"]) > 0 for r in trials if r["incomplete"] == "true")
    assert sum("overlaps a loss in the lake" in c for c in analysis.checks) == len(flagged)
