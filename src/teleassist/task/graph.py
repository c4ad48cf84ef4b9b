"""The discrete point-robot task: states (location, orientation, mode), transitions, cost-to-go and the optimal action.

A discrete state is the last waypoint reached, whether the robot already faces
the goal orientation, and the active mode. Task actions move the state along
the path (one waypoint per move, the rotation at the turn corner as one
step) or switch the mode cyclically; anything the path does not allow (wrong
axis, backwards, rotating anywhere but the turn corner, leaving the turn
corner before the rotation) is a self-loop. Interface actions act through the
true mapping f of the robot's current mode (:class:`ControlMapping`).

The optimal action is one-step greedy on the computed cost-to-go: the action
whose successor is closest to the goal, ties broken by the canonical order of
the task actions (move_p, move_n, mode_r, mode_l). Optimal switch and step
counts are read off that plan, never hard-coded.

Several trials stack into one :class:`TaskGraph` (a disjoint union with one
start state per trial), so a vectorised simulation of episodes on many trials
at once steps all of them with the same few integer-array lookups.

:class:`TaskGraph` holds what every task's graph has (the episode runner and
the simulation study use nothing else); :class:`PointRobotGraph` adds the
point robot's decoded state. Another task builds its transitions and hands
them to :func:`solve` (see :mod:`teleassist.task.arm6`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from teleassist.model.vocabulary import NO_COMMAND, POINT_ROBOT, SNP_POINT_ROBOT, ControlMapping
from teleassist.task.trial import MODES, Trial

MOVE_P, MOVE_N, MODE_R, MODE_L = (POINT_ROBOT.action_index(a) for a in ("move_p", "move_n", "mode_r", "mode_l"))
"""Indices of the point robot's task actions in :data:`POINT_ROBOT` order."""

MOVE_SIGN = {MOVE_P: 1, MOVE_N: -1}
MODE_STEP = {MODE_R: 1, MODE_L: -1}
MODE_X, MODE_Y, MODE_T = (POINT_ROBOT.mode_index(m) for m in ("x", "y", "t"))
NO_ACTION = -1
"""Optimal action (and φ) of a goal state or of a state the goal cannot be reached from."""
UNREACHABLE = np.iinfo(np.int32).max
"""Cost-to-go of a state from which the goal cannot be reached."""

_N_MODES = len(MODES)


class DiscreteState(NamedTuple):
    """A decoded state index: which trial of the graph, waypoint index, facing the goal orientation, mode index."""

    trial: int
    location: int
    oriented: bool
    mode: int


def _check_mapping(mapping: ControlMapping) -> None:
    if tuple(mapping.task.actions) != POINT_ROBOT.actions or tuple(mapping.task.modes) != POINT_ROBOT.modes:
        raise ValueError(f"mapping {mapping.interface.name}->{mapping.task.name} is not a mapping onto the point robot's actions and modes")


@dataclass(frozen=True, eq=False)
class TaskGraph:
    """One or more trials' discrete graphs as integer arrays indexed by global state.

    Arrays (all read-only, length ``n_states`` unless noted):

    - ``trial``, ``mode``: which trial a state belongs to, and its mode index;
    - ``next_state[s, a]``: successor under task action a;
    - ``next_state_by_phi[s, φ]``: successor under interface action φ through f of
      the state's mode; column ``no_command`` (= |Φ|) is the self-loop of a
      blocked or empty command;
    - ``cost_to_go``: steps of the optimal plan to the goal (:data:`UNREACHABLE` if none);
    - ``optimal_action`` / ``optimal_phi``: the greedy action and f of it
      (:data:`NO_ACTION` at the goal);
    - ``is_goal``; ``distance_to_goal``: the task's distance of the state to the goal
      (the point robot: Manhattan distance of the state's waypoint);
    - ``start_state[i]``: the start state of trial i (length ``len(trials)``).
    """

    trials: tuple[Any, ...]
    mapping: ControlMapping
    offsets: np.ndarray
    trial: np.ndarray
    mode: np.ndarray
    next_state: np.ndarray
    next_state_by_phi: np.ndarray
    cost_to_go: np.ndarray
    optimal_action: np.ndarray
    optimal_phi: np.ndarray
    is_goal: np.ndarray
    distance_to_goal: np.ndarray
    start_state: np.ndarray

    @property
    def n_states(self) -> int:
        return int(self.trial.shape[0])

    @property
    def no_command(self) -> int:
        """Column of ``next_state_by_phi`` for "no command" (filtered, zero band): |Φ|. Use :meth:`columns` to get there from indices."""
        return len(self.mapping.interface.actions)

    def columns(self, applied: np.ndarray, *, labels: int | None = None) -> np.ndarray:
        """The ``next_state_by_phi`` column of each applied index: the adapter from decision outputs and φm to the graph.

        An index of Φ is its own column; :data:`~teleassist.model.vocabulary.NO_COMMAND` (-1, assistance's
        "no command"), :attr:`no_command` itself and, when ``labels`` (the number of measured labels)
        says a model has deadband classes, a measured-only label index in |Φ| … labels-1 go to
        :attr:`no_command`. Anything else raises ValueError instead of reading another column.
        """
        applied = np.asarray(applied)
        n_phi = self.no_command
        top = max(n_phi + 1, labels or 0)
        if applied.size and (applied.min() < NO_COMMAND or applied.max() >= top):
            bad = applied[(applied < NO_COMMAND) | (applied >= top)].flat[0]
            raise ValueError(
                f"applied index {int(bad)} is neither an action of Φ (0 … {n_phi - 1}), NO_COMMAND ({NO_COMMAND}), "
                f"the no-command column ({n_phi}) nor a measured-only label (< {top})"
            )
        return np.where((applied < 0) | (applied >= n_phi), n_phi, applied)

    @property
    def is_mode_switch(self) -> np.ndarray:
        """Per task action: True for the task's mode switches (mode_r and mode_l on the point robot)."""
        task = self.mapping.task
        return np.array([a in task.mode_switches for a in task.actions], dtype=bool)

    def action_costs(self) -> np.ndarray:
        """``[s, a]``: 1 + cost-to-go of the successor (inf where the goal is unreachable); the values of a softmax policy."""
        succ = self.cost_to_go[self.next_state].astype(np.float64)
        succ[self.cost_to_go[self.next_state] == UNREACHABLE] = np.inf
        return 1.0 + succ

    def describe(self, state: int) -> object:
        """A readable form of a state for messages (its index here; a task's graph decodes it)."""
        return state

    def optimal_plan(self, trial: int = 0) -> list[int]:
        """The greedy action sequence from trial ``trial``'s start to its goal."""
        s = int(self.start_state[trial])
        plan: list[int] = []
        while not self.is_goal[s]:
            a = int(self.optimal_action[s])
            if a == NO_ACTION:
                raise ValueError(f"trial {trial} ({self.trials[trial].name!r}): the goal is unreachable from state {self.describe(s)}")
            plan.append(a)
            s = int(self.next_state[s, a])
        return plan

    def optimal_mode_switches(self, trial: int = 0) -> int:
        """Mode switches in the optimal plan of trial ``trial`` (5 for the study's 3-turn trials)."""
        flags = self.is_mode_switch
        return sum(bool(flags[a]) for a in self.optimal_plan(trial))

    def optimal_steps(self, trial: int = 0) -> int:
        """Discrete steps in the optimal plan of trial ``trial`` (10 for the study's 3-turn trials)."""
        return int(self.cost_to_go[self.start_state[trial]])


@dataclass(frozen=True, eq=False)
class PointRobotGraph(TaskGraph):
    """The point robot's graph: a :class:`TaskGraph` with each state's waypoint index (``location``) and ``oriented`` flag."""

    location: np.ndarray
    oriented: np.ndarray

    def state_index(self, trial: int, location: int, oriented: bool, mode: int | str) -> int:
        """The global index of a discrete state of trial ``trial``."""
        m = POINT_ROBOT.mode_index(mode) if isinstance(mode, str) else int(mode)
        n_locations = self.trials[trial].turns + 2
        if not (0 <= location < n_locations and 0 <= m < _N_MODES):
            raise IndexError(f"no state (location {location}, mode {mode}) in trial {trial} with {n_locations} waypoints")
        return int(self.offsets[trial]) + (location * 2 + int(oriented)) * _N_MODES + m

    def decode(self, state: int) -> DiscreteState:
        return DiscreteState(int(self.trial[state]), int(self.location[state]), bool(self.oriented[state]), int(self.mode[state]))

    def describe(self, state: int) -> object:
        return self.decode(state)


def _trial_transitions(trial: Trial) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Local arrays of one trial: location, oriented, mode, next_state[s, a], is_goal."""
    n_loc = trial.turns + 2
    goal_loc = n_loc - 1
    axes = [POINT_ROBOT.mode_index(a) for a in trial.segment_axes]
    points = trial.waypoints
    signs = [
        int(np.sign(points[i + 1][0 if axes[i] == MODE_X else 1] - points[i][0 if axes[i] == MODE_X else 1])) for i in range(n_loc - 1)
    ]
    n = n_loc * 2 * _N_MODES
    idx = np.arange(n)
    mode = idx % _N_MODES
    oriented = (idx // _N_MODES) % 2
    location = idx // (2 * _N_MODES)
    nxt = np.repeat(idx[:, None], len(POINT_ROBOT.actions), axis=1)

    def index(loc: int, ori: int, m: int) -> int:
        return (loc * 2 + ori) * _N_MODES + m

    for s in range(n):
        loc, ori, m = int(location[s]), int(oriented[s]), int(mode[s])
        for a, step in MODE_STEP.items():
            nxt[s, a] = index(loc, ori, (m + step) % _N_MODES)
        for a, sign in MOVE_SIGN.items():
            if m == MODE_T:
                if loc == trial.turn_corner and not ori and sign == trial.rotation_sign:
                    nxt[s, a] = index(loc, 1, m)
            elif loc < goal_loc and axes[loc] == m and signs[loc] == sign and (loc != trial.turn_corner or ori):
                nxt[s, a] = index(loc + 1, ori, m)
    is_goal = (location == goal_loc) & (oriented == 1)
    return location, oriented, mode, nxt, is_goal


def _cost_to_go(next_state: np.ndarray, is_goal: np.ndarray) -> np.ndarray:
    """Shortest path length to any goal state over the task actions (Bellman-Ford on unit costs)."""
    cost = np.where(is_goal, 0, UNREACHABLE).astype(np.int64)
    while True:
        best = cost[next_state].min(axis=1)
        new = np.where(is_goal, 0, np.where(best == UNREACHABLE, UNREACHABLE, best + 1))
        new = np.minimum(cost, new)
        if np.array_equal(new, cost):
            return cost.astype(np.int32)
        cost = new


def solve(mapping: ControlMapping, mode: np.ndarray, next_state: np.ndarray, is_goal: np.ndarray) -> dict[str, np.ndarray]:
    """What every task's graph derives from its transitions: cost-to-go, the greedy action and φ, and ``next_state_by_phi``."""
    cost = _cost_to_go(next_state, is_goal)
    succ = cost[next_state]
    optimal_action = np.argmin(succ, axis=1).astype(np.int8)  # argmin takes the first of ties: canonical order
    optimal_action[is_goal | (cost == UNREACHABLE)] = NO_ACTION
    optimal_phi = np.where(optimal_action == NO_ACTION, NO_ACTION, mapping.phi_of[mode, np.maximum(optimal_action, 0)]).astype(np.int8)

    n_phi = len(mapping.interface.actions)
    action_of_phi = mapping.action_of[mode]  # [s, φ] → a, or -1 where φ does nothing in that mode
    idx = np.arange(next_state.shape[0], dtype=np.int32)
    by_phi = np.empty((next_state.shape[0], n_phi + 1), dtype=np.int32)
    by_phi[:, :n_phi] = np.where(
        action_of_phi >= 0, np.take_along_axis(next_state, np.maximum(action_of_phi, 0).astype(np.intp), axis=1), idx[:, None]
    )
    by_phi[:, n_phi] = idx
    return dict(cost_to_go=cost, optimal_action=optimal_action, optimal_phi=optimal_phi, next_state_by_phi=by_phi)


def freeze(arrays: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The graph's arrays made read-only (a graph is shared by every episode that steps on it)."""
    for array in arrays.values():
        array.setflags(write=False)
    return arrays


def build_graph(trials: Trial | Sequence[Trial], mapping: ControlMapping = SNP_POINT_ROBOT) -> PointRobotGraph:
    """The discrete graph of one trial, or of several stacked into one state space."""
    _check_mapping(mapping)
    trials = (trials,) if isinstance(trials, Trial) else tuple(trials)
    if not trials:
        raise ValueError("build_graph needs at least one trial")
    parts = [_trial_transitions(t) for t in trials]
    sizes = np.array([p[0].shape[0] for p in parts])
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int32)
    trial_of = np.repeat(np.arange(len(trials), dtype=np.int32), sizes)
    location = np.concatenate([p[0] for p in parts]).astype(np.int8)
    oriented = np.concatenate([p[1] for p in parts]).astype(bool)
    mode = np.concatenate([p[2] for p in parts]).astype(np.int8)
    next_state = np.concatenate([p[3] + off for p, off in zip(parts, offsets)]).astype(np.int32)
    is_goal = np.concatenate([p[4] for p in parts])

    goals = np.array([t.goal for t in trials])
    points = [np.array(t.waypoints) for t in trials]
    here = np.concatenate([pts[p[0]] for pts, p in zip(points, parts)])
    distance = np.abs(here - goals[trial_of]).sum(axis=1)
    start_state = np.array(
        [off + (0 * 2 + 0) * _N_MODES + POINT_ROBOT.mode_index(t.start_mode) for t, off in zip(trials, offsets)], dtype=np.int32
    )
    arrays = freeze(
        dict(
            offsets=offsets,
            trial=trial_of,
            location=location,
            oriented=oriented,
            mode=mode,
            next_state=next_state,
            is_goal=is_goal,
            distance_to_goal=distance,
            start_state=start_state,
            **solve(mapping, mode, next_state, is_goal),
        )
    )
    return PointRobotGraph(trials=trials, mapping=mapping, **arrays)
