"""ROS 2 messages as CDR bytes and back, through rosbags' serializer (no hand-written encoder).

The encoders take plain values and return the payload an rmw_zenoh (or
zenoh-bridge-ros2dds) peer expects: CDR, little endian, after the 4-byte
encapsulation header ``00 01 00 00``. The decoders turn a payload into the
small frozen Structs below, which is all teleassist needs of a robot's state
(a pose with its yaw, an odometry twist, joint positions).

A non-finite value never goes out as a motion command (it raises
ValueError), and a payload that is not the named type raises
:class:`CdrError`, so the host can count it and stop instead of moving.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import msgspec
import numpy as np

from teleassist.ros2.typestore import DEFAULT_DISTRO, Distro, message_type, typestore

TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
JOINT_STATE = "sensor_msgs/msg/JointState"
JOY = "sensor_msgs/msg/Joy"

Vector = tuple[float, float, float]
_NS = 1_000_000_000
_ZERO: Vector = (0.0, 0.0, 0.0)


class CdrError(ValueError):
    """A payload that does not decode as the named ROS 2 type."""


class Pose(msgspec.Struct, frozen=True, kw_only=True):
    """A position and a unit quaternion (x, y, z, w)."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0
    qx: float = 0.0
    qy: float = 0.0
    qz: float = 0.0
    qw: float = 1.0

    @classmethod
    def from_rpy(cls, x: float, y: float, z: float, roll: float = 0.0, pitch: float = 0.0, yaw: float = 0.0) -> Pose:
        """A pose from a position and fixed-axis roll, pitch, yaw (the ROS convention, REP 103)."""
        qx, qy, qz, qw = quaternion_from_rpy(roll, pitch, yaw)
        return cls(x=x, y=y, z=z, qx=qx, qy=qy, qz=qz, qw=qw)

    @property
    def rpy(self) -> Vector:
        """(roll, pitch, yaw), radians."""
        return rpy_from_quaternion(self.qx, self.qy, self.qz, self.qw)

    @property
    def yaw(self) -> float:
        """Heading about z, radians: the θ of a planar robot."""
        return self.rpy[2]


class PoseStamped(msgspec.Struct, frozen=True, kw_only=True):
    stamp_ns: int = 0
    frame_id: str = ""
    pose: Pose = Pose()


class Odometry(msgspec.Struct, frozen=True, kw_only=True):
    """A robot's pose in ``frame_id`` and its twist in ``child_frame_id`` (covariances are not kept)."""

    stamp_ns: int = 0
    frame_id: str = ""
    child_frame_id: str = ""
    pose: Pose = Pose()
    linear: Vector = _ZERO
    angular: Vector = _ZERO


class JointState(msgspec.Struct, frozen=True, kw_only=True):
    """Joint names with their positions (rad or m); velocities and efforts are empty when the robot does not report them."""

    stamp_ns: int = 0
    frame_id: str = ""
    names: tuple[str, ...] = ()
    positions: tuple[float, ...] = ()
    velocities: tuple[float, ...] = ()
    efforts: tuple[float, ...] = ()


# --- angles ------------------------------------------------------------------


def quaternion_from_rpy(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of R = Rz(yaw)·Ry(pitch)·Rx(roll)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy)


def rpy_from_quaternion(qx: float, qy: float, qz: float, qw: float) -> Vector:
    """(roll, pitch, yaw) of a quaternion; it need not be normalised."""
    n = math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw) or 1.0
    x, y, z, w = qx / n, qy / n, qz / n, qw / n
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


# --- building blocks -----------------------------------------------------------


def _finite(values: Sequence[float], what: str) -> list[float]:
    out = [float(v) for v in values]
    if not all(math.isfinite(v) for v in out):
        raise ValueError(f"{what} has a non-finite component {out}: no guessed value goes to a robot")
    return out


def _vector3(values: Sequence[float], what: str, distro: Distro) -> object:
    if len(values) != 3:
        raise ValueError(f"{what} needs 3 components (got {len(values)})")
    return message_type("geometry_msgs/msg/Vector3", distro)(*_finite(values, what))


def _header(stamp_ns: int, frame_id: str, distro: Distro) -> object:
    if not 0 <= stamp_ns < 2**31 * _NS:
        raise ValueError(f"stamp must be in 0 … 2^31 s in ns (got {stamp_ns})")
    time = message_type("builtin_interfaces/msg/Time", distro)(sec=stamp_ns // _NS, nanosec=stamp_ns % _NS)
    return message_type("std_msgs/msg/Header", distro)(stamp=time, frame_id=frame_id)


def _pose(pose: Pose, distro: Distro) -> object:
    p = _finite((pose.x, pose.y, pose.z, pose.qx, pose.qy, pose.qz, pose.qw), "pose")
    point = message_type("geometry_msgs/msg/Point", distro)(*p[:3])
    quaternion = message_type("geometry_msgs/msg/Quaternion", distro)(*p[3:])
    return message_type("geometry_msgs/msg/Pose", distro)(position=point, orientation=quaternion)


def _twist(linear: Sequence[float], angular: Sequence[float], distro: Distro) -> object:
    return message_type(TWIST, distro)(
        linear=_vector3(linear, "linear velocity", distro), angular=_vector3(angular, "angular velocity", distro)
    )


def _cdr(message: object, typename: str, distro: Distro) -> bytes:
    return bytes(typestore(distro).serialize_cdr(message, typename))


def _decode(data: bytes | memoryview, typename: str, distro: Distro) -> object:
    if bytes(data[:2]) not in (b"\x00\x00", b"\x00\x01"):
        raise CdrError(f"{typename}: payload does not start with a plain CDR encapsulation header (got {bytes(data[:4]).hex(' ')})")
    try:
        return typestore(distro).deserialize_cdr(data, typename)
    except Exception as exc:  # rosbags raises SerdeError, struct.error, UnicodeDecodeError …: all mean "not this type"
        raise CdrError(f"{typename}: payload of {len(data)} bytes does not decode ({exc})") from None


def _stamp(header: object) -> tuple[int, str]:
    return header.stamp.sec * _NS + header.stamp.nanosec, header.frame_id  # type: ignore[attr-defined]


def _pose_of(msg: object) -> Pose:
    p, q = msg.position, msg.orientation  # type: ignore[attr-defined]
    return Pose(x=p.x, y=p.y, z=p.z, qx=q.x, qy=q.y, qz=q.z, qw=q.w)


def _floats(array: np.ndarray) -> tuple[float, ...]:
    return tuple(float(v) for v in array)


# --- encoders ----------------------------------------------------------------


def encode_twist(linear: Sequence[float] = _ZERO, angular: Sequence[float] = _ZERO, *, distro: Distro = DEFAULT_DISTRO) -> bytes:
    """``geometry_msgs/msg/Twist``: linear (m/s) and angular (rad/s) velocity, the ``/cmd_vel`` of a mobile base."""
    return _cdr(_twist(linear, angular, distro), TWIST, distro)


def encode_twist_stamped(
    linear: Sequence[float] = _ZERO,
    angular: Sequence[float] = _ZERO,
    *,
    stamp_ns: int,
    frame_id: str,
    distro: Distro = DEFAULT_DISTRO,
) -> bytes:
    """``geometry_msgs/msg/TwistStamped``: MoveIt Servo's delta twist, in ``frame_id`` (planning or end-effector frame)."""
    msg = message_type(TWIST_STAMPED, distro)(header=_header(stamp_ns, frame_id, distro), twist=_twist(linear, angular, distro))
    return _cdr(msg, TWIST_STAMPED, distro)


def encode_odometry(odometry: Odometry, *, distro: Distro = DEFAULT_DISTRO) -> bytes:
    """``nav_msgs/msg/Odometry`` with zero covariances (unknown, as a simulator's state has none)."""
    cov = np.zeros(36, dtype=np.float64)
    pose = message_type("geometry_msgs/msg/PoseWithCovariance", distro)(pose=_pose(odometry.pose, distro), covariance=cov)
    twist = message_type("geometry_msgs/msg/TwistWithCovariance", distro)(
        twist=_twist(odometry.linear, odometry.angular, distro), covariance=cov.copy()
    )
    msg = message_type(ODOMETRY, distro)(
        header=_header(odometry.stamp_ns, odometry.frame_id, distro), child_frame_id=odometry.child_frame_id, pose=pose, twist=twist
    )
    return _cdr(msg, ODOMETRY, distro)


def encode_joy(
    axes: Sequence[float], buttons: Sequence[int], *, stamp_ns: int, frame_id: str = "", distro: Distro = DEFAULT_DISTRO
) -> bytes:
    """``sensor_msgs/msg/Joy``: float32 axes and int32 buttons, how ROS teleop stacks carry an interface's raw signal."""
    msg = message_type(JOY, distro)(
        header=_header(stamp_ns, frame_id, distro),
        axes=np.array(_finite(axes, "joy axes"), dtype=np.float32),
        buttons=np.array([int(b) for b in buttons], dtype=np.int32),
    )
    return _cdr(msg, JOY, distro)


# --- decoders ----------------------------------------------------------------


def decode_odometry(data: bytes | memoryview, *, distro: Distro = DEFAULT_DISTRO) -> Odometry:
    msg = _decode(data, ODOMETRY, distro)
    stamp, frame = _stamp(msg.header)  # type: ignore[attr-defined]
    t = msg.twist.twist  # type: ignore[attr-defined]
    return Odometry(
        stamp_ns=stamp,
        frame_id=frame,
        child_frame_id=msg.child_frame_id,  # type: ignore[attr-defined]
        pose=_pose_of(msg.pose.pose),  # type: ignore[attr-defined]
        linear=(t.linear.x, t.linear.y, t.linear.z),
        angular=(t.angular.x, t.angular.y, t.angular.z),
    )


def decode_pose_stamped(data: bytes | memoryview, *, distro: Distro = DEFAULT_DISTRO) -> PoseStamped:
    msg = _decode(data, POSE_STAMPED, distro)
    stamp, frame = _stamp(msg.header)  # type: ignore[attr-defined]
    return PoseStamped(stamp_ns=stamp, frame_id=frame, pose=_pose_of(msg.pose))  # type: ignore[attr-defined]


def decode_joint_state(data: bytes | memoryview, *, distro: Distro = DEFAULT_DISTRO) -> JointState:
    msg = _decode(data, JOINT_STATE, distro)
    stamp, frame = _stamp(msg.header)  # type: ignore[attr-defined]
    return JointState(
        stamp_ns=stamp,
        frame_id=frame,
        names=tuple(msg.name),  # type: ignore[attr-defined]
        positions=_floats(msg.position),  # type: ignore[attr-defined]
        velocities=_floats(msg.velocity),  # type: ignore[attr-defined]
        efforts=_floats(msg.effort),  # type: ignore[attr-defined]
    )
