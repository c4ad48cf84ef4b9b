"""Episodes: seeded reproducibility, scalar loop = batch of one, the step cap, the assistance hook, counters."""

from __future__ import annotations

import numpy as np
import pytest

from teleassist.synthetic.episodes import PAD, run_episode, run_episodes
from teleassist.synthetic.user import SyntheticUser, UserSampler
from teleassist.task import build_graph, trial_grid

GRAPH = build_graph(trial_grid())


def noisy_user(eta_ui: float, eta_um: float) -> SyntheticUser:
    """The paper's noise form, (1 − η)·onehot + η/|Φ|, written out here so the test does not depend on the model package."""
    exact = SyntheticUser.exact()
    return SyntheticUser((1 - eta_ui) * exact.p_ui_given_a + eta_ui / 4, (1 - eta_um) * np.eye(4) + eta_um / 4, name=f"{eta_ui}/{eta_um}")


USERS = [noisy_user(0.1, 0.1), noisy_user(0.3, 0.5), noisy_user(0.7, 0.7)]
SAMPLER = UserSampler(GRAPH, USERS)


def batch(seed: int, n: int = 600, record: bool = True):
    rng = np.random.default_rng(seed)
    starts = GRAPH.start_state[rng.integers(len(GRAPH.trials), size=n)]
    users = rng.integers(len(USERS), size=n)
    return run_episodes(SAMPLER, starts, rng, users=users, record=record)


def test_a_seeded_run_gives_the_same_steps_every_time() -> None:
    a, b = batch(2024), batch(2024)
    for field in ("state", "action", "phi_i", "phi_m", "applied"):
        assert np.array_equal(getattr(a.trace, field), getattr(b.trace, field)), field
    assert np.array_equal(a.total_steps, b.total_steps)
    assert not np.array_equal(a.trace.phi_m, batch(2025).trace.phi_m)
    one = run_episode(SAMPLER, int(GRAPH.start_state[3]), np.random.default_rng(9), user=2)
    again = run_episode(SAMPLER, int(GRAPH.start_state[3]), np.random.default_rng(9), user=2)
    assert np.array_equal(one.trace.phi_m, again.trace.phi_m) and one.total_steps[0] == again.total_steps[0]


@pytest.mark.parametrize("seed", range(8))
def test_the_scalar_loop_equals_a_batch_of_one(seed: int) -> None:
    start, user = int(GRAPH.start_state[seed * 23 % len(GRAPH.trials)]), seed % len(USERS)
    vec = run_episodes(SAMPLER, np.array([start]), np.random.default_rng(seed), users=np.array([user]), record=True)
    ref = run_episode(SAMPLER, start, np.random.default_rng(seed), user=user)
    for field in ("state", "action", "phi_i", "phi_m", "applied"):
        assert np.array_equal(getattr(vec.trace, field), getattr(ref.trace, field)), field
    for field in ("total_steps", "reached_goal", "mode_switches", "interventions", "final_state"):
        assert np.array_equal(getattr(vec, field), getattr(ref, field)), field


def test_traces_replay_through_the_graph_and_counters_agree() -> None:
    b = batch(7)
    for i in range(len(b)):
        n = int(b.total_steps[i])
        states = b.trace.state[i, :n]
        assert states[0] == b.start_state[i] and np.all(b.trace.state[i, n:] == PAD)
        after = GRAPH.next_state_by_phi[states, b.trace.applied[i, :n]]
        assert np.array_equal(after[:-1], states[1:]) and after[-1] == b.final_state[i]
        assert b.mode_switches[i] == np.count_nonzero(GRAPH.mode[after] != GRAPH.mode[states])
        assert b.reached_goal[i] == GRAPH.is_goal[b.final_state[i]]
        assert b.reached_goal[i] or n == 200
        assert not GRAPH.is_goal[states].any()


def test_the_exact_user_needs_exactly_the_optimal_steps_on_every_trial() -> None:
    sampler = UserSampler(GRAPH, SyntheticUser.exact())
    out = run_episodes(sampler, GRAPH.start_state, np.random.default_rng(0))
    assert out.reached_goal.all()
    assert np.array_equal(out.total_steps, GRAPH.cost_to_go[GRAPH.start_state])
    assert np.array_equal(out.mode_switches, [GRAPH.optimal_mode_switches(i) for i in range(len(GRAPH.trials))])


def test_episodes_that_never_arrive_stop_at_the_cap() -> None:
    always_hard_sip = SyntheticUser(SyntheticUser.exact().p_ui_given_a, np.tile(np.eye(4)[1], (4, 1)), name="hard sip")
    out = run_episodes(UserSampler(GRAPH, always_hard_sip), GRAPH.start_state[:10], np.random.default_rng(0), max_steps=50)
    assert np.all(out.total_steps == 50) and not out.reached_goal.any()
    assert np.all(out.mode_switches == 50)


def test_the_assistance_hook_decides_what_the_robot_acts_on() -> None:
    rng = np.random.default_rng(1)
    starts = np.repeat(GRAPH.start_state[:40], 5)
    users = np.full(starts.size, 2)
    blocked = run_episodes(SAMPLER, starts, rng, users=users, assist=lambda s, phi, u: np.full_like(phi, GRAPH.no_command), max_steps=30)
    assert np.all(blocked.total_steps == 30) and np.all(blocked.interventions == 30) and np.all(blocked.final_state == starts)
    oracle = run_episodes(SAMPLER, starts, rng, users=users, assist=lambda s, phi, u: GRAPH.optimal_phi[s])
    assert np.array_equal(oracle.total_steps, GRAPH.cost_to_go[starts])
    scalar = run_episode(SAMPLER, int(starts[0]), rng, user=2, assist=lambda s, phi, u: int(GRAPH.optimal_phi[s]))
    assert scalar.total_steps[0] == GRAPH.cost_to_go[starts[0]]


def test_assistance_may_block_with_no_command_and_an_out_of_range_index_raises() -> None:
    from teleassist.model.vocabulary import NO_COMMAND

    rng = np.random.default_rng(2)
    starts = GRAPH.start_state[:20]
    blocked = run_episodes(SAMPLER, starts, rng, assist=lambda s, phi, u: np.full_like(phi, NO_COMMAND), max_steps=10)
    assert np.all(blocked.final_state == starts) and np.all(blocked.total_steps == 10)
    with pytest.raises(ValueError, match="applied index -2"):
        run_episodes(SAMPLER, starts, rng, assist=lambda s, phi, u: np.full_like(phi, -2), max_steps=10)
    with pytest.raises(ValueError, match="applied index 7"):
        run_episode(SAMPLER, int(starts[0]), rng, assist=lambda s, phi, u: 7, max_steps=10)


def test_noisier_users_need_more_steps() -> None:
    out = batch(3, n=3000, record=False)
    means = [out.total_steps[out.user == i].mean() for i in range(len(USERS))]
    assert means[0] < means[1] < means[2]
    assert out.trace is None


def test_invalid_arguments_are_rejected() -> None:
    with pytest.raises(ValueError, match="max_steps"):
        run_episodes(SAMPLER, GRAPH.start_state, np.random.default_rng(0), max_steps=0)
    with pytest.raises(ValueError, match="users has shape"):
        run_episodes(SAMPLER, GRAPH.start_state, np.random.default_rng(0), users=np.zeros(3))


def test_paired_streams_give_each_episode_its_own_draws_whatever_the_others_do() -> None:
    """With paired=True, episode i's uniforms are row i of every step's block: another episode ending sooner shifts nothing."""
    starts = GRAPH.start_state[[0, 5, 9]]
    users = np.array([0, 1, 2])
    a = run_episodes(SAMPLER, starts, np.random.default_rng(4), users=users, record=True, paired=True)
    oracle = run_episodes(
        SAMPLER,
        starts,
        np.random.default_rng(4),
        users=users,
        record=True,
        paired=True,
        assist=lambda s, phi, u: np.where(u == 0, GRAPH.optimal_phi[s], phi),
    )
    assert oracle.total_steps[0] == GRAPH.cost_to_go[starts[0]] and oracle.total_steps[0] != a.total_steps[0]  # episode 0 changed
    for field in ("state", "action", "phi_i", "phi_m", "applied"):  # episodes 1 and 2 did not
        assert np.array_equal(getattr(oracle.trace, field)[1:], getattr(a.trace, field)[1:]), field
    unpaired = run_episodes(
        SAMPLER,
        starts,
        np.random.default_rng(4),
        users=users,
        record=True,
        assist=lambda s, phi, u: np.where(u == 0, GRAPH.optimal_phi[s], phi),
    )
    plain = run_episodes(SAMPLER, starts, np.random.default_rng(4), users=users, record=True)
    assert not np.array_equal(unpaired.trace.phi_m[1:], plain.trace.phi_m[1:])  # without pairing the others' draws shift


def test_users_of_one_temperature_share_one_policy_table() -> None:
    sampler = UserSampler(
        GRAPH, [noisy_user(0.1, 0.1)] * 50 + [SyntheticUser(noisy_user(0.1, 0.1).p_ui_given_a, np.eye(4), temperature=2.0)]
    )
    assert sampler._policy.shape[0] == 2 * GRAPH.n_states
    states = np.full(20_000, GRAPH.start_state[0])
    hot = sampler.draw(states, np.random.default_rng(0), np.full(states.size, 50))
    cold = sampler.draw(states, np.random.default_rng(0), np.full(states.size, 49))
    assert np.all(cold.action == GRAPH.optimal_action[states[0]]) and len(np.unique(hot.action)) > 1
