"""`teleassist up` supervises real services: a SIGKILLed one is restarted and the pipeline goes on; SIGINT stops all within 5 s, nothing left behind."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pipeline_helpers import collect, deployment_file

from teleassist.bus import Node
from teleassist.runtime.config import load_deployment
from teleassist.schemas import Heartbeat, Stream, TrialEvent, keys

SERVICES = """
[services.inference]
[services.policy]
[services.simulator]
speed = 4.0
lockstep_timeout_s = 0.5
inter_trial_s = 0.2
[services.simulator.schedule]
trials_per_block = 50
[services.adapter]
"""


def _line(proc: subprocess.Popen[str], pattern: str, timeout_s: float) -> re.Match[str]:
    """Read the supervisor's output up to the first line that matches ``pattern``."""
    assert proc.stdout is not None
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        m = re.search(pattern, line)
        if m:
            return m
    raise AssertionError(f"no line matching {pattern!r} within {timeout_s} s")


def _alive(pid: int) -> bool:
    """A process that exists and is not a zombie (read from /proc, no psutil)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _processes_of(session: str) -> list[int]:
    out = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if session.encode() in cmdline and _alive(int(entry.name)):
                out.append(int(entry.name))
    return out


@pytest.mark.slow
def test_a_killed_service_is_restarted_and_sigint_stops_everything_cleanly(tmp_path: Path, bus, session_id: str) -> None:  # type: ignore[no-untyped-def]
    config = deployment_file(tmp_path, bus, session_id, SERVICES)
    deployment = load_deployment(config)
    proc = subprocess.Popen(
        [sys.executable, "-m", "teleassist", "up", "--config", str(config)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    pids: dict[str, int] = {}
    try:
        for _ in range(4):
            m = _line(proc, r"\[up\] (\w+) \((\w+)\) started, pid (\d+)", 30.0)
            pids[m[1]] = int(m[3])
        _line(proc, r"\[up\] adapter is up", 30.0)
        assert len(pids) == 4 and all(_alive(p) for p in pids.values())
        with Node(service="probe", session=session_id, bus=deployment.bus) as probe:
            probe.subscribe(Stream.TRIAL)
            probe.subscribe(Stream.HEARTBEAT)
            collect(probe, lambda ms: any(isinstance(m, TrialEvent) and m.kind == "start" for m in ms), timeout_s=30.0)
            os.kill(pids["policy"], signal.SIGKILL)
            _line(proc, r"\[up\] policy exited with signal 9; restarting", 10.0)
            again = int(_line(proc, r"\[up\] policy \(policy\) started, pid (\d+)", 10.0)[1])
            assert again != pids["policy"] and not _alive(pids["policy"])
            # the new policy beats, holds its token, and the session goes on: another trial finishes after the restart
            collect(probe, lambda ms: any(isinstance(m, Heartbeat) and m.pid == again for m in ms), timeout_s=20.0)
            assert probe.alive(keys.alive_key(session_id, "policy", "policy"))
            collect(probe, lambda ms: any(isinstance(m, TrialEvent) and m.kind == "end" for m in ms), timeout_s=60.0)
        started = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=10)
        stopped_in = time.monotonic() - started
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0, out
    assert stopped_in < 5.0, f"stopping took {stopped_in:.1f} s"
    assert "all services stopped" in out and re.search(r"policy\s+policy\s+1\s", out)  # the summary counts the restart
    assert [p for p in [*pids.values(), again] if _alive(p)] == [] and _processes_of(session_id) == []
