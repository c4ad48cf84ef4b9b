"""Continuous dynamics of the point robot on one trial's path (domain notes §5).

The robot has a pose (x, y, θ) and one active mode (x, y or t). Each physics
step applies the interface action currently held: f of the current mode turns
it into a task action (:class:`~teleassist.model.vocabulary.ControlMapping`).

- A motion action moves at constant speed (3.9 u/s, 1.56 rad/s by default)
  for as long as it is held. The commanded twist is then constrained to the
  path: components outside the segment's axis, and backward components, are
  zeroed; rotation is only possible at the marked turn corner, towards the goal
  orientation, and the path beyond that corner opens only once the robot faces
  the goal orientation.
- Within 0.1 per axis of the next waypoint the robot snaps onto it; within
  0.1 rad of the goal orientation it snaps to that heading.
- A mode-switch action switches the mode cyclically, once per blow or press:
  the event that switched is locked out until *its own* end arrives (another
  event's input or end in between changes nothing), so a held hard puff
  switches once and its ramp down through the soft band moves nothing. An
  input with event id 0 comes from a producer that does not number its
  events; for it, a no-input ends the event.

The state is an immutable value and :meth:`PointRobot.step` a pure function,
so the live simulator service and tests drive the same code.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from teleassist.model.vocabulary import NO_COMMAND, POINT_ROBOT, SNP_POINT_ROBOT, ControlMapping
from teleassist.schemas import RobotState
from teleassist.task.graph import MODE_STEP, MODE_T, MODE_X, MOVE_SIGN, PointRobotGraph, build_graph
from teleassist.task.metrics import TrialOutcome, trial_outcome
from teleassist.task.trial import Trial

MAX_COST = 1e9
"""Action costs in :class:`~teleassist.schemas.RobotState` are capped here (the goal is unreachable after such an action)."""
NO_INPUT = NO_COMMAND
"""The held interface action when nothing is held (zero band, deadband, between blows): the shared "no command" index."""
UNLOCKED = -1
UNNUMBERED = 0
"""The event id of a producer that does not number its events."""
_LOCK_MEMORY = 64
"""Locked event ids remembered at once (the oldest is forgotten first)."""


@dataclass(frozen=True, slots=True)
class DynamicsParams:
    """Speeds, physics step and snapping tolerances."""

    linear_speed: float = 3.9
    """Translation speed while a motion command is held, world units/s."""
    angular_speed: float = 1.56
    """Rotation speed while a motion command is held, rad/s."""
    dt: float = 0.01
    """Physics step, seconds."""
    position_tolerance: float = 0.1
    """Snap onto a waypoint within this distance per axis, world units."""
    orientation_tolerance: float = 0.1
    """Snap to the goal orientation within this angle, radians."""

    def __post_init__(self) -> None:
        for name in ("linear_speed", "angular_speed", "dt", "position_tolerance", "orientation_tolerance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"dynamics parameter {name} must be a finite number > 0 (got {value!r})")


@dataclass(frozen=True, slots=True)
class RobotInput:
    """The interface action held during one physics step."""

    phi: int = NO_INPUT
    """Index into the interface's Φ, or :data:`NO_INPUT`."""
    event_id: int = 0
    """The blow or press this input belongs to (every sample of one blow shares it)."""
    end: bool = False
    """True on the input that ends a blow or press (releases the mode-switch lock)."""
    speed: float = 1.0
    """Fraction of full speed for a motion action, in [0, 1] (proportional paradigms)."""


@dataclass(frozen=True, slots=True)
class PointRobotState:
    """The robot's continuous and discrete state during a trial."""

    x: float
    y: float
    theta: float
    mode: int
    """Index into the task's modes (x, y, t)."""
    location: int
    """Index of the last waypoint reached (p<location>)."""
    oriented: bool
    """True once the robot faces the goal orientation."""
    vx: float = 0.0
    vy: float = 0.0
    omega: float = 0.0
    elapsed_s: float = 0.0
    locked_event: int = UNLOCKED
    """Event id of the blow that made the last mode switch, while it lasts; its input is ignored."""
    mode_switches: int = 0
    steps: int = 0
    """Discrete transitions made so far (mode switches, waypoints reached, the rotation)."""
    locked_events: tuple[int, ...] = ()
    """Every event id that switched and has not ended yet, oldest first; their input is ignored."""

    @property
    def moving(self) -> bool:
        return self.vx != 0.0 or self.vy != 0.0 or self.omega != 0.0


def _locks(state: PointRobotState) -> tuple[int, ...]:
    """The locked event ids (a state built with only ``locked_event`` counts that one)."""
    if state.locked_event != UNLOCKED and state.locked_event not in state.locked_events:
        return (*state.locked_events, state.locked_event)
    return state.locked_events


def _with_locks(state: PointRobotState, locked: tuple[int, ...]) -> PointRobotState:
    return replace(state, locked_events=locked, locked_event=locked[-1] if locked else UNLOCKED)


class PointRobot:
    """The point robot on one trial: ``reset`` gives the start state, ``step`` advances it by one physics step."""

    def __init__(self, trial: Trial, *, mapping: ControlMapping = SNP_POINT_ROBOT, params: DynamicsParams | None = None) -> None:
        self.trial = trial
        self.mapping = mapping
        self.params = params or DynamicsParams()
        self.graph: PointRobotGraph = build_graph(trial, mapping)
        self.waypoints = trial.waypoints
        self._axes = [POINT_ROBOT.mode_index(a) for a in trial.segment_axes]
        self._goal_location = len(self.waypoints) - 1
        costs = np.minimum(self.graph.action_costs(), MAX_COST)
        self._costs = [[float(c) for c in row] for row in costs]

    def reset(self) -> PointRobotState:
        x, y = self.trial.start
        return PointRobotState(
            x=x, y=y, theta=self.trial.start_orientation, mode=POINT_ROBOT.mode_index(self.trial.start_mode), location=0, oriented=False
        )

    def step(self, state: PointRobotState, command: RobotInput = RobotInput(), dt: float | None = None) -> PointRobotState:
        """Advance one physics step of ``dt`` seconds (default ``params.dt``) with ``command`` held."""
        dt = self.params.dt if dt is None else dt
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"physics step dt must be a finite number > 0 (got {dt!r})")
        still = replace(state, vx=0.0, vy=0.0, omega=0.0, elapsed_s=state.elapsed_s + dt)
        locked = _locks(state)
        if command.end or (command.phi == NO_INPUT and command.event_id == UNNUMBERED):
            if command.event_id in locked:
                return _with_locks(still, tuple(e for e in locked if e != command.event_id))
            return still
        if command.phi == NO_INPUT or command.event_id in locked:
            return still
        if not 0 <= command.phi < len(self.mapping.interface.actions):
            raise ValueError(
                f"interface action index {command.phi} is not in {self.mapping.interface.name}'s Φ (0 … {len(self.mapping.interface.actions) - 1})"
            )
        action = int(self.mapping.action_of[state.mode, command.phi])
        if action in MODE_STEP:
            mode = (state.mode + MODE_STEP[action]) % len(POINT_ROBOT.modes)
            switched = replace(still, mode=mode, mode_switches=state.mode_switches + 1, steps=state.steps + 1)
            return _with_locks(switched, (*locked, command.event_id)[-_LOCK_MEMORY:])
        if action in MOVE_SIGN:
            if not (math.isfinite(command.speed) and 0.0 <= command.speed <= 1.0):
                raise ValueError(f"motion speed must be in [0, 1] (got {command.speed!r})")
            return self._move(still, MOVE_SIGN[action], dt, command.speed) if command.speed > 0.0 else still
        return still

    def _move(self, state: PointRobotState, sign: int, dt: float, speed: float = 1.0) -> PointRobotState:
        """Motion along the active mode at ``speed`` × full speed, constrained to what the path allows here."""
        p, k = self.params, state.location
        if state.mode == MODE_T:
            if k != self.trial.turn_corner or state.oriented or sign != self.trial.rotation_sign:
                return state
            goal = self.trial.goal_orientation
            omega = sign * p.angular_speed * speed
            theta = state.theta + omega * dt
            if sign * (goal - theta) <= p.orientation_tolerance:
                return replace(state, theta=goal, oriented=True, omega=omega, steps=state.steps + 1)
            return replace(state, theta=theta, omega=omega)
        if k >= self._goal_location or (k == self.trial.turn_corner and not state.oriented) or self._axes[k] != state.mode:
            return state
        axis = 0 if state.mode == MODE_X else 1
        here, target = (state.x, state.y)[axis], self.waypoints[k + 1][axis]
        if int(math.copysign(1, target - here)) != sign:
            return state
        v = sign * p.linear_speed * speed
        moved = here + v * dt
        velocity = (v, 0.0) if axis == 0 else (0.0, v)
        if sign * (target - moved) <= p.position_tolerance:
            x, y = self.waypoints[k + 1]
            return replace(state, x=x, y=y, vx=velocity[0], vy=velocity[1], location=k + 1, steps=state.steps + 1)
        x, y = (moved, state.y) if axis == 0 else (state.x, moved)
        return replace(state, x=x, y=y, vx=velocity[0], vy=velocity[1])

    # --- views of a state ----------------------------------------------------

    def discrete_state(self, state: PointRobotState) -> int:
        """The state's index in :attr:`graph`."""
        return self.graph.state_index(0, state.location, state.oriented, state.mode)

    def optimal_action(self, state: PointRobotState) -> int:
        """The greedy task action here (:data:`~teleassist.task.graph.NO_ACTION` at the goal)."""
        return int(self.graph.optimal_action[self.discrete_state(state)])

    def at_goal(self, state: PointRobotState) -> bool:
        return bool(self.graph.is_goal[self.discrete_state(state)])

    def time_to_next(self, state: PointRobotState) -> float:
        """Seconds at full speed until the motion the path allows in the current mode reaches the next waypoint or the goal heading (0: none allowed)."""
        p, k = self.params, state.location
        if state.mode == MODE_T:
            if k == self.trial.turn_corner and not state.oriented:
                return abs(self.trial.goal_orientation - state.theta) / p.angular_speed
            return 0.0
        if k >= self._goal_location or (k == self.trial.turn_corner and not state.oriented) or self._axes[k] != state.mode:
            return 0.0
        axis = 0 if state.mode == MODE_X else 1
        return abs(self.waypoints[k + 1][axis] - (state.x, state.y)[axis]) / p.linear_speed

    def timed_out(self, state: PointRobotState) -> bool:
        return state.elapsed_s > self.trial.time_limit_s

    def outcome(self, state: PointRobotState) -> TrialOutcome:
        return trial_outcome(self.trial, x=state.x, y=state.y, time_s=state.elapsed_s, mode_switches=state.mode_switches, steps=state.steps)

    def probe(self, asked: RobotState) -> RobotState | None:
        """The state message of ``asked``'s discrete state (location, orientation, mode) in this trial, for an optimal-action query; None when unreadable."""
        try:
            location = int(asked.location.removeprefix("p"))
            oriented = abs(asked.orientation - self.trial.goal_orientation) <= self.params.orientation_tolerance
            mode = POINT_ROBOT.mode_index(asked.mode)
            probe = PointRobotState(x=asked.x, y=asked.y, theta=asked.theta, mode=mode, location=location, oriented=oriented)
            return self.message(probe, asked.trial_id)
        except (ValueError, IndexError):
            return None

    def message(self, state: PointRobotState, trial_id: str = "") -> RobotState:
        """The state as the bus message the simulator service publishes (header fields left to the bus runtime).

        It carries what the inference needs, so no service has to ask: a* and
        the action costs of the discrete state.
        """
        s = self.discrete_state(state)
        a = int(self.graph.optimal_action[s])
        return RobotState(
            trial_id=trial_id,
            x=state.x,
            y=state.y,
            theta=state.theta,
            vx=state.vx,
            vy=state.vy,
            omega=state.omega,
            mode=POINT_ROBOT.modes[state.mode],
            location=f"p{state.location}",
            orientation=self.trial.goal_orientation if state.oriented else self.trial.start_orientation,
            moving=state.moving,
            elapsed_s=state.elapsed_s,
            optimal_action="" if a < 0 else POINT_ROBOT.actions[a],
            action_costs=self._costs[s],
            time_to_next_s=self.time_to_next(state),
        )
