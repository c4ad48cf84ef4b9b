"""End to end over the bus, for every built-in interface: `teleassist up --interface X` runs the four services as processes; the seeded session equals its in-process twin.

The live session runs the lock-step simulator unpaced (``speed = 0``), so it
takes a few seconds. Compared per trial marker (start, success/timeout,
end): trial id, kind, condition, block, trial index, trial time (simulated),
final distance, success, mode switches and steps (see
``teleassist.services.inprocess.OUTCOME_FIELDS``). Header fields (wall-clock
``t_ns``, sources, sequence numbers) differ by nature and are not compared.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from collections import Counter
from pathlib import Path

import pytest
from pipeline_helpers import collect, deployment_file, session_done

from teleassist.bus import Node
from teleassist.lake import reader
from teleassist.runtime.config import load_deployment
from teleassist.schemas import AssistanceDecision, Stream, TrialEvent, keys
from teleassist.services.inprocess import outcome_rows, run_in_process

SERVICES = """
[services.logger]
rotate_s = 1.0
[services.inference]
[services.policy]
[services.simulator]
speed = 0.0
[services.simulator.schedule]
conditions = ["none", "filter", "corrective"]
trials_per_block = 2
[services.adapter]
[services.adapter.synthetic]
seed = 11
eta_um = 0.5
"""


def up(config: Path, *flags: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-m", "teleassist", "up", "--config", str(config), *flags],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )


@pytest.mark.slow
@pytest.mark.parametrize("interface", ["sip_and_puff", "joystick", "head_array"])
def test_a_seeded_synthetic_session_over_the_bus_equals_the_in_process_session(
    tmp_path: Path, bus, session_id: str, interface: str
) -> None:  # type: ignore[no-untyped-def]
    config = deployment_file(tmp_path, bus, session_id, SERVICES)
    deployment = load_deployment(config, overrides={"interface": interface})
    twin = run_in_process(deployment)

    with Node(service="probe", session=session_id, bus=deployment.bus) as probe:
        for stream in (Stream.TRIAL, Stream.SESSION, Stream.DECISION):
            probe.subscribe(stream)
        proc = up(config, "--interface", interface)
        try:
            got = collect(probe, session_done(len(twin.trial_events), len(twin.decisions)), timeout_s=90.0)
        finally:
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    live = [m for m in got if isinstance(m, TrialEvent)]
    assert outcome_rows(live) == outcome_rows(twin.trial_events)
    ends = [e for e in live if e.kind == "end"]
    assert [e.condition for e in ends] == ["none", "none", "filter", "filter", "corrective", "corrective"] and all(e.success for e in ends)
    live_decisions = [(d.policy, d.outcome, d.measured, d.output, d.reason) for d in got if isinstance(d, AssistanceDecision)]
    assert live_decisions == [(d.policy, d.outcome, d.measured, d.output, d.reason) for d in twin.decisions]
    interventions = Counter((p, o) for p, o, _, _, reason in live_decisions if not reason.endswith("(safety)"))
    assert (
        interventions[("filter", "filtered")] > 0 and interventions[("corrective", "corrected")] > 0
    )  # both assisted conditions intervened
    assert "exited with" not in out and "warning" not in out  # nothing crashed on the way, no stage was silent
    lake = Path(deployment.lake)
    for stream in (Stream.RAW, Stream.MEASURED, Stream.DECISION, Stream.COMMAND):  # the session's choice reached every stage
        assert reader.keys(lake, session_id, stream, 0, 2**63 - 1) == [keys.key(session_id, stream, interface)], stream
        assert next(reader.read_stream(lake, session_id, stream), None) is not None, stream
