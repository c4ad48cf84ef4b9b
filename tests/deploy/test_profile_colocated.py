"""`teleassist up --profile colocated` in a live wall-clock session: the control stages are one process, each still its own
service on the bus; killed, the process is restarted whole and the robot starts standing; the lake holds every message.
"""

from __future__ import annotations

import os
import re
import signal
import time
from pathlib import Path

import pytest
from live_session import COMMAND_PATH, INSTANCES, LiveSession, Recorder, session_toml
from test_faults import check_lake, healthy, wait_moving

from teleassist.bus import wait_until

pytestmark = pytest.mark.slow

STAGES = (*COMMAND_PATH, "simulator")


def test_the_colocated_process_runs_each_stage_as_a_service_and_is_restarted_whole(tmp_path: Path) -> None:
    s = LiveSession(tmp_path, session_toml(), profile="colocated").start()
    rec = Recorder(s.bus, s.session)
    try:
        wait_moving(rec)
        assert wait_until(lambda: healthy(s, INSTANCES), 30.0, 0.2)  # each stage its own token and heartbeats
        pid = s.pid("control")
        t = time.time_ns()
        assert wait_until(lambda: all(rec.beat_after(i, t) for i in STAGES), 5.0)
        assert {b.pid for recv, b in rec.beats if recv >= t and b.instance in STAGES} == {pid}
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")
        assert cmdline[cmdline.index("colocate") + 1 :][: len(STAGES)] == ["inference", "policy", "simulator", "adapter"]

        t_kill = time.time_ns()
        os.kill(pid, signal.SIGKILL)  # every stage goes with it, the robot included
        assert wait_until(lambda: s.said("control exited with signal 9"), 10.0), s.output()
        assert wait_until(lambda: len(s.starts("control")) == 2, 15.0), s.output()
        t_restart = time.time_ns()
        assert wait_until(lambda: (st := rec.last_state()) is not None and st.t_ns > t_restart, 60.0)
        assert not next(st for st in list(rec.states) if st.t_ns > t_restart).moving  # a new robot starts standing
        assert not [st for st in list(rec.states) if t_kill < st.t_ns < t_restart]  # nothing drove it meanwhile
        assert wait_until(lambda: healthy(s, INSTANCES), 60.0, 0.2)
        wait_moving(rec)
    finally:
        code = s.stop()
        rec.close()
    assert code == 0, s.output()  # one crash it recovered from
    assert not s.said("ignored SIGTERM"), s.output()  # SIGTERM closed every stage and the session in time
    log = (s.log_dir / "control.log").read_text()
    assert all(re.search(rf"service={stage} msg=stopping", log) for stage in STAGES)
    check_lake(s, rec, [], [(stage, t_kill) for stage in STAGES])  # the four died at once, each may miss its last puts
