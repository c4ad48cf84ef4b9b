"""The ``ros2`` robot's session object: the task's model stepped on the measured pose, the twist it commands, the puts and tokens as data.

Each physics step the measured pose (the newest state sample, moved into the
task frame anchored at the trial's start and carried forward by the commanded
motion over the time since it arrived) replaces the model's, the task's
model (:class:`~teleassist.task.PointRobot` or
:class:`~teleassist.task.arm6_robot.ArmRobot`) steps with the held input,
and its velocity (path constraints and snapping included) is the command.
No I/O here: :meth:`Ros2Robot.outbox` returns the puts, :meth:`Ros2Robot.wiring`
the tokens and subscriptions, and the host calls :meth:`Ros2Robot.receive`
with what arrives.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from functools import partial
from typing import Any

from teleassist.model.vocabulary import ControlMapping
from teleassist.plugins._robot import Put, SimulatedRobot, Wiring
from teleassist.plugins.ros2_robot import Ros2RobotConfig
from teleassist.ros2 import (
    JOINT_STATE,
    ODOMETRY,
    POSE_STAMPED,
    TWIST,
    TWIST_STAMPED,
    CdrError,
    NodeName,
    PublisherStamp,
    bridge_key,
    data_key,
    decode_joint_state,
    decode_odometry,
    decode_pose_stamped,
    encode_twist,
    encode_twist_stamped,
    publisher_gid,
)
from teleassist.schemas import RobotState
from teleassist.task import NO_INPUT, DynamicsParams, PointRobot, RobotInput
from teleassist.task.arm6 import TOLERANCES
from teleassist.task.arm6_robot import ArmParams, ArmRobot
from teleassist.task.graph import MODE_T

Pose6 = tuple[float, float, float, float, float, float]
Vector = tuple[float, float, float]
_ZERO: Vector = (0.0, 0.0, 0.0)
_IDLE = RobotInput(phi=NO_INPUT)
_NS = 1_000_000_000
_PUBLISHER_ID, _STATE_ID, _JOINTS_ID = 1, 2, 3
"""Entity ids of the node's publisher and subscriptions (the node's own id is 0)."""


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


class _Planar:
    """The point robot's pose (x, y, θ) in a 6-vector, and its twist: (vx, vy, 0), (0, 0, ω)."""

    @staticmethod
    def start(trial: Any) -> Pose6:
        return (trial.start[0], trial.start[1], 0.0, 0.0, 0.0, trial.start_orientation)

    @staticmethod
    def pose(state: Any) -> Pose6:
        return (state.x, state.y, 0.0, 0.0, 0.0, state.theta)

    @staticmethod
    def with_pose(state: Any, pose: Pose6) -> Any:
        return replace(state, x=pose[0], y=pose[1], theta=pose[5])

    @staticmethod
    def twist(state: Any) -> tuple[Vector, Vector]:
        return (state.vx, state.vy, 0.0), (0.0, 0.0, state.omega)

    @staticmethod
    def still(state: Any) -> Any:
        return replace(state, vx=0.0, vy=0.0, omega=0.0)


class _Arm:
    """The arm's end-effector pose and twist, as they are."""

    @staticmethod
    def start(trial: Any) -> Pose6:
        return tuple(trial.start)  # type: ignore[return-value]

    @staticmethod
    def pose(state: Any) -> Pose6:
        return tuple(state.pose)  # type: ignore[return-value]

    @staticmethod
    def with_pose(state: Any, pose: Pose6) -> Any:
        return replace(state, pose=tuple(pose))

    @staticmethod
    def twist(state: Any) -> tuple[Vector, Vector]:
        v = state.velocity
        return (v[0], v[1], v[2]), (v[3], v[4], v[5])

    @staticmethod
    def still(state: Any) -> Any:
        return replace(state, velocity=(0.0,) * 6)


class Ros2Robot(SimulatedRobot):
    """One ROS 2 robot for one session (see the package docstring): the task's simulated body, stepped on the measured pose."""

    state: Any
    """The body's state; while the robot's own state is fresh, its pose is the measured one in the task frame."""

    def __init__(self, config: Ros2RobotConfig, mapping: ControlMapping, *, dt: float) -> None:
        self.config = config
        self.arm = config.task == "arm6"
        self._track = _Arm if self.arm else _Planar
        if self.arm:
            params = ArmParams(
                linear_speed=config.linear_speed, angular_speed=config.angular_speed, gripper_time_s=config.gripper_time_s, dt=dt
            )
            body_of: Callable[[Any], Any] = partial(ArmRobot, mapping=mapping, params=params)
        else:
            dyn = DynamicsParams(
                linear_speed=config.linear_speed,
                angular_speed=config.angular_speed,
                dt=dt,
                position_tolerance=config.position_tolerance,
                orientation_tolerance=config.orientation_tolerance,
            )
            body_of = partial(PointRobot, mapping=mapping, params=dyn)
        super().__init__(body_of, mapping, robot="ros2")
        self.knows = bool(config.state_topic)
        self.command_type = TWIST_STAMPED if config.command_type == "twist_stamped" else TWIST
        self.state_type = ODOMETRY if config.state_type == "odometry" else POSE_STAMPED
        self.command_key = self._key(config.command_topic, self.command_type)
        self.state_key = self._key(config.state_topic, self.state_type) if config.state_topic else ""
        self.joints_key = self._key(config.joint_state_topic, JOINT_STATE) if self.arm and config.joint_state_topic else ""
        self._stamp = PublisherStamp(publisher_gid(self.command_key))
        self._approach_s = 0.0 if self.arm else config.approach_s
        self._publish_ns = round(config.publish_s * _NS)
        self._max_age_ns = round(config.state_max_age_s * _NS)
        self._anchor: tuple[Pose6, Pose6] | None = None
        """(the measured pose, the task pose) the task frame is anchored at for the running trial."""
        self._measured: Pose6 | None = None
        self._measured_ns = 0
        self._used_ns = 0
        self._gripper: float | None = None
        self._out: list[Put] = []
        self._sent: tuple[Vector, Vector] = (_ZERO, _ZERO)
        self._sent_ns = 0
        self._now_ns = 0
        self.rejected = 0
        self.stale_steps = 0
        """Steps held still because the robot's state was missing or older than ``state_max_age_s``."""

    def _key(self, topic: str, typename: str) -> str:
        c = self.config
        if c.keys == "bridge":
            return bridge_key(topic, namespace=c.bridge_namespace)
        return data_key(topic, typename, domain_id=c.domain_id, distro=c.distro)

    # --- the bus, as data ----------------------------------------------------------
    def wiring(self, *, zid: str) -> Wiring:
        """rmw_zenoh: the node's and its endpoints' liveliness tokens (the publisher's gid follows its token); bridge: none."""
        c = self.config
        subscriptions = tuple(k for k in (self.state_key, self.joints_key) if k)
        if c.keys == "bridge":
            return Wiring(subscriptions=subscriptions)
        node = NodeName(zid, 0, c.node, namespace=c.namespace, domain_id=c.domain_id)
        publisher = node.endpoint_token(_PUBLISHER_ID, "MP", c.command_topic, self.command_type, distro=c.distro)
        tokens = [node.token(), publisher]
        if self.state_key:
            tokens.append(node.endpoint_token(_STATE_ID, "MS", c.state_topic, self.state_type, distro=c.distro))
        if self.joints_key:
            tokens.append(node.endpoint_token(_JOINTS_ID, "MS", c.joint_state_topic, JOINT_STATE, distro=c.distro))
        self._stamp = PublisherStamp(publisher_gid(publisher))
        return Wiring(tokens=tuple(tokens), subscriptions=subscriptions)

    def receive(self, key: str, payload: bytes, *, t_ns: int) -> None:
        """A state sample: its pose (or the gripper joint) becomes the newest measurement; one that does not decode is counted."""
        try:
            if key == self.state_key:
                pose = (decode_odometry if self.state_type == ODOMETRY else decode_pose_stamped)(payload, distro=self.config.distro).pose
                measured = (pose.x, pose.y, pose.z, *pose.rpy)
                if not all(math.isfinite(v) for v in measured):
                    raise CdrError("non-finite pose")
                self._measured, self._measured_ns = measured, t_ns  # type: ignore[assignment]
            elif key == self.joints_key:
                joints = decode_joint_state(payload, distro=self.config.distro)
                if self.config.gripper_joint in joints.names:
                    position = joints.positions[joints.names.index(self.config.gripper_joint)]
                    if not math.isfinite(position):
                        raise CdrError("non-finite gripper position")
                    self._gripper = min(max(position / self.config.gripper_closed, 0.0), 1.0)
            else:
                self.rejected += 1
        except (CdrError, ValueError, IndexError):
            self.rejected += 1

    def outbox(self) -> list[Put]:
        out, self._out = self._out, []
        return out

    # --- the robot ----------------------------------------------------------------
    def begin(self, trial: Any) -> None:
        self.stop(t_ns=self._now_ns)
        super().begin(trial)
        self._anchor = None if self._measured is None else (self._measured, self._track.start(trial))
        self._used_ns = self._measured_ns

    def _task_pose(self, measured: Pose6) -> Pose6:
        assert self._anchor is not None
        at, start = self._anchor
        return tuple(s + (m - a if i < 3 else _wrap(m - a)) for i, (m, a, s) in enumerate(zip(measured, at, start)))  # type: ignore[return-value]

    def _predicted(self, pose: Pose6, t_ns: int) -> Pose6:
        """The measured pose carried forward by the motion commanded over its age (received before this step): the robot's pose now."""
        age = max(t_ns - self._measured_ns, 0) / _NS
        linear, angular = self._sent
        return tuple(p + v * age for p, v in zip(pose, (*linear, *angular)))  # type: ignore[return-value]

    def _fresh(self, t_ns: int) -> bool:
        return self._measured is not None and t_ns - self._measured_ns <= self._max_age_ns

    def step(self, command: RobotInput, *, dt: float, t_ns: int) -> None:
        self._now_ns = t_ns
        if self.body is None:
            return
        if self.knows:
            if not self._fresh(t_ns):
                command = _IDLE  # nowhere known: no motion
                self.stale_steps += 1
            else:
                if self._anchor is None:
                    self._anchor = (self._measured, self._track.start(self.body.trial))  # type: ignore[assignment]
                if self._measured_ns > self._used_ns:
                    self.state = self._track.with_pose(self.state, self._predicted(self._task_pose(self._measured), t_ns))  # type: ignore[arg-type]
                    self._used_ns = self._measured_ns
        if self.arm and self._gripper is not None:
            self.state = self._with_gripper(self.state, self._gripper)
        if self._approach_s:
            command = self._slowed(command)
        self.state = self.body.step(self.state, command, dt)
        self._send(self._track.twist(self.state), t_ns)

    def _slowed(self, command: RobotInput) -> RobotInput:
        """Within ``approach_s`` at full speed of the next waypoint (or the goal heading), the speed in proportion to what is left."""
        left = self.body.time_to_next(self.state)
        if 0.0 < left < self._approach_s * command.speed:
            return replace(command, speed=left / self._approach_s)
        return command

    def _approach_time(self, left: float) -> float:
        """Seconds the slowed motion takes for ``left`` seconds at full speed: full speed, then an exponential approach to the snap."""
        p = self.body.params
        snap = p.orientation_tolerance / p.angular_speed if self.state.mode == MODE_T else p.position_tolerance / p.linear_speed
        tau = self._approach_s
        if left <= snap:
            return left
        slow = min(left, tau)
        return max(left, left - slow + tau * math.log(slow / snap))

    def _with_gripper(self, state: Any, gripper: float) -> Any:
        at_goal = all(abs(v - g) <= tol for v, g, tol in zip(state.pose, self.body.trial.goal, TOLERANCES))
        return replace(state, gripper=gripper, grasped=state.grasped or (gripper >= 1.0 and at_goal))

    def _send(self, twist: tuple[Vector, Vector], t_ns: int) -> None:
        """A moving command when it changes and every ``publish_s``; one zero twist when motion ends; nothing while still."""
        moving = any(v != 0.0 for part in twist for v in part)
        was_moving = any(v != 0.0 for part in self._sent for v in part)
        if (moving and (twist != self._sent or t_ns - self._sent_ns >= self._publish_ns)) or (not moving and was_moving):
            self._put(twist if moving else (_ZERO, _ZERO), t_ns)

    def _put(self, twist: tuple[Vector, Vector], t_ns: int) -> None:
        linear, angular = twist
        c = self.config
        if self.command_type == TWIST_STAMPED:
            payload = encode_twist_stamped(linear, angular, stamp_ns=max(t_ns, 0), frame_id=c.frame_id, distro=c.distro)
        else:
            payload = encode_twist(linear, angular, distro=c.distro)
        attachment = self._stamp.next(t_ns) if c.keys == "rmw_zenoh" else None
        self._out.append(Put(self.command_key, payload, attachment))
        self._sent, self._sent_ns = twist, t_ns

    def stop(self, *, t_ns: int) -> None:
        """The safety stop: the model still, and a zero twist if the robot was last told to move (then silence)."""
        if self.state is not None:
            self.state = self._track.still(self.state)
        if any(v != 0.0 for part in self._sent for v in part):
            self._put((_ZERO, _ZERO), t_ns)

    def at_goal(self) -> bool:
        return bool(self.knows and self.body.at_goal(self.state))

    def message(self, trial_id: str = "") -> RobotState:
        if self.body is None:
            return RobotState(x=0.0, y=0.0, theta=0.0, mode=self.mapping.task.modes[0], robot="ros2", optimal_known=self.knows)
        msg: RobotState = self.body.message(self.state, trial_id)
        msg.robot = "ros2"
        if self._approach_s:
            msg.time_to_next_s = self._approach_time(msg.time_to_next_s)  # the user holds a motion this long
        if not self.knows or not self._fresh(self._now_ns):
            msg.optimal_known, msg.optimal_action, msg.action_costs, msg.time_to_next_s = False, "", [], 0.0
        return msg

    def probe(self, asked: RobotState) -> RobotState | None:
        return super().probe(asked) if self.knows else None
