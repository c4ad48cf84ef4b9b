"""The built-in ``ros2`` robot: the assisted command to a ROS 2 robot over Zenoh, natively (no ROS install), and its state back.

It runs a task of the simulated robots (``task``: ``point_robot`` for a
wheelchair or mobile base, ``arm6`` for an arm in velocity mode) with the
robot's measured pose in place of the simulated one:

- **out**: every physics step, the held input through the mode's degree and
  speed becomes a ``geometry_msgs/msg/Twist`` (``/cmd_vel``) or
  ``geometry_msgs/msg/TwistStamped`` (MoveIt Servo's delta twist, with
  ``frame_id``), CDR through rosbags (:mod:`teleassist.ros2`), on
  rmw_zenoh's data key with its attachment and liveliness tokens, or on
  zenoh-bridge-ros2dds's plain topic key (``keys = "bridge"``). A command is
  sent when it changes and every ``publish_s`` while it moves; when motion
  ends, for whatever reason (a released command, the watchdog, a stale
  command, teleassist stopping), exactly one zero twist, and then nothing,
  so the robot's own command timeout takes over.
- **in**: ``nav_msgs/msg/Odometry`` or ``geometry_msgs/msg/PoseStamped`` on
  ``state_topic``, and for an arm optionally ``sensor_msgs/msg/JointState``
  (the gripper joint's position). The task frame is anchored where the robot
  stands when each trial starts, so the trial's path or reach is relative to
  that pose; a* and the action costs are the task's for the measured pose.
  Without a state topic (``state_topic = ""``) the robot cannot tell where
  it is: its states say ``optimal_known = false`` with no a*, and a schedule
  whose conditions need a* is refused at start.

The host does every put, subscription and token (the plugin returns them as
data); it runs on the wall clock only.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import msgspec

from teleassist.model.vocabulary import ControlMapping, TaskSpec
from teleassist.plugins._registry import LoadedInterface, load_robot
from teleassist.plugins._robot import LoadedRobot, RobotPlugin
from teleassist.ros2.typestore import DEFAULT_DISTRO, Distro
from teleassist.task.arm6 import ArmTrial
from teleassist.task.trial import Trial

RosName = Annotated[str, msgspec.Meta(pattern=r"^/?([A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*)?$", max_length=256)]
Speed = Annotated[float, msgspec.Meta(gt=0.0, le=10.0)]


class Ros2RobotConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Which task, which topics and keys, and how fast."""

    task: Literal["point_robot", "arm6"] = "point_robot"
    """The task run on the robot: point_robot (a base: x, y, θ modes, Twist on /cmd_vel) or arm6 (an end effector: TwistStamped)."""
    keys: Literal["rmw_zenoh", "bridge"] = "rmw_zenoh"
    """rmw_zenoh: its data keys, attachments and liveliness tokens (ROS 2 Jazzy or later with rmw_zenoh); bridge: zenoh-bridge-ros2dds's topic keys."""
    domain_id: Annotated[int, msgspec.Meta(ge=0, le=232)] = 0
    """ROS_DOMAIN_ID of the robot (rmw_zenoh puts it first in every key)."""
    distro: Distro = DEFAULT_DISTRO
    """The robot's ROS 2 distribution (its message definitions and type hashes; humble writes none)."""
    bridge_namespace: RosName = ""
    """bridge: the bridge's namespace prefix, if it runs with one."""
    node: Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")] = "teleassist_robot"
    """rmw_zenoh: the node name teleassist appears as in ``ros2 node list``."""
    namespace: RosName = "/"
    """rmw_zenoh: the node's namespace."""
    command_topic: RosName = "/cmd_vel"
    """Where the command goes: /cmd_vel for a base, e.g. /servo_node/delta_twist_cmds for MoveIt Servo."""
    command_type: Literal["twist", "twist_stamped"] = "twist"
    """geometry_msgs/msg/Twist or geometry_msgs/msg/TwistStamped (stamped with the command time and frame_id)."""
    frame_id: Annotated[str, msgspec.Meta(max_length=256)] = "base_link"
    """twist_stamped: the frame of the twist (MoveIt Servo: the planning or end-effector frame)."""
    state_topic: RosName = "/odom"
    """The robot's pose; "" = none (a* unknown: only assistance that needs no a* runs)."""
    state_type: Literal["odometry", "pose_stamped"] = "odometry"
    """nav_msgs/msg/Odometry or geometry_msgs/msg/PoseStamped on state_topic."""
    joint_state_topic: RosName = ""
    """arm6: a sensor_msgs/msg/JointState topic whose ``gripper_joint`` gives the gripper closure; "" = the gripper as commanded."""
    gripper_joint: Annotated[str, msgspec.Meta(max_length=256)] = ""
    """arm6: the gripper joint's name in joint_state_topic."""
    gripper_closed: Annotated[float, msgspec.Meta(gt=0.0, le=100.0)] = 1.0
    """arm6: the gripper joint's position when closed (0 is open)."""
    linear_speed: Speed = 0.3
    """Translation speed of a full-speed motion command, m/s."""
    angular_speed: Speed = 0.5
    """Rotation speed of a full-speed motion command, rad/s."""
    gripper_time_s: Annotated[float, msgspec.Meta(gt=0.0, le=60.0)] = 1.0
    """arm6: seconds from open to closed."""
    position_tolerance: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)] = 0.01
    """point_robot: a waypoint counts as reached within this distance per axis, m (the simulated robot's 0.1 is coarse for a real one)."""
    orientation_tolerance: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)] = 0.01
    """point_robot: the goal heading counts as reached within this angle, rad."""
    approach_s: Annotated[float, msgspec.Meta(ge=0.0, le=5.0)] = 0.1
    """point_robot: within this many seconds at full speed of the next waypoint or the goal heading the command slows in
    proportion to what is left (0: full speed until the waypoint). A stop reaches the robot late by the network's and the
    host's delays; slowed, the robot travels little meanwhile (at full speed it overshot by the speed times that delay)."""
    publish_s: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)] = 0.05
    """While moving, the command is sent again at least this often (under the robot's command timeout, e.g. MoveIt Servo's 0.1 s)."""
    state_max_age_s: Annotated[float, msgspec.Meta(gt=0.0, le=10.0)] = 0.5
    """A robot whose last state is older than this does not move (and its states say a* is unknown) until a fresh one arrives, seconds."""


class Ros2RobotPlugin(RobotPlugin):
    name = "ros2"
    config_type = Ros2RobotConfig
    trial_type = Trial
    clocks = ("wall",)

    def _task_robot(self, config: Ros2RobotConfig) -> LoadedRobot:
        return load_robot(config.task)

    def tasks(self, *, config: Ros2RobotConfig) -> tuple[TaskSpec, ...]:
        return self._task_robot(config).tasks()

    def mapping(self, *, interface: LoadedInterface, interface_config: msgspec.Struct, config: Ros2RobotConfig) -> ControlMapping:
        return self._task_robot(config).mapping(interface=interface, interface_config=interface_config)

    def trial_type_of(self, *, config: Ros2RobotConfig) -> type[msgspec.Struct]:
        return ArmTrial if config.task == "arm6" else Trial

    def trials(self, *, config: Ros2RobotConfig, n: int, seed: int, time_limit_s: float, turns: Any) -> list[Any]:
        return self._task_robot(config).trials(n=n, seed=seed, time_limit_s=time_limit_s, turns=turns)

    def knows_task(self, *, config: Ros2RobotConfig) -> bool:
        return bool(config.state_topic)

    def open(self, *, config: Ros2RobotConfig, mapping: ControlMapping, dt: float) -> Any:
        from teleassist.plugins.ros2_robot.robot import Ros2Robot

        return Ros2Robot(config, mapping, dt=dt)


ROBOT = Ros2RobotPlugin()
