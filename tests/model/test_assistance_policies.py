"""Assistance policies (Algorithm 2), the entropy gate on synthetic models, the safety options and the plugin door."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from model_strategies import distributions, one_hot_model, user_models

from teleassist.errors import PluginError
from teleassist.model.assistance import NO_ACTION, NO_COMMAND, OUTCOMES, Assistant, CapState, DecisionTable, SafetyOptions, Verdict
from teleassist.model.inference import Inference, InferenceTables
from teleassist.model.noise import synthetic_arrays, synthetic_model
from teleassist.model.user_model import UserModel
from teleassist.model.vocabulary import SIP_AND_PUFF, SNP_POINT_ROBOT, UnknownLabel
from teleassist.plugins.assistance import CORRECTIVE, FILTER, NONE, GatedPolicy, installed_policies, load_policy, validate_policy
from teleassist.schemas import AssistanceDecision, encode

MODES, ACTIONS, LABELS = SNP_POINT_ROBOT.task.modes, SNP_POINT_ROBOT.task.actions, SNP_POINT_ROBOT.interface.actions
COMBOS = list(itertools.product(MODES, ACTIONS, LABELS))


@settings(max_examples=40, deadline=None)
@given(user_models(), st.floats(0.0, 1.0))
def test_filter_outputs_only_the_measured_action_or_no_command(model: UserModel, epsilon: float) -> None:
    assistant = Assistant(model, FILTER, epsilon=epsilon)
    for mode, action, measured in COMBOS:
        d = assistant.decide(mode, action, measured)
        assert d.output in (measured, "")
        assert (d.output == "") == (d.outcome == "filtered")
        assert d.outcome != "corrected"


@settings(max_examples=40, deadline=None)
@given(user_models(), st.floats(0.0, 1.0))
def test_corrective_outputs_only_the_measured_action_or_f_of_the_inferred_action(model: UserModel, epsilon: float) -> None:
    assistant = Assistant(model, CORRECTIVE, epsilon=epsilon)
    for mode, action, measured in COMBOS:
        d = assistant.decide(mode, action, measured)
        inference = d.inference
        assert inference is not None
        a_inferred = SNP_POINT_ROBOT.action(mode, inference.inferred)
        assert d.output in (measured, SNP_POINT_ROBOT.phi(mode, a_inferred))
        if d.outcome == "corrected":
            assert d.output != measured and inference.entropy <= epsilon


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 2**32 - 1), st.sampled_from(["paper", "argallab-2020"]), st.floats(0, 1), st.floats(0, 1), st.floats(0, 1))
def test_full_form_corrective_outputs_only_the_measured_action_or_f_of_a_inferred(
    seed: int, noise: str, eta_ui: float, eta_um: float, epsilon: float
) -> None:
    model = synthetic_model(noise, eta_ui, eta_um, seed=seed)
    assistant = Assistant(model, CORRECTIVE, epsilon=epsilon)
    prior = np.random.default_rng(seed).dirichlet(np.ones(4))
    for mode, measured in itertools.product(MODES, LABELS):
        d = assistant.decide_full(mode, measured, prior)
        assert d.inference is not None and d.inference.form == "full"
        assert d.output in (measured, SNP_POINT_ROBOT.phi(mode, d.inference.inferred_action))


def test_the_entropy_gate_binds_on_synthetic_models() -> None:
    """A noisy model (paper noise, η = 0.6 on both) gives entropies around 0.6-0.95: ε decides."""
    model = synthetic_model("paper", 0.6, 0.6)
    tables = InferenceTables.from_model(model)
    disagreeing = [(m, a, j) for m, a, j in COMBOS if tables.known_goal(m, a, j).inferred != j]
    entropies = sorted(tables.known_goal(*c).entropy for c in disagreeing)
    assert entropies and 0.0 < entropies[0] < entropies[-1] < 1.0
    mid = (entropies[0] + entropies[-1]) / 2
    for epsilon, expect in ((0.0, 0), (mid, None), (1.0, len(disagreeing))):
        corrective = Assistant(model, CORRECTIVE, epsilon=epsilon)
        decisions = [corrective.decide(*c) for c in disagreeing]
        corrected = sum(d.outcome == "corrected" for d in decisions)
        if expect is None:
            assert 0 < corrected < len(disagreeing)
        else:
            assert corrected == expect
        for d in decisions:
            assert d.inference is not None
            assert (d.outcome == "corrected") == (d.inference.entropy <= epsilon)
            if d.outcome == "passed":
                assert f"> ε={epsilon:g}, too uncertain to intervene" in d.reason


def test_the_gate_is_inclusive_at_epsilon() -> None:
    model = synthetic_model("paper", 0.6, 0.6)
    tables = InferenceTables.from_model(model)
    mode, action, measured = next((m, a, j) for m, a, j in COMBOS if tables.known_goal(m, a, j).inferred != j)
    h = tables.known_goal(mode, action, measured).entropy
    assert Assistant(model, FILTER, epsilon=h).decide(mode, action, measured).outcome == "filtered"
    assert Assistant(model, FILTER, epsilon=np.nextafter(h, 0)).decide(mode, action, measured).outcome == "passed"


def test_decisions_explain_themselves_and_become_messages() -> None:
    model = synthetic_model("paper", 0.2, 0.2)
    d = Assistant(model, CORRECTIVE).decide("x", "mode_r", "Soft Puff")
    assert (d.outcome, d.output, d.inferred) == ("corrected", "Hard Puff", "Hard Puff")
    assert d.reason.startswith("inferred Hard Puff differs from measured Soft Puff and H=") and d.reason.endswith(
        ": corrected to Hard Puff"
    )
    msg = d.to_message(interface="snp", event_id=5, seq=2)
    back = msgspec.msgpack.decode(encode(msg), type=AssistanceDecision)
    assert (back.policy, back.measured, back.inferred, back.outcome, back.output, back.epsilon) == (
        "corrective",
        "Soft Puff",
        "Hard Puff",
        "corrected",
        "Hard Puff",
        0.9,
    )
    assert back.entropy == pytest.approx(d.entropy)
    none = Assistant(model, NONE).decide("x", "mode_r", "Soft Puff")
    assert (none.outcome, none.output, none.reason) == ("passed", "Soft Puff", "no assistance: passed as measured")


def test_at_the_goal_assisted_policies_output_no_command() -> None:
    model = one_hot_model()
    for policy, outcome, output in ((FILTER, "filtered", ""), (CORRECTIVE, "filtered", ""), (NONE, "passed", "Hard Sip")):
        d = Assistant(model, policy).decide("t", None, "Hard Sip")
        assert (d.outcome, d.output, d.inference) == (outcome, output, None)
        batch = Assistant(model, policy).table.lookup(np.array([2]), np.array([NO_ACTION]), np.array([1]))
        assert OUTCOMES[batch.outcome[0]] == outcome
    assert Assistant(model, CORRECTIVE).decide("x", "move_p", "").output == ""
    with pytest.raises(UnknownLabel, match="unknown mode 'z'"):
        Assistant(model, CORRECTIVE).decide("z", "move_p", "Soft Puff")
    with pytest.raises(UnknownLabel, match="unknown measured label 'Zero Band'"):
        Assistant(model, CORRECTIVE).decide("x", "move_p", "Zero Band")


def _always_wrong_model() -> UserModel:
    """A user whose every intended action is measured as its opposite-polarity twin: corrections cross channels."""
    swap = [1, 0, 3, 2]  # HP<->HS, SP<->SS
    um = np.eye(4)[swap] * 0.9 + 0.1 / 4
    return UserModel("P01", SNP_POINT_ROBOT, np.eye(4)[SNP_POINT_ROBOT.phi_of] * 0.97 + 0.0075, um, one_hot_model().metadata)


def test_safety_same_channel_blocks_corrections_across_polarity() -> None:
    model = _always_wrong_model()
    plain = Assistant(model, CORRECTIVE).decide("x", "move_p", "Soft Sip")
    assert (plain.outcome, plain.output) == ("corrected", "Soft Puff")
    safe = Assistant(model, CORRECTIVE, safety=SafetyOptions(same_channel=True)).decide("x", "move_p", "Soft Sip")
    assert (safe.outcome, safe.output) == ("filtered", "")
    assert "cross from the sip channel to the puff channel" in safe.reason


@pytest.mark.parametrize("name", ["joystick", "head_array"])
def test_safety_same_channel_applies_to_every_interface_that_declares_channels(name: str) -> None:
    """The reported hazard: the joystick's and head array's sides lived only in their traits, so the option silently did nothing."""
    from teleassist.plugins import POINT_ROBOT, load_interface

    mapping = load_interface(name).default_mapping(task=POINT_ROBOT)
    n = len(mapping.interface.actions)
    model = UserModel("P01", mapping, np.eye(n)[mapping.phi_of] * 0.9 + 0.1 / n, np.eye(n) * 0.6 + 0.4 / n, one_hot_model().metadata)
    measured = mapping.phi("x", "move_n")  # the opposite side of a* = move_p
    plain = Assistant(model, CORRECTIVE).decide("x", "move_p", measured)
    assert (plain.outcome, plain.output) == ("corrected", mapping.phi("x", "move_p"))
    safe = Assistant(model, CORRECTIVE, safety=SafetyOptions(same_channel=True)).decide("x", "move_p", measured)
    assert (safe.outcome, safe.output) == ("filtered", "") and "(safety: same channel)" in safe.reason


def test_a_safety_option_that_cannot_apply_is_an_error_not_ignored() -> None:
    from teleassist.errors import ConfigError
    from teleassist.model.vocabulary import ControlMapping, InterfaceSpec, TaskSpec

    bare = InterfaceSpec("bare", ("A", "B", "C", "D"))
    task = TaskSpec("no_switches", actions=SNP_POINT_ROBOT.task.actions, modes=("x",))
    mapping = ControlMapping(bare, task, {"x": {"move_p": "A", "move_n": "B", "mode_r": "C", "mode_l": "D"}})
    model = UserModel("P01", mapping, np.eye(4)[mapping.phi_of] * 0.9 + 0.025, np.eye(4) * 0.6 + 0.1, one_hot_model().metadata)
    Assistant(model, CORRECTIVE)  # no option asked: fine
    with pytest.raises(ConfigError, match="same_channel cannot apply to interface 'bare': its InterfaceSpec declares no channels"):
        Assistant(model, CORRECTIVE, safety=SafetyOptions(same_channel=True))
    with pytest.raises(ConfigError, match="no_motion_to_switch cannot apply to task 'no_switches'"):
        DecisionTable(InferenceTables.from_model(model), FILTER, safety=SafetyOptions(no_motion_to_switch=True))


def test_safety_never_turns_motion_into_a_mode_switch() -> None:
    ui = np.eye(4)[SNP_POINT_ROBOT.phi_of] * 0.97 + 0.0075
    um = np.eye(4) * 0.92 + 0.02
    um[0] = [0.02, 0.02, 0.94, 0.02]  # an intended Hard Puff is mostly measured as a Soft Puff
    model = UserModel("P01", SNP_POINT_ROBOT, ui, um, one_hot_model().metadata)
    plain = Assistant(model, CORRECTIVE).decide("x", "mode_r", "Soft Puff")
    assert (plain.outcome, plain.output) == ("corrected", "Hard Puff")
    safe = Assistant(model, CORRECTIVE, safety=SafetyOptions(no_motion_to_switch=True)).decide("x", "mode_r", "Soft Puff")
    assert (safe.outcome, safe.output) == ("filtered", "")
    assert "motion command into a mode switch" in safe.reason
    # The other direction, a measured switch corrected into motion, is not what the option forbids: it is still corrected.
    um2 = np.eye(4) * 0.92 + 0.02
    um2[2] = [0.94, 0.02, 0.02, 0.02]  # an intended Soft Puff is mostly measured as a Hard Puff
    switch_to_motion = UserModel("P01", SNP_POINT_ROBOT, ui, um2, one_hot_model().metadata)
    d = Assistant(switch_to_motion, CORRECTIVE, safety=SafetyOptions(no_motion_to_switch=True)).decide("x", "move_p", "Hard Puff")
    assert (d.outcome, d.output) == ("corrected", "Soft Puff") and "(safety:" not in d.reason


def test_at_most_k_interventions_per_event_scalar_and_batch() -> None:
    model = _always_wrong_model()
    assistant = Assistant(model, FILTER, safety=SafetyOptions(max_per_event=2))
    outcomes = [assistant.decide("x", "move_p", "Soft Sip", event_id=e).outcome for e in (1, 1, 1, 1, 2, 2, 2)]
    assert outcomes == ["filtered", "filtered", "passed", "passed", "filtered", "filtered", "passed"]
    assert "already had 2 intervention(s)" in assistant.decide("x", "move_p", "Soft Sip", event_id=2).reason
    # The goal's "no command" is task logic and never capped.
    assert all(assistant.decide("x", None, "Soft Sip", event_id=2).output == "" for _ in range(5))
    table = assistant.table
    cap = CapState(2)
    seen = []
    for event in (1, 1, 1, 1, 2, 2, 2):
        batch = table.lookup(np.array([0, 0]), np.array([0, NO_ACTION]), np.array([3, 3]), event=np.array([event, event]), cap=cap)
        seen.append(OUTCOMES[batch.outcome[0]])
        assert batch.output[1] == NO_COMMAND
    assert seen == outcomes
    with pytest.raises(ValueError, match="needs the lanes' event ids"):
        table.lookup(np.array([0]), np.array([0]), np.array([3]))


@settings(max_examples=25, deadline=None)
@given(st.lists(user_models(), min_size=1, max_size=3), st.lists(st.floats(0, 1), min_size=1, max_size=3), st.booleans(), st.booleans())
def test_stacked_tables_agree_with_single_assistants(
    models: list[UserModel], eps: list[float], same_channel: bool, no_switch: bool
) -> None:
    epsilon = np.array([eps[k % len(eps)] for k in range(len(models))])
    safety = SafetyOptions(same_channel=same_channel, no_motion_to_switch=no_switch)
    for policy in (FILTER, CORRECTIVE):
        stacked = DecisionTable(InferenceTables.from_models(models), policy, epsilon=epsilon, safety=safety)
        for k, model in enumerate(models):
            single = Assistant(model, policy, epsilon=float(epsilon[k]), safety=safety)
            for m, a, j in itertools.product(range(3), range(-1, 4), range(4)):
                d = single.decide(MODES[m], ACTIONS[a] if a >= 0 else None, LABELS[j])
                batch = stacked.lookup(np.array([m]), np.array([a]), np.array([j]), np.array([k]))
                assert OUTCOMES[batch.outcome[0]] == d.outcome
                assert (LABELS[batch.output[0]] if batch.output[0] >= 0 else "") == d.output


def test_a_policy_without_decide_arrays_is_tabulated_through_decide() -> None:
    @dataclass(frozen=True)
    class Cautious:
        """Blocks every measured Hard action (a toy third-party policy)."""

        name: str = "cautious"
        summary: str = "block hard blows"
        uses_inference: bool = True

        def decide(self, inference: Inference, *, epsilon: float) -> Verdict:
            if inference.measured.startswith("Hard"):
                return Verdict("filtered", "", "hard blows are blocked")
            return Verdict("passed", inference.measured, "soft blows pass")

    model = synthetic_model("paper", 0.3, 0.3)
    assistant = Assistant(model, Cautious())
    assert assistant.decide("y", "move_p", "Hard Sip").outcome == "filtered"
    assert assistant.decide("y", "move_p", "Soft Sip").outcome == "passed"
    stacked = DecisionTable(InferenceTables.from_models([model, model]), Cautious())
    assert list(stacked.lookup(np.array([1, 1]), np.array([0, 0]), np.array([1, 3]), np.array([1, 0])).outcome) == [1, 0]


def test_bad_policies_are_rejected_naming_them() -> None:
    @dataclass(frozen=True)
    class Liar(GatedPolicy):
        def decide_arrays(self, measured, inferred, entropy, evidence, *, epsilon):  # type: ignore[no-untyped-def]
            return np.zeros(measured.shape, np.int8), measured  # always "passed": disagrees with decide

    with pytest.raises(PluginError, match="'liar': decide_arrays disagrees with decide"):
        Assistant(synthetic_model("paper", 0.2, 0.2), Liar("liar", "x", "replace"))

    @dataclass(frozen=True)
    class Inventive:
        name: str = "inventive"
        summary: str = ""
        uses_inference: bool = True

        def decide(self, inference: Inference, *, epsilon: float) -> Verdict:
            return Verdict("corrected", "Medium Puff", "")

    with pytest.raises(PluginError, match="'inventive' returned output 'Medium Puff'"):
        Assistant(one_hot_model(), Inventive())
    with pytest.raises(PluginError, match="missing summary, decide"):
        validate_policy(type("P", (), {"name": "p", "uses_inference": True})(), "'p'")


def test_policies_are_plugins_found_by_name() -> None:
    assert {"none", "filter", "corrective"} <= set(installed_policies())
    assert load_policy("corrective") is CORRECTIVE
    with pytest.raises(PluginError) as err:
        load_policy("corective")
    assert str(err.value).startswith("no assistance policy 'corective' (did you mean 'corrective'?); installed: ")


@settings(max_examples=20, deadline=None)
@given(distributions(3, 4, 4), distributions(4, 6), st.floats(0, 1), st.booleans(), st.sampled_from([CORRECTIVE, FILTER, NONE]))
def test_a_deadband_reading_never_becomes_a_command(
    ui: np.ndarray, um: np.ndarray, epsilon: float, safe: bool, policy: GatedPolicy
) -> None:
    """A deadband class carries no command; no policy and no safety setting may turn it into a mode switch or motion."""
    labels = SIP_AND_PUFF.actions + SIP_AND_PUFF.deadband_labels
    model = UserModel("P01", SNP_POINT_ROBOT, ui, um, one_hot_model().metadata, measured_labels=labels)
    safety = SafetyOptions(same_channel=safe, no_motion_to_switch=safe)
    assistant = Assistant(model, policy, epsilon=epsilon, safety=safety)
    table = DecisionTable(InferenceTables.from_models([model, model]), policy, epsilon=epsilon, safety=safety)
    for (m, mode), (a, action), (j, measured) in itertools.product(enumerate(MODES), enumerate((*ACTIONS, None)), enumerate(labels)):
        d = assistant.decide(mode, action, measured)
        batch = table.lookup(np.array([m]), np.array([a if action else NO_ACTION]), np.array([j]), np.array([1]))
        if measured in SIP_AND_PUFF.deadband_labels:
            assert (d.output, d.outcome != "corrected", int(batch.output[0])) == ("", True, NO_COMMAND)
        else:
            assert d.output in ("", *LABELS) and int(batch.output[0]) in (NO_COMMAND, *range(len(LABELS)))


def test_the_reported_deadband_correction_now_passes_as_no_command() -> None:
    """A hard intent often read as deadband: the corrective policy used to turn the deadband reading into a mode switch."""
    base = synthetic_model("paper", 0.1, 0.3)
    um = np.zeros((4, 6))
    um[:, :4] = base.p_um_given_ui * 0.7
    um[0, 4] = um[1, 5] = um[2, 4] = um[3, 5] = 0.3
    labels = SIP_AND_PUFF.actions + SIP_AND_PUFF.deadband_labels
    model = UserModel("P01", SNP_POINT_ROBOT, base.p_ui_given_a, um, one_hot_model().metadata, measured_labels=labels)
    for optimal in ("mode_r", "move_p"):
        d = Assistant(model, CORRECTIVE).decide("x", optimal, "Soft-Hard Puff Deadband")
        assert d.inference is not None and d.inference.inferred != ""  # the inference still names an intent ...
        assert (d.outcome, d.output) == ("passed", "")  # ... but no command is created from it
        assert "a correction never creates one" in d.reason
    assert Assistant(model, CORRECTIVE).table.rule[0, 0, 2, 4] == 3


def test_large_stacks_build_vectorised() -> None:
    p_ui, p_um = synthetic_arrays("argallab-2020", 0.5, 0.5, count=5000, seed=1)
    table = DecisionTable(InferenceTables(SNP_POINT_ROBOT, p_ui, p_um), FILTER, epsilon=np.linspace(0.5, 0.9, 5000))
    assert table.outcome.shape == (5000, 3, 5, 4)


def test_no_command_is_one_shared_convention() -> None:
    import teleassist.model.assistance as assistance
    import teleassist.plugins.assistance as plugin_door
    from teleassist.model.vocabulary import NO_COMMAND as SHARED
    from teleassist.task import NO_INPUT

    assert SHARED == assistance.NO_COMMAND == plugin_door.NO_COMMAND == NO_INPUT == -1


def test_batch_lookups_are_bounds_checked_on_every_axis() -> None:
    """The reported hazard: measured = 4 on a 4-label table silently read the next cell (a Hard Puff)."""
    model = synthetic_model("paper", 0.2, 0.2)
    table = Assistant(model, CORRECTIVE).table
    tables = InferenceTables.from_model(model)
    one = np.array([0])
    with pytest.raises(ValueError, match="measured label index 4 is outside 0 … 3"):
        table.lookup(one, one, np.array([4]))
    with pytest.raises(ValueError, match="optimal action index -2 is outside"):
        table.lookup(one, np.array([-2]), one)
    with pytest.raises(ValueError, match="mode index 3 is outside 0 … 2"):
        table.lookup(np.array([3]), one, one)
    with pytest.raises(ValueError, match="model index 1 is outside 0 … 0"):
        table.lookup(one, one, one, np.array([1]))
    with pytest.raises(ValueError, match="measured label index -1"):
        tables.known_goal_batch(one, one, np.array([-1]))
    assert table.lookup(one, np.array([NO_ACTION]), np.array([3])).output[0] == NO_COMMAND  # the goal slot stays reachable


def test_no_optimal_action_is_none_or_the_empty_string_of_the_messages() -> None:
    assistant = Assistant(one_hot_model(), CORRECTIVE)
    assert assistant.decide("t", "", "Hard Sip") == assistant.decide("t", None, "Hard Sip")
    assert assistant.decide("t", "", "Hard Sip").output == ""


def test_the_paper_conditions_are_the_built_in_policies_in_the_papers_order() -> None:
    from teleassist.model.assistance import PAPER_CONDITIONS

    assert tuple(p.name for p in (NONE, FILTER, CORRECTIVE)) == PAPER_CONDITIONS
    assert set(PAPER_CONDITIONS) <= set(installed_policies())
