"""teleassist's bus messages as their ROS 2 equivalents: a robot state as Odometry and as the Twist it applied, a raw sample as Joy.

- :class:`~teleassist.schemas.RobotState` → ``nav_msgs/msg/Odometry``: pose
  (x, y, z) with roll, pitch and yaw θ, twist (vx, vy, vz; wx, wy, ω), frame
  ``odom`` → ``base_link``, in the task's units (a planar robot's z, roll,
  pitch and their rates are 0; an arm's pose is its end effector's).
- :class:`~teleassist.schemas.RobotState` → ``geometry_msgs/msg/Twist``: the
  motion the robot applied under the command it was acting on.
  A :class:`~teleassist.schemas.RobotCommand` is an interface action, not a
  velocity: its twist needs the robot's mode, speeds and path constraints at
  that instant, and the state's velocity fields already carry exactly that,
  so the applied twist is taken from the state stream (one per state).
- raw samples → ``sensor_msgs/msg/Joy``: sip-and-puff axes [pressure] and its
  buttons; joystick axes and buttons; head array the pads as axes and
  [switch, signal_ok] as buttons; a generic sample its axes and buttons.

The stamp of each is the sample it descends from (``origin_ns``, else the
publication ``t_ns``).
"""

from __future__ import annotations

from teleassist.ros2.messages import Odometry, Pose, Vector
from teleassist.schemas import GenericSample, HeadArraySample, JoystickSample, RobotState, SipPuffSample

ODOM_FRAME, BASE_FRAME = "odom", "base_link"


def stamp_of(msg: RobotState | SipPuffSample | JoystickSample | HeadArraySample | GenericSample) -> int:
    return msg.origin_ns or msg.t_ns


def odometry_of(state: RobotState) -> Odometry:
    linear, angular = twist_of(state)
    return Odometry(
        stamp_ns=stamp_of(state),
        frame_id=ODOM_FRAME,
        child_frame_id=BASE_FRAME,
        pose=Pose.from_rpy(state.x, state.y, state.z, state.roll, state.pitch, state.theta),
        linear=linear,
        angular=angular,
    )


def twist_of(state: RobotState) -> tuple[Vector, Vector]:
    """(linear, angular) the robot applied in this state."""
    return (state.vx, state.vy, state.vz), (state.wx, state.wy, state.omega)


def joy_of(sample: SipPuffSample | JoystickSample | HeadArraySample | GenericSample) -> tuple[list[float], list[int]]:
    """(axes, buttons) of a raw sample, as a ROS teleop stack carries it."""
    if isinstance(sample, SipPuffSample):
        return [sample.pressure], list(sample.buttons)
    if isinstance(sample, HeadArraySample):
        return list(sample.pads), [int(sample.switch), int(sample.signal_ok)]
    return list(sample.axes), list(sample.buttons)
