"""`teleassist up --profile colocated` decides as the default profile, message for message, and the logger still gets every message.

The same seeded lock-step session (unpaced) runs twice: once a process per
service, once with adapter, inference, policy and simulator as nodes of one
process handing messages over in-process. Every trial marker, decision and
command of the two must be equal but for their headers (times, sources,
sequence numbers of the markers), and equal to the in-process twin's; in
the co-located run the four stages beat from one pid (the logger from its
own), and the logger landed every decision and command the probe saw.
"""

from __future__ import annotations

import signal
from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from pipeline_helpers import collect, deployment_file, session_done
from test_pipeline_e2e import SERVICES, up

from teleassist.bus import BusConfig, Node
from teleassist.lake import reader
from teleassist.runtime.config import load_deployment
from teleassist.schemas import AssistanceDecision, Header, Heartbeat, RobotCommand, Stream, TrialEvent
from teleassist.services.inprocess import SessionRun, outcome_rows, run_in_process

SESSION = SERVICES.replace("trials_per_block = 2", "trials_per_block = 1")
"""The e2e session with one trial per condition: both profiles run it."""
HEADER = set(Header.__struct_fields__)
CONTROL = ("adapter", "inference", "policy", "simulator")


def body(msg: Any) -> tuple[object, ...]:
    """A message without its header: what two runs of one seeded session must agree on."""
    return tuple((f, getattr(msg, f)) for f in msg.__struct_fields__ if f not in HEADER)


def session(config: Path, twin: SessionRun, *flags: str) -> tuple[list[Any], str]:
    """Every marker, decision, command and heartbeat of one `up` run of the session (until it has as many as its twin), and what `up` said."""
    deployment = load_deployment(config)
    with Node(service="probe", session=deployment.session, bus=deployment.bus) as probe:
        for stream in (Stream.TRIAL, Stream.SESSION, Stream.DECISION, Stream.COMMAND, Stream.HEARTBEAT):
            probe.subscribe(stream)
        proc = up(config, *flags)
        done, commands = session_done(len(twin.trial_events), len(twin.decisions)), [0]

        def complete(ms: list[Any]) -> bool:  # the final frame's commands may come after the session's end
            commands[0] += isinstance(ms[-1], RobotCommand)
            return bool(done(ms)) and commands[0] >= len(twin.commands)

        try:
            got = collect(probe, complete, timeout_s=150.0)
        finally:
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 0, out
    assert "exited with" not in out and "warning" not in out, out
    return got, out


def of(messages: list[Any], kind: type) -> list[Any]:
    return [m for m in messages if isinstance(m, kind)]


@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_colocated_profile_decides_as_the_default_profile_message_for_message(tmp_path: Path, bus: BusConfig, session_id: str) -> None:
    twin = run_in_process(load_deployment(deployment_file(tmp_path, bus, session_id, SESSION)))
    runs = {}
    for profile in ("local", "colocated"):
        work = tmp_path / profile
        work.mkdir()
        config = deployment_file(work, bus, f"{session_id}{profile[0]}", SESSION)
        deployment = load_deployment(config)
        runs[profile] = (*session(config, twin, "--profile", profile), Path(deployment.lake), deployment.session)
    (local, _, _, _), (colocated, said, lake, sid) = runs["local"], runs["colocated"]

    assert "control (colocated) started" in said and "control is up" in said
    assert outcome_rows(of(colocated, TrialEvent)) == outcome_rows(of(local, TrialEvent)) == outcome_rows(twin.trial_events)
    decisions = [body(d) for d in of(colocated, AssistanceDecision)]
    assert decisions == [body(d) for d in of(local, AssistanceDecision)] == [body(d) for d in twin.decisions]
    commands = [body(c) for c in of(colocated, RobotCommand)]
    assert commands == [body(c) for c in of(local, RobotCommand)] == [body(c) for c in twin.commands]
    assert len(commands) >= len(decisions) > 0

    pids = {b.instance: b.pid for b in of(colocated, Heartbeat)}
    assert {pids[s] for s in CONTROL} == {pids[CONTROL[0]]} != {pids["logger"]}  # one process for the four, the logger its own
    local_pids = {b.instance: b.pid for b in of(local, Heartbeat)}
    assert len({local_pids[s] for s in CONTROL}) == 4

    for stream, seen in ((Stream.DECISION, decisions), (Stream.COMMAND, commands)):  # every one the probe saw (and those of the stop after)
        landed = Counter(body(msg) for _, _, msg in reader.read_stream(lake, sid, stream))
        assert not Counter(seen) - landed, stream
