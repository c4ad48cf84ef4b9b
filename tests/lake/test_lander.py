"""The landing process: same exactly-once landing as in-process, survives its own death, never outlives its owner."""

from __future__ import annotations

import io
import os
import signal
import sys
import threading
from pathlib import Path

import pytest
from lake_helpers import child_pids
from test_landing import measured, rows, segment

from teleassist.bus import wait_until
from teleassist.errors import LakeError
from teleassist.lake.compact import CompactPolicy
from teleassist.lake.ingest import landed_through, pending_segments
from teleassist.lake.lander import LanderProcess


def test_segments_land_in_the_child_with_their_counts_and_compaction(tmp_path: Path) -> None:
    lander = LanderProcess(tmp_path, "w", compact=CompactPolicy(min_files=3))
    try:
        replies = [lander.land(n, segment(tmp_path, n, [measured("s", n * 10 + i) for i in range(10)])) for n in range(3)]
    finally:
        lander.close()
    assert [r.error for r in replies] == ["", "", ""]
    assert [r.rows for r in replies] == [{"measured": 10}] * 3
    assert [r.compactions for r in replies] == [0, 0, 1]  # the third part made the partition worth merging
    assert replies[-1].done_through == landed_through(tmp_path, "w") == 2
    assert rows(tmp_path, "measured", "s")["seq"].sort().to_list() == list(range(30))
    assert not pending_segments(tmp_path, "w")


def test_a_failed_landing_is_reported_and_the_child_carries_on(tmp_path: Path) -> None:
    lander = LanderProcess(tmp_path, "w")
    try:
        failed = lander.land(0, tmp_path / "no-such-segment.wal")
        ok = lander.land(0, segment(tmp_path, 0, [measured("s", i) for i in range(5)]))
    finally:
        lander.close()
    assert "FileNotFoundError" in failed.error and failed.done_through == -1
    assert ok.error == "" and ok.rows == {"measured": 5}


def test_a_child_that_dies_during_a_request_fails_it_and_the_next_one_redoes_the_segment_exactly_once(tmp_path: Path) -> None:
    lander = LanderProcess(tmp_path, "w")
    try:
        lander.land(0, segment(tmp_path, 0, [measured("s", i) for i in range(5)]))
        (pid,) = child_pids(os.getpid(), "teleassist.lake.lander")
        stuck = tmp_path / "stuck.wal"
        os.mkfifo(stuck)  # the child blocks opening it: the request is in hand when the child dies
        killer = threading.Timer(0.5, os.kill, (pid, signal.SIGKILL))
        killer.start()
        with pytest.raises(LakeError, match=r"died \(exit code -9\); segment 1 stays in the WAL"):
            lander.land(1, stuck)
        killer.join()
        path = segment(tmp_path, 1, [measured("s", 5 + i) for i in range(5)])
        again = lander.land(1, path)
    finally:
        lander.close()
    assert again.error == "" and again.done_through == 1 and lander.deaths == 1
    assert rows(tmp_path, "measured", "s")["seq"].sort().to_list() == list(range(10))


def test_a_child_found_dead_is_replaced_and_counted(tmp_path: Path) -> None:
    lander = LanderProcess(tmp_path, "w")
    try:
        lander.start()
        (pid,) = child_pids(os.getpid(), "teleassist.lake.lander")
        os.kill(pid, signal.SIGKILL)
        assert lander._proc is not None
        assert wait_until(lambda: lander._proc.poll() is not None, 10.0)  # type: ignore[union-attr]
        landed = lander.land(0, segment(tmp_path, 0, [measured("s", 0)]))
    finally:
        lander.close()
    assert landed.rows == {"measured": 1}
    assert lander.deaths == 1 and lander.exit_code == -9


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_PDEATHSIG is Linux-only; elsewhere the child ends at EOF")
def test_the_child_dies_with_the_thread_that_started_it(tmp_path: Path) -> None:
    """What makes a SIGKILLed logger safe: its lander cannot keep writing behind a restarted logger's back."""
    lander = LanderProcess(tmp_path, "w")
    owner = threading.Thread(target=lambda: lander.land(0, segment(tmp_path, 0, [measured("s", 0)])))
    owner.start()
    owner.join()
    assert lander._proc is not None
    assert wait_until(lambda: lander._proc.poll() is not None, 10.0)  # type: ignore[union-attr]
    lander.start()  # finds it dead: killed by the kernel, not a clean exit
    lander.close()
    assert lander.deaths == 1 and lander.exit_code == -9


def test_a_garbled_reply_or_a_failed_start_is_a_lake_error_never_a_crash(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    lander = LanderProcess(tmp_path, "w")
    lander.start()
    assert lander._proc is not None and lander._proc.stdout is not None
    real = lander._proc.stdout
    monkeypatch.setattr(lander._proc, "stdout", io.BytesIO(b"not json\n"))
    with pytest.raises(LakeError, match="answered b'not json"):
        lander.land(0, segment(tmp_path, 0, [measured("s", 0)]))
    real.close()
    assert lander.deaths == 1  # the child that said it is gone; the next request gets a new one
    monkeypatch.setattr(sys, "executable", str(tmp_path / "no-python"))
    with pytest.raises(LakeError, match="cannot start the landing process"):
        lander.land(0, tmp_path / "seg.wal")
