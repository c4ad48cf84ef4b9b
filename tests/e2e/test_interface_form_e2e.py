"""End to end over the bus with the interface form alone: the inference reads raw samples, no task state, and equals its in-process twin.

`teleassist up` runs adapter, inference (``forms = ["interface"]``, an intent
model trained on the synthetic participant's phase 2), policy (``form =
"interface"``) and the lock-step point robot as processes. The inference
subscribes to ``raw/<if>`` and joins each measured action with the raw sample
it descends from, so the live session repeats the in-process one exactly,
whatever order the two streams' messages arrive in.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import pytest
from pipeline_helpers import collect, deployment_file, session_done

from teleassist.bus import Node
from teleassist.model.intent import IntentStore
from teleassist.model.noise import synthetic_model
from teleassist.runtime.config import load_deployment
from teleassist.schemas import AssistanceDecision, InferenceResult, Stream, TrialEvent
from teleassist.services.adapter.config import SyntheticUserConfig
from teleassist.services.adapter.synthetic import person
from teleassist.services.inprocess import outcome_rows, run_in_process
from teleassist.services.interfaces import served
from teleassist.sim.interface_form import train_synthetic_intent

SERVICES = """
[services.inference]
participant = "syn"
forms = ["interface"]
store = "{store}"
[services.policy]
form = "interface"
[services.simulator]
speed = 0.0
[services.simulator.schedule]
conditions = ["none", "filter", "corrective"]
trials_per_block = 1
[services.adapter]
[services.adapter.synthetic]
participant = "syn"
seed = 11
eta_um = 0.4
store = "{store}"
"""


@pytest.mark.slow
def test_a_live_session_on_the_interface_form_equals_the_in_process_one(tmp_path: Path, bus, session_id: str) -> None:  # type: ignore[no-untyped-def]
    store = tmp_path / "models"
    config = deployment_file(tmp_path, bus, session_id, SERVICES.format(store=store))
    deployment = load_deployment(config)
    interface = served("sip_and_puff")
    user = synthetic_model("paper", 0.1, 0.4, seed=11, participant="syn", mapping=interface.mapping)
    body = person(interface.plugin, interface.config, interface.instance, SyntheticUserConfig(distortion="noise"))
    intent = train_synthetic_intent(user, body, interface, draw_measured=True, seed=3)
    IntentStore(store).save(intent)
    twin = run_in_process(deployment)

    with Node(service="probe", session=session_id, bus=deployment.bus) as probe:
        for stream in (Stream.TRIAL, Stream.SESSION, Stream.DECISION, Stream.INFERENCE):
            probe.subscribe(stream)
        proc = subprocess.Popen(
            [sys.executable, "-m", "teleassist", "up", "--config", str(config)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        try:
            got = collect(probe, session_done(len(twin.trial_events), len(twin.decisions)), timeout_s=90.0)
        finally:
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=20)
    assert proc.returncode == 0, out
    live = [m for m in got if isinstance(m, TrialEvent)]
    assert outcome_rows(live) == outcome_rows(twin.trial_events)
    assert [e.condition for e in live if e.kind == "end"] == ["none", "filter", "corrective"]
    decisions = [(d.policy, d.outcome, d.measured, d.inferred, d.output, d.reason) for d in got if isinstance(d, AssistanceDecision)]
    assert decisions == [(d.policy, d.outcome, d.measured, d.inferred, d.output, d.reason) for d in twin.decisions]
    results = [r for r in got if isinstance(r, InferenceResult)]
    assert results and {r.form for r in results} == {"interface"} and all((r.optimal_action, r.mode) == ("", "") for r in results)
    assert {r.model for r in results} == {"syn/sip_and_puff/intent-1"}
    assert "exited with" not in out
