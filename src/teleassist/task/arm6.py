"""A 6-DoF assistive-arm task: reach a pose (position and orientation), then grasp, moving one axis (or one pair) at a time.

The end effector moves in velocity mode along x, y, z (metres, base frame:
x forward, y left, z up) and about roll, pitch, yaw (radians, fixed axes),
and the gripper opens and closes. An interface drives it through a mode set:

- :data:`ONE_AXIS`, task ``arm6`` (sip-and-puff): one degree per mode, 7 modes x, y, z, roll,
  pitch, yaw, gripper, cycled by hard puff (next) and hard sip (previous);
  soft puff moves +, soft sip −.
- :data:`PAIRS`, task ``arm6_pairs`` (joystick): a two-axis stick moves two degrees per
  mode in translation, rotation and gripper groups: xy, z_yaw, roll_pitch,
  gripper; Forward/Back is the mode's first degree (x, z, pitch, close/open),
  Left/Right its second (y, yaw, roll; idle in gripper); Button 1 / Button 2
  switch to the next / previous mode.
- :data:`PAIRS_CYCLE`, task ``arm6_pairs_cycle`` (head array): the same pairs on the back pad
  (Forward/Reverse) and the side pads (Left/Right), with the user switch
  as the only mode switch (next mode).

Every trial starts in mode 0 of its mode set (the arm's home mode).

The discrete state of a trial is, per pose axis, which side of the goal the
end effector is on (below, at, above: ``side`` −1, 0, +1), the gripper (open,
closed on nothing, grasped) and the mode. A motion towards the goal reaches
it in one step; a motion away from it, from the goal, leaves it (one step to
undo); a motion further away changes nothing (the workspace bounds it).
Closing at the goal pose grasps (the goal, absorbing); closing anywhere else
closes on nothing, and the gripper must open again. So a mode error costs
steps, and a motion in the wrong mode can undo an axis already done: with
six axes one at a time, mode switching dominates the plan.

The optimal action is one-step greedy on the computed cost-to-go with ties
in the canonical action order, exactly as on the point robot
(:func:`teleassist.task.graph.solve`); optimal step and switch counts are
read off the plan, never written down.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType

import msgspec
import numpy as np

from teleassist.errors import ConfigError
from teleassist.model.vocabulary import SIP_AND_PUFF, ControlMapping, InterfaceSpec, TaskSpec
from teleassist.task.graph import TaskGraph, freeze, solve

AXES: tuple[str, ...] = ("x", "y", "z", "roll", "pitch", "yaw")
"""The pose axes, in pose order."""
GRIPPER = len(AXES)
"""Degree index of the gripper (after the six pose axes); its + is "close"."""
LOWER: tuple[float, ...] = (0.20, -0.40, 0.05, -1.2, -1.2, -2.5)
UPPER: tuple[float, ...] = (0.70, 0.40, 0.60, 1.2, 1.2, 2.5)
"""Workspace (m) and wrist limits (rad) of the pose, joint-limit-like bounds the end effector never leaves."""
POSITION_TOLERANCE = 0.01
"""An axis is at its goal within this distance, metres (also the snapping tolerance of :class:`~teleassist.task.arm6_robot.ArmRobot`)."""
ANGLE_TOLERANCE = 0.05
"""An axis is at its goal within this angle, radians."""
TOLERANCES: tuple[float, ...] = (POSITION_TOLERANCE,) * 3 + (ANGLE_TOLERANCE,) * 3
DEFAULT_TIME_LIMIT_S = 120.0

OPEN, CLOSED_EMPTY, GRASPED = 0, 1, 2
"""Discrete gripper states."""
_SIDES = 3**GRIPPER  # side patterns of the six pose axes
_POSITIONS = _SIDES * 2 + 1  # (pattern, open / closed on nothing) and the one grasped position
_DIGIT_SIDE = np.array([0, 1, -1], dtype=np.int8)
"""Base-3 digit of a side pattern → side (0 at the goal, +1 above, −1 below)."""


# --- mode sets -----------------------------------------------------------------


@dataclass(frozen=True)
class ModeSet:
    """A task's modes and, per mode and motion action, the degree it moves and in which direction.

    ``motion[mode][action] = (degree, sign)``; a motion action not listed in a
    mode moves nothing there. Mode switches step the mode cyclically:
    ``mode_r`` to the next, ``mode_l`` to the previous.
    """

    task: TaskSpec
    motion: Mapping[str, Mapping[str, tuple[int, int]]]

    def __post_init__(self) -> None:
        if set(self.motion) != set(self.task.modes):
            raise ValueError(f"mode set {self.task.name!r}: motion table modes {sorted(self.motion)} != {sorted(self.task.modes)}")
        for mode, row in self.motion.items():
            for action, (degree, sign) in row.items():
                if (
                    action in self.task.mode_switches
                    or action not in self.task.actions
                    or not 0 <= degree <= GRIPPER
                    or sign not in (-1, 1)
                ):
                    raise ValueError(f"mode set {self.task.name!r}, mode {mode!r}: bad motion {action!r} → ({degree}, {sign})")

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``degree[m, a]`` (−1: no motion), ``sign[m, a]`` and ``mode_step[a]`` (+1 next, −1 previous, 0 motion) as integer arrays."""
        task = self.task
        degree = np.full((len(task.modes), len(task.actions)), -1, dtype=np.int8)
        sign = np.zeros_like(degree)
        for m, mode in enumerate(task.modes):
            for action, (d, s) in self.motion[mode].items():
                degree[m, task.action_index(action)], sign[m, task.action_index(action)] = d, s
        step = np.array([{"mode_r": 1, "mode_l": -1}.get(a, 0) if a in task.mode_switches else 0 for a in task.actions], dtype=np.int8)
        return degree, sign, step


def _one_axis() -> ModeSet:
    task = TaskSpec("arm6", actions=("move_p", "move_n", "mode_r", "mode_l"), modes=(*AXES, "gripper"), mode_switches=("mode_r", "mode_l"))
    return ModeSet(task, {mode: {"move_p": (d, 1), "move_n": (d, -1)} for d, mode in enumerate(task.modes)})


_PAIRS = {"xy": (0, 1), "z_yaw": (2, 5), "roll_pitch": (4, 3), "gripper": (GRIPPER, None)}
"""Per two-axis mode: the degree on the first stick axis (Forward/Back) and on the second (Left/Right)."""


def _pairs(name: str, switches: tuple[str, ...]) -> ModeSet:
    actions = ("move_p", "move_n", "move_p2", "move_n2", *switches)
    task = TaskSpec(name, actions=actions, modes=tuple(_PAIRS), mode_switches=switches)
    motion: dict[str, dict[str, tuple[int, int]]] = {}
    for mode, (first, second) in _PAIRS.items():
        motion[mode] = {"move_p": (first, 1), "move_n": (first, -1)}
        if second is not None:
            motion[mode] |= {"move_p2": (second, 1), "move_n2": (second, -1)}
    return ModeSet(task, motion)


ONE_AXIS = _one_axis()
PAIRS = _pairs("arm6_pairs", ("mode_r", "mode_l"))
PAIRS_CYCLE = _pairs("arm6_pairs_cycle", ("mode_r",))
MODE_SETS: Mapping[str, ModeSet] = MappingProxyType({m.task.name: m for m in (ONE_AXIS, PAIRS, PAIRS_CYCLE)})
"""Each arm task's mode set, by task name."""

DEFAULT_ROWS: Mapping[str, tuple[ModeSet, Mapping[str, str]]] = MappingProxyType(
    {
        "sip_and_puff": (ONE_AXIS, {"move_p": "Soft Puff", "move_n": "Soft Sip", "mode_r": "Hard Puff", "mode_l": "Hard Sip"}),
        "joystick": (
            PAIRS,
            {"move_p": "Forward", "move_n": "Back", "move_p2": "Left", "move_n2": "Right", "mode_r": "Button 1", "mode_l": "Button 2"},
        ),
        "head_array": (PAIRS_CYCLE, {"move_p": "Forward", "move_n": "Reverse", "move_p2": "Left", "move_n2": "Right", "mode_r": "Switch"}),
    }
)
"""The default f of each built-in interface on the arm: its mode set and the (same in every mode) row of interface actions."""


def default_mapping(interface: InterfaceSpec) -> ControlMapping:
    """The default control mapping of a built-in interface (its plugin's ``spec``) onto its arm mode set."""
    if interface.name not in DEFAULT_ROWS:
        raise ConfigError(f"no default arm mapping for interface {interface.name!r}; built in: {', '.join(DEFAULT_ROWS)}")
    modes, row = DEFAULT_ROWS[interface.name]
    return ControlMapping(interface, modes.task, {mode: row for mode in modes.task.modes})


SNP_ARM6 = default_mapping(SIP_AND_PUFF)
"""Sip-and-puff on the arm, one degree per mode."""


def mode_set(mapping: ControlMapping) -> ModeSet:
    """The arm mode set a mapping drives; ValueError for a mapping onto another task."""
    found = MODE_SETS.get(mapping.task.name)
    if found is None or found.task != mapping.task:
        raise ValueError(f"mapping {mapping.interface.name}->{mapping.task.name} is not onto an arm task ({', '.join(MODE_SETS)})")
    return found


# --- trials --------------------------------------------------------------------

Pose6 = tuple[float, float, float, float, float, float]


class ArmTrial(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """One reach-and-grasp run: start and goal poses (x, y, z in m; roll, pitch, yaw in rad) and a time limit."""

    start: Pose6
    goal: Pose6
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    name: str = ""

    def __post_init__(self) -> None:
        where = f"arm trial {self.name!r}" if self.name else "arm trial"
        for what, pose in (("start", self.start), ("goal", self.goal)):
            for axis, v, lo, hi in zip(AXES, pose, LOWER, UPPER):
                if not (math.isfinite(v) and lo <= v <= hi):
                    raise ConfigError(f"{where}: {what} {axis} = {v!r} is outside the bounds [{lo}, {hi}]")
        if not (math.isfinite(self.time_limit_s) and self.time_limit_s > 0):
            raise ConfigError(f"{where}: time_limit_s must be > 0 (got {self.time_limit_s})")

    @property
    def sides(self) -> tuple[int, ...]:
        """Per pose axis, the side of the goal the start is on: −1 below, 0 at (within tolerance), +1 above."""
        return tuple(side(s, g, tol) for s, g, tol in zip(self.start, self.goal, TOLERANCES))

    @property
    def moving(self) -> tuple[str, ...]:
        """The axes that must move."""
        return tuple(a for a, s in zip(AXES, self.sides) if s)

    def to_json(self) -> str:
        return msgspec.json.encode(self).decode()


def side(value: float, goal: float, tolerance: float) -> int:
    """−1 below the goal, 0 within ``tolerance`` of it, +1 above."""
    return 0 if abs(value - goal) <= tolerance else (1 if value > goal else -1)


_MIN_MOVE = (0.08, 0.08, 0.08, 0.4, 0.4, 0.4)
_MAX_MOVE = (0.30, 0.30, 0.30, 1.0, 1.0, 1.5)
"""How far a moving axis's goal lies from its start (m, rad): far enough to need a deliberate motion."""


def make_arm_trial(
    rng: np.random.Generator, axes: Sequence[str], *, name: str = "", time_limit_s: float = DEFAULT_TIME_LIMIT_S
) -> ArmTrial:
    """A trial whose goal differs from its start on exactly ``axes``; the start is uniform in the bounds, each move in range and in bounds."""
    unknown = [a for a in axes if a not in AXES]
    if unknown or len(set(axes)) != len(axes):
        raise ConfigError(f"arm trial axes must be distinct names of {', '.join(AXES)} (got {list(axes)})")
    start = [float(rng.uniform(lo, hi)) for lo, hi in zip(LOWER, UPPER)]
    goal = list(start)
    for a in axes:
        i = AXES.index(a)
        directions = [d for d in (1, -1) if LOWER[i] <= start[i] + d * _MIN_MOVE[i] <= UPPER[i]]
        d = directions[int(rng.integers(len(directions)))]
        room = (UPPER[i] - start[i]) if d > 0 else (start[i] - LOWER[i])
        goal[i] = start[i] + d * float(rng.uniform(_MIN_MOVE[i], min(_MAX_MOVE[i], room)))
    return ArmTrial(start=tuple(start), goal=tuple(goal), name=name, time_limit_s=time_limit_s)  # type: ignore[arg-type]


def sample_arm_trials(n: int, moving_axes: int, *, seed: int | np.random.Generator = 0) -> list[ArmTrial]:
    """``n`` seeded trials in which ``moving_axes`` of the six axes must move (which ones, and which way, drawn uniformly)."""
    if not 0 <= moving_axes <= len(AXES):
        raise ConfigError(f"moving_axes must be in 0 … {len(AXES)} (got {moving_axes})")
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    return [draw_arm_trial(rng, moving_axes, i) for i in range(n)]


def draw_arm_trial(rng: np.random.Generator, moving_axes: int, index: int, *, time_limit_s: float = DEFAULT_TIME_LIMIT_S) -> ArmTrial:
    """Trial ``index`` of a seeded schedule: which ``moving_axes`` of the six axes move drawn uniformly, named ``arm6-k<k>-<index>-<axes>``."""
    axes = [AXES[a] for a in sorted(rng.choice(len(AXES), size=moving_axes, replace=False).tolist())]
    return make_arm_trial(rng, axes, name=f"arm6-k{moving_axes}-{index:03d}-{'+'.join(axes) or 'grasp'}", time_limit_s=time_limit_s)


def arm_trial_grid(levels: Sequence[int], per_level: int, *, seed: int = 0) -> list[ArmTrial]:
    """``per_level`` trials for each number of moving axes in ``levels``, each level from its own seeded stream."""
    return [t for k in levels for t in sample_arm_trials(per_level, k, seed=np.random.default_rng([seed, k]))]


# --- the discrete graph ------------------------------------------------------------


def _positions() -> tuple[np.ndarray, np.ndarray]:
    """Every discrete position: sides (P, 6) and gripper (P,), in local order (pattern-major, then open / closed; grasped last)."""
    codes = np.arange(_SIDES)
    digits = (codes[:, None] // 3 ** np.arange(GRIPPER)) % 3
    sides = np.repeat(_DIGIT_SIDE[digits], 2, axis=0)
    grip = np.tile(np.array([OPEN, CLOSED_EMPTY], dtype=np.int8), _SIDES)
    return np.vstack([sides, np.zeros((1, GRIPPER), np.int8)]), np.append(grip, np.int8(GRASPED))


def _position_index(sides: np.ndarray, grip: np.ndarray) -> np.ndarray:
    digit = np.where(sides == 0, 0, np.where(sides > 0, 1, 2)).astype(np.int64)
    code = (digit * 3 ** np.arange(GRIPPER)).sum(axis=-1)
    return np.where(grip == GRASPED, _POSITIONS - 1, code * 2 + grip)


def _block(modes: ModeSet) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """One trial's local arrays (the same for every trial: only the start differs): sides, gripper, mode, next_state, is_goal."""
    degree, sign, step = modes.arrays()
    n_modes, n_actions = degree.shape
    sides, grip = _positions()
    n = _POSITIONS * n_modes
    pos, mode = np.divmod(np.arange(n), n_modes)
    nxt = np.repeat(np.arange(n)[:, None], n_actions, axis=1)
    for a in range(n_actions):
        if step[a]:
            nxt[:, a] = pos * n_modes + (mode + step[a]) % n_modes
            continue
        d, s = degree[mode, a].astype(np.intp), sign[mode, a]
        new_sides, new_grip = sides[pos].copy(), grip[pos].copy()
        rows = np.flatnonzero((d >= 0) & (d < GRIPPER) & (grip[pos] != GRASPED))
        here = new_sides[rows, d[rows]]
        new_sides[rows, d[rows]] = np.where(here == 0, s[rows], np.where(here == -s[rows], 0, here))
        closing = np.flatnonzero((d == GRIPPER) & (s > 0) & (grip[pos] == OPEN))
        new_grip[closing] = np.where(np.all(sides[pos[closing]] == 0, axis=1), GRASPED, CLOSED_EMPTY)
        opening = np.flatnonzero((d == GRIPPER) & (s < 0) & (grip[pos] == CLOSED_EMPTY))
        new_grip[opening] = OPEN
        nxt[:, a] = _position_index(new_sides, new_grip) * n_modes + mode
    return sides[pos], grip[pos], mode, nxt, grip[pos] == GRASPED


@dataclass(frozen=True, eq=False)
class ArmGraph(TaskGraph):
    """The arm's graph: a :class:`TaskGraph` with each state's ``sides`` (n_states, 6) and ``gripper`` (OPEN, CLOSED_EMPTY, GRASPED)."""

    sides: np.ndarray
    gripper: np.ndarray

    @property
    def modes(self) -> ModeSet:
        return mode_set(self.mapping)

    def state_index(self, trial: int, sides: Sequence[int], gripper: int, mode: int | str) -> int:
        """The global index of a discrete state of trial ``trial`` (``sides`` ignored once grasped)."""
        m = self.mapping.task.mode_index(mode) if isinstance(mode, str) else int(mode)
        n_modes = len(self.mapping.task.modes)
        if (
            len(sides) != GRIPPER
            or any(v not in (-1, 0, 1) for v in sides)
            or gripper not in (OPEN, CLOSED_EMPTY, GRASPED)
            or not 0 <= m < n_modes
        ):
            raise IndexError(f"no arm state (sides {list(sides)}, gripper {gripper}, mode {mode})")
        pos = int(_position_index(np.asarray(sides), np.asarray(gripper)))
        return int(self.offsets[trial]) + pos * n_modes + m

    def describe(self, state: int) -> object:
        return (
            int(self.trial[state]),
            tuple(int(v) for v in self.sides[state]),
            int(self.gripper[state]),
            self.mapping.task.modes[self.mode[state]],
        )


def build_arm_graph(trials: ArmTrial | Sequence[ArmTrial], mapping: ControlMapping = SNP_ARM6) -> ArmGraph:
    """The discrete graph of one arm trial, or of several stacked into one state space (a disjoint union, as on the point robot)."""
    modes = mode_set(mapping)
    trials = (trials,) if isinstance(trials, ArmTrial) else tuple(trials)
    if not trials:
        raise ValueError("build_arm_graph needs at least one trial")
    sides, grip, mode, nxt, goal = _block(modes)
    size, k = nxt.shape[0], len(trials)
    offsets = (np.arange(k) * size).astype(np.int32)
    mode8 = np.tile(mode, k).astype(np.int8)
    next_state = (np.tile(nxt, (k, 1)) + np.repeat(offsets, size)[:, None]).astype(np.int32)
    is_goal = np.tile(goal, k)
    local_sides, local_grip = np.tile(sides, (k, 1)), np.tile(grip, k)
    distance = ((local_sides != 0).sum(axis=1) + np.select([local_grip == GRASPED, local_grip == OPEN], [0, 1], 2)).astype(np.float64)
    n_modes = len(mapping.task.modes)
    start = [int(off) + int(_position_index(np.array(t.sides), np.array(OPEN))) * n_modes for t, off in zip(trials, offsets)]
    arrays = freeze(
        dict(
            offsets=offsets,
            trial=np.repeat(np.arange(k, dtype=np.int32), size),
            mode=mode8,
            next_state=next_state,
            is_goal=is_goal,
            distance_to_goal=distance,
            start_state=np.array(start, dtype=np.int32),
            sides=local_sides.astype(np.int8),
            gripper=local_grip.astype(np.int8),
            **solve(mapping, mode8, next_state, is_goal),
        )
    )
    return ArmGraph(trials=trials, mapping=mapping, **arrays)
