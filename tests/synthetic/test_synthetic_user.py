"""The synthetic user: validation, inverse-CDF draws, empirical φm frequencies against its model, policies, batches of users."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teleassist.errors import ConfigError
from teleassist.model.vocabulary import POINT_ROBOT, SIP_AND_PUFF, SNP_POINT_ROBOT, ControlMapping
from teleassist.synthetic.user import SyntheticUser, UserSampler, cumulative, policy_table
from teleassist.task import NO_ACTION, build_graph, make_trial, trial_grid

GRAPH = build_graph(trial_grid(turns=(1, 3)))
N_MODES, N_ACTIONS, N_PHI = 3, 4, 4


def random_user(seed: int, concentration: float, temperature: float = 0.0, zeros: bool = False) -> SyntheticUser:
    rng = np.random.default_rng(seed)
    p_ui = rng.dirichlet(np.full(N_PHI, concentration), size=(N_MODES, N_ACTIONS))
    p_um = rng.dirichlet(np.full(N_PHI, concentration), size=N_PHI)
    if zeros:  # knock out entries to exercise zero-probability columns
        p_um[rng.random(p_um.shape) < 0.4] = 0.0
        p_um[np.arange(N_PHI), rng.integers(N_PHI, size=N_PHI)] += 0.5
        p_um /= p_um.sum(axis=1, keepdims=True)
    return SyntheticUser(p_ui, p_um, temperature=temperature, name=f"random-{seed}")


def assert_frequencies(counts: np.ndarray, p: np.ndarray, sigmas: float = 5.0) -> None:
    n = counts.sum()
    sd = np.sqrt(n * p * (1 - p)) + 1.0
    assert np.all(np.abs(counts - n * p) <= sigmas * sd), (counts / n, p)
    assert np.all(counts[p == 0] == 0)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), concentration=st.floats(0.2, 5.0), zeros=st.booleans(), state=st.integers(0, GRAPH.n_states - 1))
def test_empirical_measured_action_frequencies_match_the_model(seed: int, concentration: float, zeros: bool, state: int) -> None:
    user = random_user(seed, concentration, zeros=zeros)
    sampler = UserSampler(GRAPH, user)
    draw = sampler.draw(np.full(40_000, state), np.random.default_rng(seed))
    a = int(GRAPH.optimal_action[state])
    if a == NO_ACTION:  # goal: uniform policy row
        assert_frequencies(np.bincount(draw.action, minlength=N_ACTIONS), np.full(N_ACTIONS, 0.25))
        return
    assert np.all(draw.action == a)
    mode = int(GRAPH.mode[state])
    assert_frequencies(np.bincount(draw.phi_i, minlength=N_PHI), user.p_ui_given_a[mode, a])
    assert_frequencies(np.bincount(draw.phi_m, minlength=N_PHI), user.p_um_given_a()[mode, a])
    for phi_i in range(N_PHI):  # and φm | φi row by row
        sel = draw.phi_i == phi_i
        if sel.sum() > 200:
            assert_frequencies(np.bincount(draw.phi_m[sel], minlength=N_PHI), user.p_um_given_ui[phi_i])


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0, 1), min_size=1, max_size=8).filter(lambda p: sum(p) > 1e-3), st.floats(0, 1, exclude_max=True))
def test_inverse_cdf_never_draws_a_zero_probability_entry(weights: list[float], u: float) -> None:
    p = np.array(weights) / sum(weights)
    cdf = cumulative(p[None, :])[0]
    index = int((u >= cdf).sum())
    assert 0 <= index < p.size and p[index] > 0
    assert cdf[-1] == 1.0 and np.all(np.diff(cdf) >= 0)


def test_softmax_policy_follows_costs_and_its_frequencies() -> None:
    greedy = policy_table(GRAPH, 0.0)
    live = GRAPH.optimal_action != NO_ACTION
    assert np.array_equal(greedy[live].argmax(axis=1), GRAPH.optimal_action[live]) and np.all(greedy[live].max(axis=1) == 1)
    warm = policy_table(GRAPH, 1.0)
    costs = GRAPH.action_costs()
    s = int(GRAPH.start_state[0])
    expected = np.exp(-(costs[s] - costs[s].min()))
    assert np.allclose(warm[s], expected / expected.sum())
    hot = policy_table(GRAPH, 1e6)
    assert np.allclose(hot[live], 0.25, atol=1e-4)
    user = SyntheticUser.exact(temperature=1.0)
    draw = UserSampler(GRAPH, user).draw(np.full(40_000, s), np.random.default_rng(3))
    assert_frequencies(np.bincount(draw.action, minlength=N_ACTIONS), warm[s])


def test_a_batch_of_users_draws_each_from_its_own_model() -> None:
    users = [random_user(i, 1.0) for i in range(3)]
    sampler = UserSampler(GRAPH, users)
    state = int(GRAPH.start_state[5])
    who = np.repeat(np.arange(3), 30_000)
    draw = sampler.draw(np.full(who.size, state), np.random.default_rng(11), who)
    mode, a = int(GRAPH.mode[state]), int(GRAPH.optimal_action[state])
    for i, user in enumerate(users):
        assert_frequencies(np.bincount(draw.phi_m[who == i], minlength=N_PHI), user.p_um_given_a()[mode, a])


def test_scalar_draw_consumes_the_stream_like_a_batch_of_one() -> None:
    users = [random_user(1, 0.5, temperature=0.7), random_user(2, 2.0)]
    sampler = UserSampler(GRAPH, users)
    r1, r2 = np.random.default_rng(42), np.random.default_rng(42)
    for state in range(0, GRAPH.n_states, 37):
        for user in (0, 1):
            batch = sampler.draw(np.array([state]), r1, np.array([user]))
            assert sampler.draw_one(state, r2, user) == (int(batch.action[0]), int(batch.phi_i[0]), int(batch.phi_m[0]))


def test_the_exact_user_issues_f_of_the_optimal_action() -> None:
    draw = UserSampler(GRAPH, SyntheticUser.exact()).draw(np.arange(GRAPH.n_states), np.random.default_rng(0))
    live = GRAPH.optimal_action != NO_ACTION
    assert np.array_equal(draw.phi_m[live], GRAPH.optimal_phi[live])
    assert np.array_equal(draw.phi_i, draw.phi_m)


class _Model:
    def __init__(self, p_ui: np.ndarray, p_um: np.ndarray) -> None:
        self.p_ui_given_a, self.p_um_given_ui = p_ui, p_um


def test_from_model_accepts_any_object_with_the_two_arrays() -> None:
    exact = SyntheticUser.exact()
    user = SyntheticUser.from_model(_Model(exact.p_ui_given_a, exact.p_um_given_ui), temperature=0.5, name="m")
    assert np.array_equal(user.p_ui_given_a, exact.p_ui_given_a) and user.temperature == 0.5
    assert not user.p_ui_given_a.flags.writeable


@pytest.mark.parametrize(
    ("p_ui", "p_um", "temperature", "message"),
    [
        (np.full((3, 4, 4), 0.25), np.full((4, 3), 1 / 3), 0.0, r"p_um_given_ui must have shape \(4, 4\)"),
        (
            np.full((3, 4, 4), 0.25),
            np.full((4, 5), 1 / 5),
            0.0,
            r"p_um_given_ui must have shape \(4, 4\)",
        ),  # neither Φ nor Φ + both deadbands
        (np.full((3, 4, 4), 0.3), np.full((4, 4), 0.25), 0.0, r"p_ui_given_a: row \(0, 0\) sums to 1.2"),
        (np.full((3, 4, 4), 0.25), np.full((4, 4), np.nan), 0.0, "finite and non-negative"),
        (np.full((3, 4, 4), 0.25), np.full((4, 4), 0.25), -1.0, "temperature"),
    ],
)
def test_invalid_distributions_are_rejected_with_a_clear_message(p_ui, p_um, temperature, message) -> None:
    with pytest.raises(ConfigError, match=message):
        SyntheticUser(p_ui, p_um, temperature=temperature)


def test_sampler_rejects_no_users_and_users_of_another_mapping() -> None:
    with pytest.raises(ConfigError, match="at least one user"):
        UserSampler(GRAPH, [])
    swapped = {m: {**row, "move_p": row["move_n"], "move_n": row["move_p"]} for m, row in SNP_POINT_ROBOT.table.items()}
    other = ControlMapping(SIP_AND_PUFF, POINT_ROBOT, swapped)
    with pytest.raises(ConfigError, match="another control mapping"):
        UserSampler(GRAPH, SyntheticUser.exact(other))
    assert UserSampler(build_graph(make_trial(turns=1), other), SyntheticUser.exact(other)).n_phi == N_PHI


def test_a_distortion_with_deadband_columns_is_a_user_too() -> None:
    """A model fitted with --deadband class has (|Φ|, |Φ| + deadbands) distortion: its deadband draws carry no command."""
    from teleassist.synthetic.episodes import run_episodes

    exact = SyntheticUser.exact()
    p_um = np.hstack([0.7 * np.eye(4), np.array([[0.3, 0.0], [0.0, 0.3], [0.3, 0.0], [0.0, 0.3]])])
    user = SyntheticUser(exact.p_ui_given_a, p_um, name="deadbands")
    assert user.measured_labels == SIP_AND_PUFF.actions + SIP_AND_PUFF.deadband_labels
    sampler = UserSampler(GRAPH, user)
    assert sampler.n_measured == 6
    draw = sampler.draw(np.full(40_000, GRAPH.start_state[0]), np.random.default_rng(5))
    assert set(np.unique(draw.phi_m)) <= {0, 1, 2, 3, 4, 5} and (draw.phi_m >= 4).mean() == pytest.approx(0.3, abs=0.01)
    rng = np.random.default_rng(6)
    out = run_episodes(sampler, GRAPH.start_state[:50], rng, max_steps=400, record=True)
    deadband = out.trace.phi_m >= 4
    assert deadband.any() and np.all(
        out.trace.state[:, 1:][deadband[:, :-1]] == out.trace.state[:, :-1][deadband[:, :-1]]
    )  # a deadband draw moves nothing
    assert out.reached_goal.all()
    with pytest.raises(ConfigError, match="must share their measured labels"):
        UserSampler(GRAPH, [user, exact])
