"""Episodes of a synthetic user on the discrete point-robot task, vectorised over episodes and as a plain scalar loop.

One loop iteration (paper §VI): the user draws a, φi, φm; an optional
assistance turns φm into the applied interface action (``NO_COMMAND``, or
``graph.no_command``, when it blocks); the graph moves by the applied action,
through :meth:`~teleassist.task.graph.TaskGraph.columns` (so an out-of-range
index raises instead of moving the robot by another column). The count of
iterations until the goal, self-loops and blocked steps included, is the
paper's "total steps"; an episode that has not reached the goal after
``max_steps`` stops there with ``total_steps == max_steps``.

:func:`run_episodes` steps every unfinished episode of a batch with a few array
lookups per iteration; :func:`run_episode` is the same model written as a
straightforward per-step loop (the reference and the benchmark baseline). A
batch of one consumes the random stream exactly as the scalar loop does, so
both give the same steps for the same seed.

With ``paired=True`` every step draws the uniforms of the whole batch, the
finished episodes' rows included, so episode i's draws at step t are row i of
step t's block whatever the other episodes did. Runs of the same batch under
different assistance with the same seed then share their random numbers
episode by episode (common random numbers): the comparison between the
conditions is paired, and its variance drops.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from teleassist.synthetic.user import UserSampler

Assist = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""Vectorised assistance: (states, φm, users) → applied interface action per episode; ``NO_COMMAND`` or ``graph.no_command`` blocks."""
ScalarAssist = Callable[[int, int, int], int]
"""Scalar assistance: (state, φm, user) → applied interface action."""
LaneAssist = Callable[[np.ndarray, np.ndarray, np.ndarray, np.ndarray], np.ndarray]
"""Assistance with state per episode (an adaptive model): (states, φm, users, lanes) → applied action; ``lanes`` index the batch."""

DEFAULT_MAX_STEPS = 200
PAD = -1
"""Fill value of trace entries after an episode ended."""


@dataclass(frozen=True, eq=False)
class EpisodeTrace:
    """Per-step arrays ``[episode, step]`` (int8 except ``state``), padded with :data:`PAD` after the episode ended."""

    state: np.ndarray
    """The state before the step (int32)."""
    action: np.ndarray
    phi_i: np.ndarray
    phi_m: np.ndarray
    applied: np.ndarray
    """The interface action the robot acted on (``graph.no_command`` = blocked)."""


@dataclass(frozen=True, eq=False)
class EpisodeBatch:
    """Outcomes of a batch of episodes, one entry per episode."""

    start_state: np.ndarray
    user: np.ndarray
    total_steps: np.ndarray
    """Loop iterations until the goal, capped at ``max_steps`` (int16)."""
    reached_goal: np.ndarray
    mode_switches: np.ndarray
    """Mode switches the robot made on applied commands (int16)."""
    interventions: np.ndarray
    """Steps where the applied command differs from φm (int16)."""
    final_state: np.ndarray
    trace: EpisodeTrace | None = None

    def __len__(self) -> int:
        return int(self.start_state.shape[0])


def _empty_trace(n: int, max_steps: int) -> EpisodeTrace:
    return EpisodeTrace(
        state=np.full((n, max_steps), PAD, dtype=np.int32),
        action=np.full((n, max_steps), PAD, dtype=np.int8),
        phi_i=np.full((n, max_steps), PAD, dtype=np.int8),
        phi_m=np.full((n, max_steps), PAD, dtype=np.int8),
        applied=np.full((n, max_steps), PAD, dtype=np.int8),
    )


def _check(max_steps: int) -> None:
    if not 1 <= max_steps <= np.iinfo(np.int16).max:
        raise ValueError(f"max_steps must be in 1 … {np.iinfo(np.int16).max} (got {max_steps})")


def run_episodes(
    sampler: UserSampler,
    starts: np.ndarray,
    rng: np.random.Generator,
    *,
    users: np.ndarray | None = None,
    assist: Assist | None = None,
    max_steps: int = DEFAULT_MAX_STEPS,
    record: bool = False,
    paired: bool = False,
    lane_assist: LaneAssist | None = None,
    drift: Callable[[int], float] | None = None,
) -> EpisodeBatch:
    """Run one episode from each start state in ``starts`` (graph states), each with its user ``users[i]`` (default 0).

    ``paired``: give each episode its own row of every step's draws (see the module docstring).
    ``lane_assist`` replaces ``assist`` by one that is told which episodes it decides for.
    ``drift``: step t → the drift weight of the sampler's distortion at that step (:mod:`teleassist.synthetic.drift`).
    """
    if assist is not None and lane_assist is not None:
        raise ValueError("give assist or lane_assist, not both")
    _check(max_steps)
    graph = sampler.graph
    starts = np.asarray(starts, dtype=np.int32)
    n = starts.shape[0]
    users = np.zeros(n, dtype=np.int32) if users is None else np.asarray(users, dtype=np.int32)
    if users.shape != starts.shape:
        raise ValueError(f"users has shape {users.shape}, starts {starts.shape}")
    state = starts.copy()
    steps = np.zeros(n, dtype=np.int16)
    switches = np.zeros(n, dtype=np.int16)
    changed = np.zeros(n, dtype=np.int16)
    trace = _empty_trace(n, max_steps) if record else None
    live = np.flatnonzero(~graph.is_goal[state])
    for t in range(max_steps):
        if live.size == 0:
            break
        s, u = state[live], users[live]
        uniforms = rng.random((n, 3))[live] if paired else None
        draw = sampler.draw(s, rng, u, uniforms=uniforms) if drift is None else sampler.draw(s, rng, u, uniforms=uniforms, drift=drift(t))
        if lane_assist is not None:
            applied = np.asarray(lane_assist(s, draw.phi_m, u, live), dtype=np.int8)
        else:
            applied = draw.phi_m if assist is None else np.asarray(assist(s, draw.phi_m, u), dtype=np.int8)
        nxt = graph.next_state_by_phi[s, graph.columns(applied, labels=sampler.n_measured)]
        switches[live] += graph.mode[nxt] != graph.mode[s]
        changed[live] += applied != draw.phi_m
        steps[live] += 1
        state[live] = nxt
        if trace is not None:
            trace.state[live, t] = s
            trace.action[live, t] = draw.action
            trace.phi_i[live, t] = draw.phi_i
            trace.phi_m[live, t] = draw.phi_m
            trace.applied[live, t] = applied
        live = live[~graph.is_goal[nxt]]
    return EpisodeBatch(starts, users, steps, graph.is_goal[state].copy(), switches, changed, state, trace)


def run_episode(
    sampler: UserSampler,
    start: int,
    rng: np.random.Generator,
    *,
    user: int = 0,
    assist: ScalarAssist | None = None,
    max_steps: int = DEFAULT_MAX_STEPS,
) -> EpisodeBatch:
    """One episode as a plain per-step loop of scalar lookups; returns a batch of one with its trace."""
    _check(max_steps)
    graph = sampler.graph
    trace = _empty_trace(1, max_steps)
    state, steps, switches, changed = int(start), 0, 0, 0
    while steps < max_steps and not graph.is_goal[state]:
        action, phi_i, phi_m = sampler.draw_one(state, rng, user)
        applied = phi_m if assist is None else int(assist(state, phi_m, user))
        nxt = int(graph.next_state_by_phi[state, graph.columns(applied, labels=sampler.n_measured)])
        switches += int(graph.mode[nxt] != graph.mode[state])
        changed += int(applied != phi_m)
        for column, value in zip(
            (trace.state, trace.action, trace.phi_i, trace.phi_m, trace.applied), (state, action, phi_i, phi_m, applied)
        ):
            column[0, steps] = value
        steps += 1
        state = nxt
    one = lambda v, dtype: np.array([v], dtype=dtype)  # noqa: E731
    return EpisodeBatch(
        one(start, np.int32),
        one(user, np.int32),
        one(steps, np.int16),
        one(graph.is_goal[state], bool),
        one(switches, np.int16),
        one(changed, np.int16),
        one(state, np.int32),
        trace,
    )
