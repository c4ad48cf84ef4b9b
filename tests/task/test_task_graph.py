"""The discrete graph: transitions, computed cost-to-go, the greedy optimal action and the optimal plan."""

from __future__ import annotations

import numpy as np
import pytest

from teleassist.model.vocabulary import POINT_ROBOT, SNP_POINT_ROBOT
from teleassist.task import MODE_L, MODE_R, MOVE_N, MOVE_P, NO_ACTION, UNREACHABLE, build_graph, make_trial, trial_grid

GRID = trial_grid()
GRAPH = build_graph(GRID)


def test_optimal_plan_counts_follow_from_the_path_structure() -> None:
    """One initial switch, one per corner, one more at the turn corner; one move per segment plus the rotation."""
    for i, trial in enumerate(GRID):
        n = trial.turns
        assert GRAPH.optimal_mode_switches(i) == 1 + n + 1, trial.name
        assert GRAPH.optimal_steps(i) == (n + 2) + (n + 1) + 1, trial.name
        assert len(GRAPH.optimal_plan(i)) == GRAPH.optimal_steps(i)


def test_optimal_action_is_greedy_with_canonical_ties() -> None:
    live = GRAPH.optimal_action != NO_ACTION
    assert np.array_equal(live, ~GRAPH.is_goal & (GRAPH.cost_to_go != UNREACHABLE))
    for s in np.flatnonzero(live):
        succ = GRAPH.cost_to_go[GRAPH.next_state[s]]
        best = [a for a in range(len(POINT_ROBOT.actions)) if succ[a] == GRAPH.cost_to_go[s] - 1]
        assert best and GRAPH.optimal_action[s] == best[0]
        assert GRAPH.optimal_phi[s] == SNP_POINT_ROBOT.phi_of[GRAPH.mode[s], best[0]]


def test_cost_to_go_satisfies_bellman() -> None:
    reachable = GRAPH.cost_to_go != UNREACHABLE
    assert np.all(GRAPH.cost_to_go[GRAPH.is_goal] == 0)
    inner = reachable & ~GRAPH.is_goal
    assert np.array_equal(GRAPH.cost_to_go[inner], GRAPH.cost_to_go[GRAPH.next_state[inner]].min(axis=1) + 1)
    # every state a trial can reach from its start has a way to the goal
    frontier = set(GRAPH.start_state.tolist())
    seen = set(frontier)
    while frontier:
        frontier = {int(n) for s in frontier for n in GRAPH.next_state[s]} - seen
        seen |= frontier
    assert all(GRAPH.cost_to_go[s] != UNREACHABLE for s in seen)


def test_mode_switches_cycle_both_ways_and_keep_the_place() -> None:
    s = np.arange(GRAPH.n_states)
    right, left = GRAPH.next_state[:, MODE_R], GRAPH.next_state[:, MODE_L]
    assert np.array_equal(GRAPH.next_state[GRAPH.next_state[right, MODE_R], MODE_R], s)
    assert np.array_equal(GRAPH.next_state[right, MODE_L], s)
    assert np.array_equal(GRAPH.next_state[left, MODE_R], s)
    assert np.array_equal(GRAPH.mode[right], (GRAPH.mode + 1) % 3)
    for arr in (GRAPH.location, GRAPH.oriented, GRAPH.trial):
        assert np.array_equal(arr[right], arr) and np.array_equal(arr[left], arr)


def test_motion_only_goes_forward_on_the_path() -> None:
    for a in (MOVE_P, MOVE_N):
        nxt = GRAPH.next_state[:, a]
        assert np.array_equal(GRAPH.mode[nxt], GRAPH.mode)
        dloc = GRAPH.location[nxt].astype(int) - GRAPH.location
        dori = GRAPH.oriented[nxt].astype(int) - GRAPH.oriented
        assert set(np.unique(dloc)) <= {0, 1} and set(np.unique(dori)) <= {0, 1}
        assert not np.any((dloc == 1) & (dori == 1))
        # rotation only at the turn corner, in mode t
        turned = np.flatnonzero(dori == 1)
        corners = np.array([GRAPH.trials[t].turn_corner for t in GRAPH.trial[turned]])
        assert np.array_equal(GRAPH.location[turned], corners) and np.all(GRAPH.mode[turned] == POINT_ROBOT.mode_index("t"))
        # the path beyond the turn corner opens only once the robot faces the goal orientation
        left_corner = np.flatnonzero((dloc == 1) & (GRAPH.location == [GRAPH.trials[t].turn_corner for t in GRAPH.trial]))
        assert np.all(GRAPH.oriented[left_corner])
    # each forward step has exactly one action that makes it
    forward = (GRAPH.next_state[:, [MOVE_P, MOVE_N]] != np.arange(GRAPH.n_states)[:, None]).sum(axis=1)
    assert forward.max() == 1


def test_interface_actions_act_through_f_of_the_current_mode() -> None:
    for s in range(0, GRAPH.n_states, 7):
        for phi in range(4):
            a = SNP_POINT_ROBOT.action_of[GRAPH.mode[s], phi]
            assert GRAPH.next_state_by_phi[s, phi] == GRAPH.next_state[s, a]
        assert GRAPH.next_state_by_phi[s, GRAPH.no_command] == s


def test_stacked_graph_equals_separate_graphs_shifted() -> None:
    for i in (0, 57, len(GRID) - 1):
        alone = build_graph(GRID[i])
        block = slice(int(GRAPH.offsets[i]), int(GRAPH.offsets[i]) + alone.n_states)
        assert np.array_equal(GRAPH.next_state[block] - GRAPH.offsets[i], alone.next_state)
        assert np.array_equal(GRAPH.optimal_action[block], alone.optimal_action)
        assert GRAPH.start_state[i] - GRAPH.offsets[i] == alone.start_state[0]


def test_state_index_and_decode_are_inverse() -> None:
    for s in range(0, GRAPH.n_states, 13):
        d = GRAPH.decode(s)
        assert GRAPH.state_index(d.trial, d.location, d.oriented, d.mode) == s
    with pytest.raises(IndexError):
        GRAPH.state_index(0, 9, False, "x")


def test_distance_to_goal_is_manhattan_from_the_waypoint() -> None:
    trial = make_trial(turns=3)
    g = build_graph(trial)
    for loc, (x, y) in enumerate(trial.waypoints):
        s = g.state_index(0, loc, False, "x")
        assert g.distance_to_goal[s] == pytest.approx(abs(x - trial.goal[0]) + abs(y - trial.goal[1]))


def test_arrays_are_read_only() -> None:
    with pytest.raises(ValueError):
        GRAPH.next_state[0, 0] = 1


def test_columns_adapt_decision_outputs_and_measured_labels_to_the_graph() -> None:
    from teleassist.model.assistance import DecisionTable
    from teleassist.model.inference import InferenceTables
    from teleassist.model.vocabulary import NO_COMMAND
    from teleassist.plugins.assistance import FILTER

    n_phi = len(SNP_POINT_ROBOT.interface.actions)
    assert list(GRAPH.columns(np.array([0, 3, NO_COMMAND, GRAPH.no_command]))) == [0, 3, n_phi, n_phi]
    assert list(GRAPH.columns(np.array([4, 5]), labels=6)) == [n_phi, n_phi]  # deadband classes carry no command
    for bad, labels in ((-2, None), (5, None), (6, 6)):
        with pytest.raises(ValueError, match=f"applied index {bad} is neither"):
            GRAPH.columns(np.array([bad]), labels=labels)
    # a filter's decisions (NO_COMMAND where it blocks) drive the graph exactly: blocked = self-loop, passed = f(mode, φ)
    um = np.eye(4)[[1, 0, 3, 2]] * 0.9 + 0.025  # every φ mostly measured as its opposite: the filter blocks a lot
    ui = np.eye(4)[SNP_POINT_ROBOT.phi_of] * 0.97 + 0.0075
    table = DecisionTable(InferenceTables(SNP_POINT_ROBOT, ui, um), FILTER)
    s = np.arange(GRAPH.n_states)
    for j in range(4):
        out = table.lookup(GRAPH.mode[s], GRAPH.optimal_action[s], np.full(s.size, j)).output
        assert (out == NO_COMMAND).any() and (out == j).any()
        nxt = GRAPH.next_state_by_phi[s, GRAPH.columns(out)]
        assert np.array_equal(nxt[out == NO_COMMAND], s[out == NO_COMMAND])
        assert np.array_equal(nxt[out == j], GRAPH.next_state_by_phi[s[out == j], j])
