"""Continuous kinematics of the 6-DoF arm task: the end effector in velocity mode, one mode at a time (no physics engine).

Each physics step applies the interface action held: f of the current mode
turns it into a task action (:mod:`teleassist.task.arm6`). A motion action
moves its degree at constant speed (0.1 m/s, 0.6 rad/s, the gripper from
open to closed in 1 s by default) for as long as it is held, scaled by the
input's proportional speed; the pose never leaves the workspace and wrist
bounds (it stops at them). Moving towards the goal on an axis snaps onto
the goal value within the tolerance and stays there for the rest of that
blow or press, as the point robot stops at a waypoint: a hand that holds
on a little past the goal does not undo it (a new event moving on does);
the gripper grasps when it closes
fully while every axis is at its goal. Mode switches follow the point
robot's rule: one switch per blow or press, the switching event locked out
until its own end (:class:`~teleassist.task.dynamics.RobotInput`).

The state is an immutable value and :meth:`ArmRobot.step` a pure function,
like :class:`~teleassist.task.dynamics.PointRobot`, so a robot service and
tests drive the same code; the input rule and the state message's advice are
the point robot's (:class:`~teleassist.task.dynamics.GraphRobot`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

from teleassist.model.vocabulary import ControlMapping
from teleassist.schemas import RobotState
from teleassist.task.arm6 import (
    AXES,
    CLOSED_EMPTY,
    GRASPED,
    GRIPPER,
    LOWER,
    OPEN,
    SNP_ARM6,
    TOLERANCES,
    UPPER,
    ArmGraph,
    ArmTrial,
    build_arm_graph,
    side,
)
from teleassist.task.dynamics import UNLOCKED, UNNUMBERED, GraphRobot, RobotInput, check_positive
from teleassist.task.metrics import TrialOutcome

_IDLE = RobotInput()


@dataclass(frozen=True, slots=True)
class ArmParams:
    """Speeds and physics step of the arm."""

    linear_speed: float = 0.1
    """End-effector translation speed while a motion is held, m/s."""
    angular_speed: float = 0.6
    """End-effector rotation speed while a motion is held, rad/s."""
    gripper_time_s: float = 1.0
    """Seconds from open to closed at full speed."""
    dt: float = 0.01
    """Physics step, seconds."""

    def __post_init__(self) -> None:
        check_positive(self, "arm")


@dataclass(frozen=True, slots=True)
class ArmState:
    """The arm's continuous and discrete state during a trial."""

    pose: tuple[float, ...]
    """x, y, z (m), roll, pitch, yaw (rad)."""
    mode: int
    """Index into the task's modes."""
    gripper: float = 0.0
    """0 open … 1 closed."""
    grasped: bool = False
    velocity: tuple[float, ...] = (0.0,) * 6
    """The pose rates applied in the last step (m/s, rad/s): what a Twist of the end effector carries."""
    elapsed_s: float = 0.0
    locked_event: int = UNLOCKED
    mode_switches: int = 0
    steps: int = 0
    """Discrete transitions made so far (mode switches, axes reaching the goal, gripper closing or opening fully)."""
    locked_events: tuple[int, ...] = ()
    parked: tuple[int, int] = (-1, UNNUMBERED)
    """(axis, event) of the last snap onto the goal: that event moves that axis no further."""

    @property
    def moving(self) -> bool:
        return any(v != 0.0 for v in self.velocity)


class ArmRobot(GraphRobot[ArmState]):
    """The arm on one trial: ``reset`` gives the start state, ``step`` advances it by one physics step."""

    trial: ArmTrial
    graph: ArmGraph

    def __init__(self, trial: ArmTrial, *, mapping: ControlMapping = SNP_ARM6, params: ArmParams | None = None) -> None:
        super().__init__(trial, mapping, build_arm_graph(trial, mapping))
        self.params = params or ArmParams()
        self._degree, self._sign, self._step = self.graph.modes.arrays()

    def reset(self) -> ArmState:
        return ArmState(pose=tuple(self.trial.start), mode=0)

    def step(self, state: ArmState, command: RobotInput = _IDLE, dt: float | None = None) -> ArmState:
        """Advance one physics step of ``dt`` seconds (default ``params.dt``) with ``command`` held."""
        dt = self.params.dt if dt is None else dt
        if not (math.isfinite(dt) and dt > 0):
            raise ValueError(f"physics step dt must be a finite number > 0 (got {dt!r})")
        still = replace(state, velocity=(0.0,) * 6, elapsed_s=state.elapsed_s + dt)
        still, action = self._held_action(state, still, command)
        if action is None or action < 0 or state.grasped:
            return still
        if self._step[action]:
            return self._switched(state, still, int(self._step[action]), command.event_id)
        degree, sign = int(self._degree[state.mode, action]), int(self._sign[state.mode, action])
        if degree < 0:
            return still
        if not (math.isfinite(command.speed) and 0.0 <= command.speed <= 1.0):
            raise ValueError(f"motion speed must be in [0, 1] (got {command.speed!r})")
        if command.speed == 0.0:
            return still
        if degree == GRIPPER:
            return self._grip(still, sign, dt, command.speed)
        if state.parked == (degree, command.event_id) and command.event_id != UNNUMBERED:
            return still  # the event that brought this axis onto the goal holds it there
        return self._move(still, degree, sign, dt, command.speed, command.event_id)

    def _move(self, state: ArmState, i: int, sign: int, dt: float, speed: float, event_id: int) -> ArmState:
        p = self.params
        rate = sign * (p.linear_speed if i < 3 else p.angular_speed) * speed
        here, goal, tol = state.pose[i], self.trial.goal[i], TOLERANCES[i]
        moved = min(max(here + rate * dt, LOWER[i]), UPPER[i])
        steps, parked = state.steps, state.parked
        if side(here, goal, tol) == -sign and sign * (goal - moved) <= tol:  # towards the goal and there: snap onto it
            moved, steps, parked = goal, steps + 1, (i, event_id)
        elif side(here, goal, tol) == 0 and side(moved, goal, tol) != 0:  # left the goal: one discrete step away
            steps += 1
        pose = tuple(moved if k == i else v for k, v in enumerate(state.pose))
        velocity = tuple((moved - here) / dt if k == i else 0.0 for k in range(6))
        return replace(state, pose=pose, velocity=velocity, steps=steps, parked=parked)

    def _grip(self, state: ArmState, sign: int, dt: float, speed: float) -> ArmState:
        g = min(max(state.gripper + sign * speed * dt / self.params.gripper_time_s, 0.0), 1.0)
        if g == state.gripper:
            return state
        done = (g == 1.0 and sign > 0) or (g == 0.0 and sign < 0)
        grasped = g == 1.0 and all(s == 0 for s in self.sides(state))
        return replace(state, gripper=g, grasped=grasped, steps=state.steps + int(done))

    # --- views of a state ----------------------------------------------------

    def sides(self, state: ArmState) -> tuple[int, ...]:
        return tuple(side(v, g, tol) for v, g, tol in zip(state.pose, self.trial.goal, TOLERANCES))

    def discrete_state(self, state: ArmState) -> int:
        """The state's index in :attr:`graph` (a partly closed gripper counts as open: it can still close on the object)."""
        grip = GRASPED if state.grasped else (CLOSED_EMPTY if state.gripper >= 1.0 else OPEN)
        return self.graph.state_index(0, self.sides(state), grip, state.mode)

    def at_goal(self, state: ArmState) -> bool:
        return state.grasped

    def time_to_next(self, state: ArmState) -> float:
        """Seconds at full speed until the optimal motion here reaches its goal value or the gripper closes (0: a* is no motion)."""
        a = self.optimal_action(state)
        if a < 0 or self._step[a]:
            return 0.0
        i, p = int(self._degree[state.mode, a]), self.params
        if i == GRIPPER:
            return (1.0 - state.gripper) * p.gripper_time_s if self._sign[state.mode, a] > 0 else state.gripper * p.gripper_time_s
        return abs(self.trial.goal[i] - state.pose[i]) / (p.linear_speed if i < 3 else p.angular_speed)

    def distance(self, state: ArmState) -> float:
        """Σ |pose − goal| over the six axes (metres and radians added as numbers): the arm's final distance of a trial."""
        return float(sum(abs(v - g) for v, g in zip(state.pose, self.trial.goal)))

    def outcome(self, state: ArmState) -> TrialOutcome:
        """Success is the grasp (every axis at its goal, the gripper closed) within the time limit."""
        return TrialOutcome(
            time_s=state.elapsed_s,
            final_distance=self.distance(state),
            success=state.grasped and state.elapsed_s <= self.trial.time_limit_s,
            mode_switches=state.mode_switches,
            steps=state.steps,
        )

    def _probe_state(self, asked: RobotState) -> ArmState:
        """The pose, gripper and mode ``asked`` names."""
        pose = (asked.x, asked.y, asked.z, asked.roll, asked.pitch, asked.theta)
        return ArmState(pose=pose, mode=self.mapping.task.mode_index(asked.mode), gripper=asked.gripper, grasped=asked.grasped)

    def _planar(self, state: ArmState) -> tuple[float, float, float, float, float, float, str, float]:
        """θ is the yaw; ``location`` is the discrete progress ``<axes at goal>/6``."""
        x, y, _, _, _, yaw = state.pose
        vx, vy, _, _, _, wz = state.velocity
        return x, y, yaw, vx, vy, wz, f"{sum(v == 0 for v in self.sides(state))}/{len(AXES)}", yaw

    def message(self, state: ArmState, trial_id: str = "") -> RobotState:
        """The shared message (:meth:`GraphRobot.message`) with the rest of the pose, its rates and the gripper."""
        msg = super().message(state, trial_id)
        _, _, msg.z, msg.roll, msg.pitch, _ = state.pose
        _, _, msg.vz, msg.wx, msg.wy, _ = state.velocity
        msg.gripper, msg.grasped = state.gripper, state.grasped
        return msg
