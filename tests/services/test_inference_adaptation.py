"""Online adaptation in the inference stage: off by default, never from corrected samples, gated, announced as versions, frozen by the console."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from pipeline_helpers import Services, collect, deployment

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.model.noise import synthetic_model
from teleassist.model.store import ModelStore
from teleassist.model.user_model import UserModel
from teleassist.schemas import (
    AdaptationControl,
    AssistanceDecision,
    InferenceResult,
    MeasuredAction,
    RobotState,
    Stream,
    UserModelAnnouncement,
)
from teleassist.services.inference.config import AdaptationConfig, InferenceConfig
from teleassist.services.inference.core import InferenceCore
from teleassist.services.interfaces import served

MAPPING = served("sip_and_puff").mapping
MODEL = synthetic_model("paper", 0.1, 0.1, seed=2, participant="p", mapping=MAPPING).with_ref("p/sip_and_puff/1")


def state(mode: str = "x", a: str = "move_p") -> RobotState:
    return RobotState(trial_id="t", x=0.0, y=0.0, theta=0.0, mode=mode, optimal_action=a)


def blow(core: InferenceCore, event: int, action: str, outcome: str, *, samples: int = 3) -> list[UserModel]:
    """One blow of ``samples`` measured commands, each answered by a decision with ``outcome``; the models announced meanwhile."""
    out = []
    for k in range(samples):
        m = MeasuredAction(interface="sip_and_puff", action=action, event_id=event, origin_ns=1_000_000 * (100 * event + k))
        [r] = core.on_measured(m, 100 * event + k)
        d = AssistanceDecision(
            interface="sip_and_puff",
            event_id=event,
            policy="corrective",
            epsilon=0.9,
            measured=action,
            inferred=r.inferred,
            outcome=outcome,  # type: ignore[arg-type]
            output=action,
            origin_ns=m.origin_ns,
        )
        adapted = core.on_decision(d)
        if adapted is not None:
            out.append(adapted)
    return out


def adaptive(**adaptation: object) -> InferenceCore:
    core = InferenceCore(InferenceConfig(participant="p", adaptation=AdaptationConfig(enabled=True, **adaptation)))  # type: ignore[arg-type]
    core.set_model(MODEL)
    core.on_state(state())
    return core


def test_adaptation_is_off_by_default() -> None:
    core = InferenceCore(InferenceConfig(participant="p"))
    core.set_model(MODEL)
    core.on_state(state())
    assert core.adaptation is None and blow(core, 1, "Hard Puff", "passed") == [] and core.model is MODEL


def test_a_corrected_sample_is_never_evidence() -> None:
    core = adaptive(announce_change=0.01)
    for event in range(1, 60):
        assert blow(core, event, "Hard Puff", "corrected") == []
    assert core.adaptation is not None
    core.adaptation.adapter.flush()
    assert np.array_equal(core.adaptation.adapter.p_um_given_ui, MODEL.p_um_given_ui) and core.adaptation.adapter.refused > 0


def test_evidence_moves_the_model_into_new_versions_that_do_not_restart_adaptation() -> None:
    core = adaptive(announce_change=0.05)
    versions: list[UserModel] = []
    for event in range(1, 80):  # a* = move_p in x (Soft Puff), but the person's soft puffs come out hard: distortion grows
        versions += blow(core, event, "Hard Puff", "passed")
    assert versions, "the model moved enough to be announced"
    first = versions[0]
    meta = first.metadata
    assert meta.method.endswith("+adapted") and meta.adaptation is not None and meta.adaptation.adapted_from == "p/sip_and_puff/1"
    sp, hp = MAPPING.interface.actions.index("Soft Puff"), MAPPING.interface.actions.index("Hard Puff")
    assert first.p_um_given_ui[sp, hp] > MODEL.p_um_given_ui[sp, hp]
    assert core.adaptation is not None
    updates = core.adaptation.adapter.updates
    stored = versions[-1].with_ref("p/sip_and_puff/2")  # the service stores and announces each at once: the last is the one in use
    core.on_announcement(
        UserModelAnnouncement(participant="p", interface="sip_and_puff", version="2", model_json=stored.to_json().decode())
    )
    assert core.model is not None and core.model.ref == "p/sip_and_puff/2" and core.adaptation.adapter.updates == updates  # its own: kept
    [r] = core.on_measured(MeasuredAction(interface="sip_and_puff", action="Soft Puff", event_id=999, origin_ns=5), 5)
    assert r.model == "p/sip_and_puff/2"  # the results say which version decided
    other = synthetic_model("paper", 0.0, 0.0, participant="p", mapping=MAPPING)
    core.on_announcement(UserModelAnnouncement(participant="p", interface="sip_and_puff", version="3", model_json=other.to_json().decode()))
    assert core.adaptation.adapter.updates == 0 and core.adaptation.adapter.base.ref == "p/sip_and_puff/3"  # a recalibration: restart


def test_a_mode_switch_plan_is_no_evidence_by_default() -> None:
    core = adaptive(announce_change=0.01)
    core.on_state(state(a="mode_r"))
    for event in range(1, 40):
        blow(core, event, "Soft Puff", "passed")
    assert core.adaptation is not None and core.adaptation.adapter.updates == 0
    ungated = adaptive(announce_change=0.01, motion_only=False)
    ungated.on_state(state(a="mode_r"))
    for event in range(1, 40):
        blow(ungated, event, "Soft Puff", "passed")
    assert ungated.adaptation is not None and ungated.adaptation.adapter.updates > 0


def test_the_console_freezes_adaptation_for_its_participant_only() -> None:
    core = adaptive(announce_change=0.5)
    for event in range(1, 10):
        blow(core, event, "Hard Puff", "passed")
    assert core.on_adaptation_control(AdaptationControl(participant="q", interface="sip_and_puff")) is None
    assert core.adaptation is not None and not core.adaptation.frozen
    final = core.on_adaptation_control(AdaptationControl(participant="p", interface="sip_and_puff", frozen=True))
    assert final is not None and core.adaptation.frozen  # what moved since the last version is announced once
    frozen = core.adaptation.adapter.p_um_given_ui
    for event in range(10, 60):
        assert blow(core, event, "Hard Puff", "passed") == []
    assert np.array_equal(core.adaptation.adapter.p_um_given_ui, frozen)
    core.on_adaptation_control(AdaptationControl(participant="p", interface="sip_and_puff", frozen=False))
    blow(core, 60, "Hard Puff", "passed")
    blow(core, 61, "Hard Puff", "passed")
    assert not np.array_equal(core.adaptation.adapter.p_um_given_ui, frozen)


def test_the_service_stores_and_announces_each_adapted_version_and_stops_when_frozen(
    tmp_path: Path, bus: BusConfig, session_id: str, services: Services
) -> None:
    store = tmp_path / "models"
    ModelStore(store).save(synthetic_model("paper", 0.1, 0.1, seed=2, participant="p", mapping=MAPPING))
    dep = deployment(
        bus,
        session_id,
        tmp_path / "lake",
        {"inference": {"participant": "p", "store": str(store), "adaptation": {"enabled": True, "announce_change": 0.05}}},
    )
    inference = services.start(dep, "inference")
    with Node(service="probe", session=session_id, bus=bus) as node:
        node.subscribe(Stream.MODEL)
        node.subscribe(Stream.INFERENCE)
        measured, decisions = node.publisher(Stream.MEASURED, "sip_and_puff"), node.publisher(Stream.DECISION, "sip_and_puff")
        states, control = node.publisher(Stream.STATE, "simulator"), node.publisher(Stream.CONTROL, "adaptation")
        assert all(p.wait_matched(10) for p in (measured, decisions, states, control))
        states.publish(state())
        # each stream has its own reader: the state may arrive after a measured action sent after it, which then gets no result
        assert wait_until(lambda: inference.service.core.latest is not None, 10.0)

        def one_blow(event: int) -> list[object]:
            """A measured Hard Puff while the plan says Soft Puff, its result, and the policy's decision passing it."""
            measured.publish(MeasuredAction(interface="sip_and_puff", action="Hard Puff", event_id=event))
            got = collect(node, lambda ms: isinstance(ms[-1], InferenceResult), timeout_s=5)
            r = got[-1]
            decision = AssistanceDecision(
                interface="sip_and_puff",
                event_id=event,
                policy="filter",
                epsilon=0.9,
                measured="Hard Puff",
                inferred=r.inferred,
                outcome="passed",
                output="Hard Puff",
            )
            decisions.publish(decision, origin_ns=r.origin_ns)
            return got

        got: list[object] = []
        event = 0
        while not any(isinstance(m, UserModelAnnouncement) for m in got) and event < 200:
            event += 1
            got += one_blow(event)
        got += (
            collect(node, lambda ms: isinstance(ms[-1], UserModelAnnouncement), timeout_s=5)
            if not any(isinstance(m, UserModelAnnouncement) for m in got)
            else []
        )
        announced = [m for m in got if isinstance(m, UserModelAnnouncement)]
        assert announced and announced[0].version == "2"
        assert ModelStore(store).load("p", "sip_and_puff").metadata.adaptation is not None
        control.publish(AdaptationControl(participant="p", interface="sip_and_puff", frozen=True))
        adaptation = inference.service.core.adaptation
        assert wait_until(lambda: adaptation is not None and adaptation.frozen, 10.0)
        one_blow(event + 1)  # handled after the freeze's handler (the service takes one event at a time), so its version is stored
        before = len(ModelStore(store).versions("p", "sip_and_puff"))
        for k in range(event + 2, event + 120):
            one_blow(k)
        assert len(ModelStore(store).versions("p", "sip_and_puff")) == before  # frozen: no version more
