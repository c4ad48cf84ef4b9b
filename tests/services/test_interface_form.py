"""The interface form in the pipeline: the inference joins raw samples and measured actions causally; the policy decides on it without a task."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pipeline_helpers import deployment

from teleassist.bus import BusConfig
from teleassist.model.intent import IntentModel, IntentStore
from teleassist.model.intent.blows import labelled_blows
from teleassist.model.noise import synthetic_model
from teleassist.plugins import play
from teleassist.schemas import InferenceResult, MeasuredAction
from teleassist.services.adapter.config import SyntheticUserConfig
from teleassist.services.adapter.synthetic import person
from teleassist.services.inference.config import InferenceConfig
from teleassist.services.inference.core import InferenceCore
from teleassist.services.inprocess import run_in_process
from teleassist.services.interfaces import served
from teleassist.services.policy.config import PolicyConfig
from teleassist.services.policy.core import PolicyCore
from teleassist.sim.interface_form import synthetic_phase2, train_synthetic_intent

SERVED = served("sip_and_puff")
USER = synthetic_model("paper", 0.1, 0.4, seed=5, participant="p", mapping=SERVED.mapping)
BODY = person(SERVED.plugin, SERVED.config, SERVED.instance, SyntheticUserConfig(distortion="noise"))  # the model's p(φm|φi) distorts
MS = 1_000_000


@pytest.fixture(scope="module")
def intent() -> IntentModel:
    return train_synthetic_intent(USER, BODY, SERVED, draw_measured=True, prompts_per_command=12, seed=1)


def stream(prompts: int, seed: int) -> list[tuple[object, list[MeasuredAction]]]:
    """A synthetic phase-2 recording played through the discretiser: (raw sample, its measured actions), in order."""
    rec = synthetic_phase2(USER, BODY, draw_measured=True, prompts_per_command=prompts, seed=seed)
    out = []
    for played in play(rec.samples, SERVED.plugin.discretiser()):
        for a in played.actions:
            a.interface = SERVED.instance
        out.append((played.sample, played.actions))
    return out


def core(intent: IntentModel, forms: tuple[str, ...] = ("interface",)) -> InferenceCore:
    return InferenceCore(InferenceConfig(forms=list(forms), participant="p"), intent=intent)


def run(intent: IntentModel, pairs, *, raw_first: bool = True, frame: int = 1) -> dict[int, InferenceResult]:
    """Results by measured seq, feeding each sample's raw message before (or after) its measured actions."""
    c = core(intent)
    out: dict[int, InferenceResult] = {}
    seq = 0
    for sample, actions in pairs:
        results = c.on_raw(sample) if raw_first else []
        for a in actions:
            a.frame, a.seq = frame, seq
            results += c.on_measured(a, seq)
            seq += 1
        if not raw_first:
            results += c.on_raw(sample)
        out.update({r.measured_seq: r for r in results})
    return out


def test_each_result_is_the_trackers_posterior_after_the_sample_it_descends_from(intent: IntentModel) -> None:
    pairs = stream(2, seed=3)
    results = run(intent, pairs)
    blows = [
        b
        for b in labelled_blows(
            synthetic_phase2(USER, BODY, draw_measured=True, prompts_per_command=2, seed=3), SERVED.plugin.discretiser()
        )
    ]
    offline = {(b.event_id, s.origin_ns): p for b in blows for s, p in zip(b.samples, intent.posteriors(b.samples))}
    for r in results.values():
        assert (r.form, r.labels, r.optimal_action) == ("interface", list(intent.labels), "")
        expected = offline[(r.event_id, r.origin_ns)]  # the posterior after the sample the measured action descends from
        assert np.array_equal(r.posterior, expected) and r.inferred == intent.labels[int(np.argmax(expected))]
    assert {e for e, _ in offline} == {r.event_id for r in results.values()} and len(results) > 20


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 1000), cut=st.floats(0.05, 0.95), other=st.integers(1001, 2000))
def test_a_result_never_depends_on_later_samples(intent: IntentModel, seed: int, cut: float, other: int) -> None:
    pairs = stream(1, seed=seed)
    n = int(cut * len(pairs))
    later = [(s, a) for s, a in stream(1, seed=other) if a]  # other samples, shifted to come after the cut
    shift = pairs[n - 1][0].origin_ns - later[0][0].origin_ns + MS
    for s, acts in later:
        s.origin_ns += shift
        for a in acts:
            a.origin_ns += shift
    prefix = run(intent, pairs[:n])
    assert {k: v for k, v in run(intent, pairs).items() if k in prefix} == prefix
    assert {k: v for k, v in run(intent, pairs[:n] + later).items() if k in prefix} == prefix


def test_in_lockstep_the_order_of_raw_and_measured_messages_does_not_matter(intent: IntentModel) -> None:
    pairs = stream(1, seed=11)
    assert run(intent, pairs, raw_first=True) == run(intent, pairs, raw_first=False)
    c = core(intent)  # every measured action first, then every raw sample: the same results, released by the raw samples
    measured = [(a, i) for i, a in enumerate(a for _, acts in pairs for a in acts)]
    early = [r for a, i in measured for r in c.on_measured(a, i)]
    late = [r for s, _ in pairs for r in c.on_raw(s)]
    assert early == [] and {r.measured_seq: r for r in late} == run(intent, pairs)


def test_on_the_wall_clock_a_measured_command_without_its_raw_sample_gets_no_result(intent: IntentModel) -> None:
    c = core(intent)
    pairs = [(s, a) for s, a in stream(1, seed=4) if any(x.action for x in a)]
    sample, actions = pairs[0]
    now = sample.origin_ns
    [m] = [a for a in actions if a.action]
    m.frame = 0
    assert c.on_measured(m, 0, now_ns=now) == []
    assert c.tick(now + 10 * MS) == [] and c.dropped == {}  # still within raw_wait_s
    assert c.tick(now + 30 * MS) == [] and c.dropped == {"no_raw": 1}  # gave up: no result, so the policy gives no command
    p = PolicyCore(PolicyConfig(policy="corrective", form="interface"), mapping=SERVED.mapping)
    assert p.on_measured(m, seq=0, boot_ns=1, now_ns=now) == []
    [(d, cmd)] = p.drain(now + 60 * MS)
    assert cmd.action == "" and d is not None and "no inference" in d.reason


def test_the_policy_decides_on_the_interface_form_without_a_mode_and_explains_it(intent: IntentModel) -> None:
    pairs = stream(3, seed=8)
    results = run(intent, pairs)
    c = PolicyCore(PolicyConfig(policy="corrective", epsilon=1.0, form="interface"), mapping=SERVED.mapping)
    strict = PolicyCore(PolicyConfig(policy="corrective", epsilon=1.0, form="interface", no_motion_to_switch=True), mapping=SERVED.mapping)
    outcomes: Counter[str] = Counter()
    strict_decisions = []
    for seq, r in results.items():
        m = MeasuredAction(interface=r.interface, action=r.measured, event_id=r.event_id, origin_ns=r.origin_ns, frame=0)
        for policy in (c, strict):
            policy.on_measured(m, seq=seq, boot_ns=1, now_ns=1)
            [(d, cmd)] = policy.on_inference(r, now_ns=1)
            assert d is not None and (d.inferred, d.entropy) == (r.inferred, pytest.approx(r.entropy)) and d.reason
            if policy is c:
                outcomes[d.outcome] += 1
                assert d.outcome == ("corrected" if r.inferred != r.measured else "passed") and cmd.action == d.output
            else:
                strict_decisions.append(d)
            if (
                policy is strict and d.outcome == "corrected"
            ):  # without a mode the safety rule holds in every mode: never a switch made of a motion
                assert not (r.measured.startswith("Soft") and d.output.startswith("Hard"))  # soft blows move, hard ones switch
    assert outcomes["corrected"] > 0 and outcomes["passed"] > 0
    assert any(d.outcome == "filtered" and "no motion to switch" in d.reason for d in strict_decisions)


def test_a_session_in_process_runs_on_the_interface_form_alone(intent: IntentModel, tmp_path: Path) -> None:
    lake = tmp_path / "lake"
    store = lake.resolve().parent / ".teleassist" / "models"
    IntentStore(store).save(intent)
    services = {
        "inference": {"forms": ["interface"], "participant": "p"},
        "policy": {"form": "interface"},
        "simulator": {"schedule": {"trials_per_block": 1}},
        "adapter": {"synthetic": {"seed": 5, "eta_um": 0.4, "eta_ui": 0.1, "participant": "p"}},
    }
    first = run_in_process(deployment(BusConfig(), "s", lake, services))
    again = run_in_process(deployment(BusConfig(), "s", lake, services))
    ends = [e for e in first.trial_events if e.kind == "end"]
    assert first.finished and [e.condition for e in ends] == ["none", "filter", "corrective"]
    decided = [d for d in first.decisions if d.policy != "none"]
    assert decided and all(d.inferred or "safety" in d.reason for d in decided)
    assert [(c.action, c.outcome, c.frame) for c in first.commands] == [(c.action, c.outcome, c.frame) for c in again.commands]


def test_the_intent_model_comes_from_a_file_a_store_id_or_the_participants_store_else_a_clear_error(
    intent: IntentModel, tmp_path: Path
) -> None:
    from teleassist.errors import ConfigError
    from teleassist.model.intent.storage import write_intent_model
    from teleassist.services.inference.factory import load_intent

    store = tmp_path / "models"
    with pytest.raises(ConfigError, match="forms has 'interface', but its intent model cannot be loaded: no intent model for pooled"):
        load_intent(InferenceConfig(forms=["interface"], participant="p"), store, "sip_and_puff")
    IntentStore(store).save(intent)
    IntentStore(store).save(intent)
    assert load_intent(InferenceConfig(forms=["interface"], participant="p"), store, "sip_and_puff").ref == "p/sip_and_puff/intent-2"
    pinned = InferenceConfig(forms=["interface"], participant="q", intent_model="p/sip_and_puff/1")
    assert load_intent(pinned, store, "sip_and_puff").ref == "p/sip_and_puff/intent-1"
    path = write_intent_model(intent, tmp_path / "m.json")
    assert load_intent(InferenceConfig(forms=["interface"], intent_model=str(path)), store, "sip_and_puff").ref == str(path)
    with pytest.raises(ConfigError, match="is for sip_and_puff, not for the served interface joystick"):
        load_intent(InferenceConfig(forms=["interface"], intent_model=str(path)), store, "joystick")
    with pytest.raises(ConfigError, match="expected a file"):
        load_intent(InferenceConfig(forms=["interface"], intent_model="p/sip_and_puff/x"), store, "sip_and_puff")


def test_a_sample_that_makes_the_posterior_non_finite_gives_nothing_inferred(intent: IntentModel) -> None:
    pairs = [(s, a) for s, a in stream(1, seed=21) if any(x.action for x in a)]
    c = core(intent)
    first, acts = pairs[0]
    c.on_raw(first)
    [good] = [r for a in acts for r in c.on_measured(a, 0)]
    assert good.inferred
    broken, acts = pairs[1]
    broken.pressure = float("nan")  # what a decoder never lets through, built in process
    c.on_raw(broken)
    [bad] = [r for a in acts for r in c.on_measured(a, 1)]
    assert (bad.inferred, bad.posterior, bad.evidence) == ("", [], 0.0) and c.dropped == {"bad_posterior": 1}
