"""Trials of the point-robot task: an axis-aligned staircase path, a turn corner and a goal pose.

A :class:`Trial` is the whole configuration of one run (it is a Struct, so it
travels as JSON in :class:`~teleassist.schemas.TrialEvent` ``config`` and the
lake describes itself). The path is not stored but derived: N turns give N+2
waypoints p0 … pN+1 from the start to the goal, the segments alternate between
the x and y axes beginning with ``start_direction``, and the x (y) extent is
split evenly among the x (y) segments, which reproduces the 2020 study's
7.5 / 5 unit segments for N = 3 (domain notes §5).

The generator covers the factors the 2020 simulation study varied besides
noise and assistance: start corner, start direction, start mode (never the
first segment's mode, so the plan always starts with one switch), goal
orientation (±π/2), the number of turns and the turn corner.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable, Sequence
from typing import Literal

import msgspec
import numpy as np

from teleassist.errors import ConfigError

Axis = Literal["x", "y"]
Point = tuple[float, float]

WORLD_SIZE: Point = (30.0, 20.0)
"""Width and height of the study's world, world units."""

CORNERS: dict[str, Point] = {
    "bottom_right": (22.5, 5.0),
    "top_left": (7.5, 15.0),
    "bottom_left": (7.5, 5.0),
    "top_right": (22.5, 15.0),
}
"""Start corners of the study's 15 × 10 path rectangle; the goal is the diagonally opposite corner."""

OPPOSITE = {"bottom_right": "top_left", "top_left": "bottom_right", "bottom_left": "top_right", "top_right": "bottom_left"}

GOAL_ORIENTATIONS: tuple[float, float] = (math.pi / 2, -math.pi / 2)
"""The study's goal headings: a quarter turn counter-clockwise or clockwise from 0."""

DEFAULT_TIME_LIMIT_S = 50.0
MODES: tuple[str, ...] = ("x", "y", "t")
GENERATED = "generated"
"""The name a schedule gives trials drawn by :func:`sample_trials` (beside installed trial sets)."""


class TrialError(ConfigError):
    """A trial configuration that does not describe a drivable path; the message says which field."""


class Trial(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """One run of the point-robot task: path, turn corner, goal pose, start mode and time limit."""

    start: Point
    """Start position (x, y), world units."""
    goal: Point
    """Goal position (x, y), world units."""
    turns: int
    """Number of corners N on the path (N + 1 segments, N + 2 waypoints)."""
    start_direction: Axis
    """Axis of the first segment."""
    start_mode: str
    """Mode active at the start: x, y or t, never the first segment's axis."""
    turn_corner: int
    """Index k of the waypoint p<k> (1 … N) where the robot must rotate to the goal orientation."""
    goal_orientation: float
    """Goal heading, radians."""
    start_orientation: float = 0.0
    """Start heading, radians."""
    time_limit_s: float = DEFAULT_TIME_LIMIT_S
    """Trial time limit, seconds."""
    name: str = ""
    """A label for logs, e.g. ``argallab-2020/13``."""

    def __post_init__(self) -> None:
        where = f"trial {self.name!r}" if self.name else "trial"
        if not all(math.isfinite(v) for v in (*self.start, *self.goal, self.goal_orientation, self.start_orientation, self.time_limit_s)):
            raise TrialError(f"{where}: positions, orientations and time limit must be finite")
        if self.turns < 1:
            raise TrialError(f"{where}: turns must be >= 1 (got {self.turns})")
        if self.start_direction not in ("x", "y"):
            raise TrialError(f"{where}: start_direction must be 'x' or 'y' (got {self.start_direction!r})")
        if self.start_mode not in MODES:
            raise TrialError(f"{where}: start_mode must be one of {', '.join(MODES)} (got {self.start_mode!r})")
        if self.start_mode == self.start_direction:
            raise TrialError(f"{where}: start_mode {self.start_mode!r} is the first segment's mode; the task starts in another mode")
        if self.start[0] == self.goal[0] or self.start[1] == self.goal[1]:
            raise TrialError(f"{where}: start {self.start} and goal {self.goal} must differ in both x and y")
        if not 1 <= self.turn_corner <= self.turns:
            raise TrialError(f"{where}: turn_corner must be a corner 1 … {self.turns} (got {self.turn_corner})")
        if abs(self.goal_orientation - self.start_orientation) < 1e-9:
            raise TrialError(f"{where}: goal_orientation equals start_orientation; the turn corner needs a rotation")
        if not self.time_limit_s > 0:
            raise TrialError(f"{where}: time_limit_s must be > 0 (got {self.time_limit_s})")

    @property
    def segment_axes(self) -> tuple[Axis, ...]:
        """Axis of each of the N + 1 segments, alternating from ``start_direction``."""
        other: Axis = "y" if self.start_direction == "x" else "x"
        return tuple(self.start_direction if i % 2 == 0 else other for i in range(self.turns + 1))

    @property
    def waypoints(self) -> tuple[Point, ...]:
        """p0 … pN+1: the start, the N corners and the goal."""
        axes = self.segment_axes
        n_x, n_y = axes.count("x"), axes.count("y")
        dx = (self.goal[0] - self.start[0]) / n_x
        dy = (self.goal[1] - self.start[1]) / n_y
        x, y = self.start
        points = [(float(x), float(y))]
        for i, axis in enumerate(axes):
            if i == len(axes) - 1:  # land exactly on the goal, not on an accumulated sum
                x, y = self.goal
            elif axis == "x":
                x += dx
            else:
                y += dy
            points.append((float(x), float(y)))
        return tuple(points)

    @property
    def rotation_sign(self) -> int:
        """+1 when the turn is counter-clockwise (towards +θ), −1 when clockwise."""
        return 1 if self.goal_orientation > self.start_orientation else -1

    def to_json(self) -> str:
        """The configuration as JSON, for :attr:`teleassist.schemas.TrialEvent.config`."""
        return msgspec.json.encode(self).decode()


def trial_name(corner: str, turns: int, direction: Axis, start_mode: str, turn_corner: int, goal_orientation: float) -> str:
    """A readable, unique label of one combination of the generator's factors."""
    turn = "ccw" if goal_orientation > 0 else "cw"
    return f"N{turns}-{corner}-first_{direction}-mode_{start_mode}-turn_p{turn_corner}-{turn}"


def make_trial(
    *,
    turns: int,
    corner: str = "bottom_right",
    direction: Axis = "x",
    start_mode: str = "t",
    turn_corner: int = 1,
    goal_orientation: float = math.pi / 2,
    time_limit_s: float = DEFAULT_TIME_LIMIT_S,
) -> Trial:
    """A trial from the study's rectangle: start at ``corner``, goal at the opposite corner."""
    if corner not in CORNERS:
        raise TrialError(f"unknown start corner {corner!r}; expected one of {', '.join(CORNERS)}")
    return Trial(
        start=CORNERS[corner],
        goal=CORNERS[OPPOSITE[corner]],
        turns=turns,
        start_direction=direction,
        start_mode=start_mode,
        turn_corner=turn_corner,
        goal_orientation=goal_orientation,
        time_limit_s=time_limit_s,
        name=trial_name(corner, turns, direction, start_mode, turn_corner, goal_orientation),
    )


def trial_grid(
    turns: Iterable[int] = (1, 2, 3),
    *,
    corners: Sequence[str] = tuple(CORNERS),
    directions: Sequence[Axis] = ("x", "y"),
    goal_orientations: Sequence[float] = GOAL_ORIENTATIONS,
    time_limit_s: float = DEFAULT_TIME_LIMIT_S,
) -> list[Trial]:
    """Every combination of the factors: corner × direction × start mode (the two valid ones) × turn corner × goal orientation.

    The order is deterministic (turns, corner, direction, start mode, turn
    corner, goal orientation), so an index into the grid names a trial.
    """
    grid = []
    for n, corner, direction in itertools.product(turns, corners, directions):
        for start_mode in (m for m in MODES if m != direction):
            for k, goal in itertools.product(range(1, n + 1), goal_orientations):
                grid.append(
                    make_trial(
                        turns=n,
                        corner=corner,
                        direction=direction,
                        start_mode=start_mode,
                        turn_corner=k,
                        goal_orientation=goal,
                        time_limit_s=time_limit_s,
                    )
                )
    return grid


def sample_trials(
    rng: np.random.Generator | int,
    n: int,
    turns: Sequence[int] = (1, 2, 3),
    *,
    corners: Sequence[str] = tuple(CORNERS),
    directions: Sequence[Axis] = ("x", "y"),
    goal_orientations: Sequence[float] = GOAL_ORIENTATIONS,
    time_limit_s: float = DEFAULT_TIME_LIMIT_S,
) -> list[Trial]:
    """``n`` trials with every factor drawn independently and uniformly; the turn corner is uniform on 1 … N.

    Seeded (an int seed or a Generator), so the same call gives the same trials.
    """
    rng = np.random.default_rng(rng)
    trials = []
    for _ in range(n):
        n_turns = int(turns[rng.integers(len(turns))])
        direction = directions[rng.integers(len(directions))]
        modes = [m for m in MODES if m != direction]
        trials.append(
            make_trial(
                turns=n_turns,
                corner=corners[rng.integers(len(corners))],
                direction=direction,
                start_mode=modes[rng.integers(len(modes))],
                turn_corner=int(rng.integers(1, n_turns + 1)),
                goal_orientation=float(goal_orientations[rng.integers(len(goal_orientations))]),
                time_limit_s=time_limit_s,
            )
        )
    return trials
