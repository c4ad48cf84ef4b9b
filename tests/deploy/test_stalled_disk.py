"""The lake's disk stalls for 10 s during a live session: the robot is commanded throughout, the logger stays up and
then catches up, and every message is in the lake afterwards; in either profile (the control stages as processes of
their own, or co-located in one).

The lake is an ext4 file system in a loop device, frozen with ``fsfreeze``
(every write to it blocks until it is thawed, as on a disk that stopped
answering). Needs root and a free loop device; skips otherwise.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import time
from collections.abc import Iterator
from pathlib import Path

import pytest
from live_session import INSTANCES, LiveSession, Recorder, session_toml
from test_logger_history import landed, per_stream, seen

from teleassist.bus import wait_until
from teleassist.runtime.health import check

pytestmark = pytest.mark.slow

STALL_S = 10.0


def _run(*argv: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(argv, capture_output=True, text=True, timeout=60)


@pytest.fixture
def frozen_lake(tmp_path: Path) -> Iterator[Path]:
    """``tmp_path/lake`` as its own loop-mounted ext4 file system."""
    if os.geteuid() != 0 or not all(shutil.which(t) for t in ("mkfs.ext4", "mount", "umount", "fsfreeze")):
        pytest.skip("a stalled disk needs root, mkfs.ext4, mount and fsfreeze")
    image, mount = tmp_path / "lake.img", tmp_path / "lake"
    mount.mkdir()
    with image.open("wb") as f:
        f.truncate(512 << 20)
    if _run("mkfs.ext4", "-q", "-F", str(image)).returncode or _run("mount", "-o", "loop", str(image), str(mount)).returncode:
        pytest.skip("cannot mount a loop device here")
    try:
        yield mount
    finally:
        _run("fsfreeze", "-u", str(mount))
        _run("umount", str(mount))


def watchdog_stops(s: LiveSession) -> int:
    return len(re.findall(r"watchdog: an upstream went silent", s.log("simulator").read_text()))


@pytest.mark.parametrize("profile", ["local", "colocated"])
def test_a_stalled_lake_disk_never_stops_the_robot_and_loses_nothing(frozen_lake: Path, tmp_path: Path, profile: str) -> None:
    s = LiveSession(tmp_path, session_toml(), profile=profile)
    assert s.lake == frozen_lake
    s.start()
    rec = Recorder(s.bus, s.session)
    try:
        t = time.time_ns()
        assert wait_until(lambda: rec.moving_since(t), 60.0, 0.01)
        stops = watchdog_stops(s)
        t_freeze = time.time_ns()
        assert _run("fsfreeze", "-f", str(frozen_lake)).returncode == 0
        try:
            logger_beating = []
            for k in range(int(STALL_S / 2)):  # the robot moves in every 2 s of the stall, and the logger beats in each
                start = time.time_ns()
                assert wait_until(lambda start=start: rec.moving_since(start), 2.5, 0.01), f"the robot stood still {k * 2} s into the stall"
                time.sleep(max(0.0, start / 1e9 + 2.0 - time.time()))
                logger_beating.append(rec.beat_after("logger", start) is not None)
        finally:
            assert _run("fsfreeze", "-u", str(frozen_lake)).returncode == 0
        t_thaw = time.time_ns()
        assert (t_thaw - t_freeze) / 1e9 >= STALL_S
        assert watchdog_stops(s) == stops, "the watchdog stopped the robot during the stall"
        assert all(logger_beating), f"the logger's heartbeats stopped during the stall (per 2 s: {logger_beating})"
        assert not s.said("logger exited"), s.output()
        # it catches up: what it held in memory goes to the WAL, and the session carries on
        t = time.time_ns()
        assert wait_until(lambda: rec.moving_since(t), 30.0, 0.01)
        assert wait_until(lambda: all(h.healthy for h in check(s.bus, s.session, list(INSTANCES), timeout_s=1.0)), 30.0, 0.5)
        time.sleep(2.0)
    finally:
        assert s.stop() == 0, s.output()
        rec.close()
    rows = landed(s.lake)
    missing = seen(s, rec) - set(rows)
    assert not missing, f"not in the lake: {per_stream(missing)}, e.g. {sorted(missing)[:3]}"
    assert len(rows) == len(set(rows))
    assert "the WAL fell behind" not in (s.log_dir / "logger.log").read_text()  # 10 s fit in its memory: nothing dropped
