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
so the live simulator service and tests drive the same code. What the point
robot and the arm (:mod:`teleassist.task.arm6_robot`) share, this input rule
and the graph's advice in the state message, is :class:`GraphRobot`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from typing import Any, Generic, Protocol, TypeVar

import numpy as np

from teleassist.model.vocabulary import NO_COMMAND, POINT_ROBOT, SNP_POINT_ROBOT, ControlMapping
from teleassist.schemas import RobotState
from teleassist.task.graph import MODE_STEP, MODE_T, MODE_X, MOVE_SIGN, PointRobotGraph, TaskGraph, build_graph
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


def check_positive(params: Any, what: str) -> None:
    """Every field of the dataclass ``params`` (speeds, steps, tolerances) must be a finite number > 0; ValueError names the first that is not."""
    for f in fields(params):
        value = getattr(params, f.name)
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{what} parameter {f.name} must be a finite number > 0 (got {value!r})")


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
        check_positive(self, "dynamics")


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


class SwitchingState(Protocol):
    """What the shared input rule reads of a robot's state (a frozen dataclass it changes with ``replace``)."""

    @property
    def mode(self) -> int: ...
    @property
    def locked_event(self) -> int: ...
    @property
    def locked_events(self) -> tuple[int, ...]: ...
    @property
    def mode_switches(self) -> int: ...
    @property
    def steps(self) -> int: ...
    @property
    def elapsed_s(self) -> float: ...
    @property
    def moving(self) -> bool: ...


S = TypeVar("S", bound=SwitchingState)


def _locks(state: SwitchingState) -> tuple[int, ...]:
    """The locked event ids (a state built with only ``locked_event`` counts that one)."""
    if state.locked_event != UNLOCKED and state.locked_event not in state.locked_events:
        return (*state.locked_events, state.locked_event)
    return state.locked_events


def _with_locks(state: S, locked: tuple[int, ...]) -> S:
    return replace(state, locked_events=locked, locked_event=locked[-1] if locked else UNLOCKED)  # type: ignore[type-var]


class GraphRobot(Generic[S]):
    """A continuous robot on one trial of a discrete task graph: the held-input rule and the state message's advice.

    Subclasses give the start state, the physics step and the views of a
    state (:meth:`discrete_state`, :meth:`time_to_next`, the message's planar
    part, the state a probe asks about); the rule of the module docstring
    (one mode switch per blow or press) and a*, the action costs and the time
    to the next step in :class:`~teleassist.schemas.RobotState` are the same
    for every task.
    """

    def __init__(self, trial: Any, mapping: ControlMapping, graph: TaskGraph) -> None:
        self.trial, self.mapping, self.graph = trial, mapping, graph
        costs = np.minimum(graph.action_costs(), MAX_COST)
        self._costs = [[float(c) for c in row] for row in costs]

    # --- the input rule ------------------------------------------------------

    def _held_action(self, state: S, still: S, command: RobotInput) -> tuple[S, int | None]:
        """``still`` (with an event unlocked at its end) and the task action ``command`` asks for in ``state``'s mode.

        None: the rule consumes the input (an end, no input, or an event that
        switched and has not ended); −1: f maps it to nothing in this mode.
        """
        locked = _locks(state)
        if command.end or (command.phi == NO_INPUT and command.event_id == UNNUMBERED):
            if command.event_id in locked:
                return _with_locks(still, tuple(e for e in locked if e != command.event_id)), None
            return still, None
        if command.phi == NO_INPUT or command.event_id in locked:
            return still, None
        if not 0 <= command.phi < len(self.mapping.interface.actions):
            raise ValueError(
                f"interface action index {command.phi} is not in {self.mapping.interface.name}'s Φ (0 … {len(self.mapping.interface.actions) - 1})"
            )
        return still, int(self.mapping.action_of[state.mode, command.phi])

    def _switched(self, state: S, still: S, step: int, event_id: int) -> S:
        """``still`` one mode on (``step`` +1 next, −1 previous, cyclically), the switch counted, ``event_id`` locked until its end."""
        mode = (state.mode + step) % len(self.mapping.task.modes)
        switched = replace(still, mode=mode, mode_switches=state.mode_switches + 1, steps=state.steps + 1)  # type: ignore[type-var]
        return _with_locks(switched, (*_locks(state), event_id)[-_LOCK_MEMORY:])

    # --- views of a state ----------------------------------------------------

    def discrete_state(self, state: S) -> int:
        """The state's index in :attr:`graph`."""
        raise NotImplementedError

    def time_to_next(self, state: S) -> float:
        """Seconds at full speed to the next discrete step (the message's ``time_to_next_s``; 0: no motion to make)."""
        raise NotImplementedError

    def _planar(self, state: S) -> tuple[float, float, float, float, float, float, str, float]:
        """The message's planar part of ``state``: x, y, θ, vx, vy, ω, ``location``, ``orientation`` (the rest is the task's own)."""
        raise NotImplementedError

    def _probe_state(self, asked: RobotState) -> S:
        """The state ``asked`` describes in this trial (ValueError or IndexError when it cannot be one)."""
        raise NotImplementedError

    def optimal_action(self, state: S) -> int:
        """The greedy task action here (:data:`~teleassist.task.graph.NO_ACTION` at the goal)."""
        return int(self.graph.optimal_action[self.discrete_state(state)])

    def timed_out(self, state: S) -> bool:
        return state.elapsed_s > self.trial.time_limit_s  # type: ignore[no-any-return]

    def probe(self, asked: RobotState) -> RobotState | None:
        """The state message of ``asked``'s discrete state in this trial, for an optimal-action query; None when unreadable."""
        try:
            return self.message(self._probe_state(asked), asked.trial_id)
        except (ValueError, IndexError):
            return None

    def message(self, state: S, trial_id: str = "") -> RobotState:
        """The state as the bus message a robot service publishes (header fields left to the bus runtime).

        It carries what the inference needs, so no service has to ask: a* and
        the action costs of the discrete state.
        """
        s = self.discrete_state(state)
        a = int(self.graph.optimal_action[s])
        x, y, theta, vx, vy, omega, location, orientation = self._planar(state)
        return RobotState(
            trial_id=trial_id,
            x=x,
            y=y,
            theta=theta,
            vx=vx,
            vy=vy,
            omega=omega,
            mode=self.mapping.task.modes[state.mode],
            location=location,
            orientation=orientation,
            moving=state.moving,
            elapsed_s=state.elapsed_s,
            optimal_action="" if a < 0 else self.mapping.task.actions[a],
            action_costs=self._costs[s],
            time_to_next_s=self.time_to_next(state),
        )


class PointRobot(GraphRobot[PointRobotState]):
    """The point robot on one trial: ``reset`` gives the start state, ``step`` advances it by one physics step."""

    trial: Trial
    graph: PointRobotGraph

    def __init__(self, trial: Trial, *, mapping: ControlMapping = SNP_POINT_ROBOT, params: DynamicsParams | None = None) -> None:
        super().__init__(trial, mapping, build_graph(trial, mapping))
        self.params = params or DynamicsParams()
        self.waypoints = trial.waypoints
        self._axes = [POINT_ROBOT.mode_index(a) for a in trial.segment_axes]
        self._goal_location = len(self.waypoints) - 1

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
        still, action = self._held_action(state, still, command)
        if action in MODE_STEP:
            return self._switched(state, still, MODE_STEP[action], command.event_id)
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
        return self.graph.state_index(0, state.location, state.oriented, state.mode)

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

    def outcome(self, state: PointRobotState) -> TrialOutcome:
        return trial_outcome(self.trial, x=state.x, y=state.y, time_s=state.elapsed_s, mode_switches=state.mode_switches, steps=state.steps)

    def _probe_state(self, asked: RobotState) -> PointRobotState:
        """The location, orientation and mode ``asked`` names (its x, y, θ as they are)."""
        location = int(asked.location.removeprefix("p"))
        oriented = abs(asked.orientation - self.trial.goal_orientation) <= self.params.orientation_tolerance
        mode = POINT_ROBOT.mode_index(asked.mode)
        return PointRobotState(x=asked.x, y=asked.y, theta=asked.theta, mode=mode, location=location, oriented=oriented)

    def _planar(self, state: PointRobotState) -> tuple[float, float, float, float, float, float, str, float]:
        orientation = self.trial.goal_orientation if state.oriented else self.trial.start_orientation
        return state.x, state.y, state.theta, state.vx, state.vy, state.omega, f"p{state.location}", orientation
