"""Both inference forms against brute-force enumeration of the joint, and the batch API against the scalar one."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from model_strategies import distributions, one_hot_model, user_models

from teleassist.model.inference import InferenceTables, action_prior, encode, normalized_entropy, softmax
from teleassist.model.user_model import UserModel
from teleassist.model.vocabulary import SNP_POINT_ROBOT, UnknownLabel

LABELS = SNP_POINT_ROBOT.interface.actions
MODES = SNP_POINT_ROBOT.task.modes
ACTIONS = SNP_POINT_ROBOT.task.actions


def brute_entropy(p: list[float]) -> float:
    return -sum(x * math.log2(x + 2.2250738585072014e-308) for x in p) / math.log2(len(p))


def brute_known_goal(model: UserModel, m: int, a: int, j: int) -> tuple[list[float], int]:
    """p(φi | φm) by enumerating the joint p(φi, φm | a*, mode) and conditioning on φm."""
    joint = {(i, k): model.p_ui_given_a[m, a, i] * model.p_um_given_ui[i, k] for i in range(4) for k in range(4)}
    evidence = sum(joint[(i, j)] for i in range(4))
    post = [joint[(i, j)] / evidence for i in range(4)] if evidence > 0 else [0.25] * 4
    best = max(post)
    return post, next(i for i in range(4) if post[i] == best)


@settings(max_examples=60, deadline=None)
@given(user_models())
def test_known_goal_posterior_equals_brute_force_enumeration(model: UserModel) -> None:
    tables = InferenceTables.from_model(model)
    for m, a, j in itertools.product(range(3), range(4), range(4)):
        post, best = brute_known_goal(model, m, a, j)
        got = tables.posterior(m, a, j)
        assert got == pytest.approx(post, abs=1e-12)
        assert got.sum() == pytest.approx(1.0, abs=1e-12)
        inference = tables.known_goal(MODES[m], ACTIONS[a], LABELS[j])
        assert sum(inference.posterior) == pytest.approx(1.0, abs=1e-12)
        assert inference.entropy == pytest.approx(brute_entropy(post), abs=1e-12)
        assert 0.0 <= inference.entropy <= 1.0 + 1e-12
        if inference.evidence == 0.0:  # nothing to infer from: the measurement stands
            assert inference.inferred == LABELS[j]
        elif max(post) - sorted(post)[-2] > 1e-12 or post.count(max(post)) > 1:  # a clear winner or an exact tie
            assert inference.inferred == LABELS[best]


def test_ties_go_to_the_first_label_in_canonical_order() -> None:
    model = one_hot_model()
    uniform = UserModel("P01", SNP_POINT_ROBOT, np.full((3, 4, 4), 0.25), np.full((4, 4), 0.25), model.metadata)
    tables = InferenceTables.from_model(uniform)
    inference = tables.known_goal("y", "move_n", "Soft Sip")
    assert inference.inferred == "Hard Puff"
    assert inference.entropy == pytest.approx(1.0)
    # Two-way tie between Soft Puff and Soft Sip: Soft Puff comes first in HP, HS, SP, SS.
    ui = np.zeros((3, 4, 4))
    ui[..., 2] = ui[..., 3] = 0.5
    tied = UserModel("P01", SNP_POINT_ROBOT, ui, np.full((4, 4), 0.25), model.metadata)
    assert InferenceTables.from_model(tied).known_goal("x", "move_p", "Soft Sip").inferred == "Soft Puff"


def test_an_impossible_measurement_has_zero_evidence_and_uniform_posterior() -> None:
    tables = InferenceTables.from_model(one_hot_model())
    inference = tables.known_goal("x", "move_p", "Hard Sip")  # a* = move_p means Soft Puff, measured exactly
    assert inference.evidence == 0.0
    assert inference.inferred == "Hard Sip"
    assert inference.posterior == (0.25,) * 4
    assert inference.entropy == pytest.approx(1.0)
    full = tables.full("t", "Hard Sip", [1.0, 0.0, 0.0, 0.0])
    assert (full.evidence, full.inferred, full.inferred_action) == (0.0, "Hard Sip", "mode_l")
    batch = tables.full_batch(np.array([2]), np.array([1]), np.array([[1.0, 0.0, 0.0, 0.0]]))
    assert (batch.inferred[0], batch.action[0]) == (1, 3)


@st.composite
def full_form_inputs(draw: st.DrawFn) -> tuple[UserModel, np.ndarray, np.ndarray, int, int]:
    model = draw(user_models())
    states = draw(st.integers(1, 4))
    return model, draw(distributions(states, 4)), draw(distributions(states)), draw(st.integers(0, 2)), draw(st.integers(0, 3))


@settings(max_examples=60, deadline=None)
@given(full_form_inputs())
def test_full_form_equals_brute_force_enumeration_of_eq_6(case: tuple[UserModel, np.ndarray, np.ndarray, int, int]) -> None:
    model, p_a_given_s, p_s, m, j = case
    weights = [
        sum(p_a_given_s[s, a] * p_s[s] for s in range(len(p_s)))
        * sum(model.p_um_given_ui[i, j] * model.p_ui_given_a[m, a, i] for i in range(4))
        for a in range(4)
    ]
    total = sum(weights)
    expected = [w / total for w in weights] if total > 0 else [0.25] * 4
    tables = InferenceTables.from_model(model)
    inference = tables.full(MODES[m], LABELS[j], action_prior(p_a_given_s, p_s))
    assert inference.action_posterior == pytest.approx(expected, abs=1e-12)
    assert sum(inference.posterior) == pytest.approx(1.0, abs=1e-12)
    assert inference.entropy == pytest.approx(brute_entropy(expected), abs=1e-12)
    best = max(expected)
    if sum(abs(x - best) < 1e-12 for x in expected) == 1:
        a = expected.index(best)
        assert inference.inferred_action == ACTIONS[a]
        assert inference.inferred == SNP_POINT_ROBOT.phi(MODES[m], ACTIONS[a])


def test_full_form_with_a_delta_prior_is_the_known_goal_argmax_over_actions() -> None:
    """With p(a) a delta on a*, the full form infers a* whatever is measured (if possible at all)."""
    model = UserModel("P01", SNP_POINT_ROBOT, np.full((3, 4, 4), 0.25), np.full((4, 4), 0.25), one_hot_model().metadata)
    tables = InferenceTables.from_model(model)
    inference = tables.full("t", "Hard Puff", [0.0, 1.0, 0.0, 0.0])
    assert inference.inferred_action == "move_n"
    assert inference.inferred == "Soft Puff"
    assert inference.entropy == pytest.approx(0.0, abs=1e-12)


@settings(max_examples=30, deadline=None)
@given(st.lists(user_models(), min_size=1, max_size=4), st.integers(0, 2**32 - 1))
def test_batch_and_stacked_lookups_equal_the_scalar_path(models: list[UserModel], seed: int) -> None:
    stack = InferenceTables.from_models(models)
    rng = np.random.default_rng(seed)
    n = 64
    k, m, a, j = rng.integers(0, len(models), n), rng.integers(0, 3, n), rng.integers(0, 4, n), rng.integers(0, 4, n)
    batch = stack.known_goal_batch(m, a, j, k)
    prior = rng.random((n, 4))
    full = stack.full_batch(m, j, prior, k)
    for lane in range(n):
        single = InferenceTables.from_model(models[k[lane]])
        one = single.known_goal_at(m[lane], a[lane], j[lane])
        assert LABELS[batch.inferred[lane]] == one.inferred
        assert batch.entropy[lane] == pytest.approx(one.entropy, abs=1e-12)
        f = single.full(MODES[m[lane]], LABELS[j[lane]], prior[lane])
        assert full.posterior[lane] == pytest.approx(f.action_posterior, abs=1e-12)
        assert LABELS[full.inferred[lane]] == f.inferred


def test_batch_rejects_a_missing_optimal_action() -> None:
    tables = InferenceTables.from_model(one_hot_model())
    with pytest.raises(ValueError, match="needs an optimal action"):
        tables.known_goal_batch(np.array([0]), np.array([-1]), np.array([0]))


def test_helpers() -> None:
    assert normalized_entropy(np.array([1.0, 0.0, 0.0, 0.0])) == pytest.approx(0.0)
    assert normalized_entropy(np.array([[0.25] * 4, [0.5, 0.5, 0, 0]])) == pytest.approx([1.0, 0.5])
    assert softmax(np.array([0.0, 0.0, np.log(2.0)])) == pytest.approx([0.25, 0.25, 0.5])
    assert action_prior(np.eye(4)[[0, 2]], np.array([0.3, 0.7])) == pytest.approx([0.3, 0.0, 0.7, 0.0])
    assert list(encode(["Soft Sip", "Hard Puff"], LABELS)) == [3, 0]
    with pytest.raises(UnknownLabel, match="unknown label 'Zero Band'"):
        encode(["Zero Band"], LABELS)
    tables = InferenceTables.from_model(one_hot_model())
    with pytest.raises(ValueError, match="full-form prior must be 4"):
        tables.full("x", "Soft Puff", [0.5, 0.5])
    with pytest.raises(UnknownLabel, match="unknown measured label 'Zero Band'"):
        tables.known_goal("x", "move_p", "Zero Band")


def test_messages_carry_the_inference() -> None:
    tables = InferenceTables.from_model(one_hot_model().with_ref("P01/sip_and_puff/3"))
    msg = tables.known_goal("x", "move_p", "Soft Puff").to_message(interface="snp", event_id=4, seq=9)
    assert (msg.inferred, msg.measured, msg.optimal_action, msg.form, msg.model, msg.event_id, msg.seq) == (
        "Soft Puff",
        "Soft Puff",
        "move_p",
        "known_goal",
        "P01/sip_and_puff/3",
        4,
        9,
    )
    assert msg.labels == list(LABELS)
