"""CDR payloads: every encoder's bytes equal rosbags' serializer's for the same values; every decoder reads rosbags' bytes back."""

from __future__ import annotations

import math

import numpy as np
import pytest

from teleassist.ros2 import (
    JOINT_STATE,
    JOY,
    ODOMETRY,
    POSE_STAMPED,
    TWIST,
    TWIST_STAMPED,
    CdrError,
    Odometry,
    Pose,
    decode_joint_state,
    decode_odometry,
    decode_pose_stamped,
    encode_joy,
    encode_odometry,
    encode_twist,
    encode_twist_stamped,
    quaternion_from_rpy,
    rpy_from_quaternion,
)

rosbags = pytest.importorskip("rosbags.typesys")
TS = {d: rosbags.get_typestore(getattr(rosbags.Stores, f"ROS2_{d.upper()}")) for d in ("humble", "jazzy")}
T = TS["jazzy"].types

TWISTS = [((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), ((0.25, -0.5, 1e-9), (0.0, 0.0, -1.56)), ((3.9, 0.0, 0.0), (math.pi, -math.e, 2.5e6))]


def header(stamp_ns: int, frame: str) -> object:
    return T["std_msgs/msg/Header"](T["builtin_interfaces/msg/Time"](stamp_ns // 10**9, stamp_ns % 10**9), frame)


def twist(linear, angular) -> object:
    V = T["geometry_msgs/msg/Vector3"]
    return T[TWIST](V(*linear), V(*angular))


def reference(message: object, typename: str, distro: str = "jazzy") -> bytes:
    return bytes(TS[distro].serialize_cdr(message, typename))


@pytest.mark.parametrize("linear,angular", TWISTS)
@pytest.mark.parametrize("distro", ["humble", "jazzy"])
def test_twist_is_rosbags_cdr_little_endian(linear, angular, distro) -> None:
    data = encode_twist(linear, angular, distro=distro)
    assert data == reference(twist(linear, angular), TWIST, distro)
    assert data[:4] == b"\x00\x01\x00\x00" and len(data) == 4 + 6 * 8


@pytest.mark.parametrize("linear,angular", TWISTS)
@pytest.mark.parametrize("stamp_ns,frame", [(0, ""), (1_700_000_000_123_456_789, "tool0"), (5, "base_link")])
def test_twist_stamped_carries_stamp_and_frame(linear, angular, stamp_ns, frame) -> None:
    data = encode_twist_stamped(linear, angular, stamp_ns=stamp_ns, frame_id=frame)
    expected = T[TWIST_STAMPED](header(stamp_ns, frame), twist(linear, angular))
    assert data == reference(expected, TWIST_STAMPED)
    back = TS["jazzy"].deserialize_cdr(data, TWIST_STAMPED)
    assert back.header.frame_id == frame and back.header.stamp.sec * 10**9 + back.header.stamp.nanosec == stamp_ns


def test_odometry_and_joy_encoders_match_rosbags() -> None:
    pose = Pose.from_rpy(1.5, -2.0, 0.0, yaw=0.75)
    odom = Odometry(
        stamp_ns=42_000_000_007, frame_id="odom", child_frame_id="base_link", pose=pose, linear=(0.3, 0, 0), angular=(0, 0, 0.2)
    )
    P, Q, V = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]
    expected = T[ODOMETRY](
        header(42_000_000_007, "odom"),
        "base_link",
        T["geometry_msgs/msg/PoseWithCovariance"](
            T["geometry_msgs/msg/Pose"](P(1.5, -2.0, 0.0), Q(pose.qx, pose.qy, pose.qz, pose.qw)), np.zeros(36)
        ),
        T["geometry_msgs/msg/TwistWithCovariance"](T[TWIST](V(0.3, 0, 0), V(0, 0, 0.2)), np.zeros(36)),
    )
    assert encode_odometry(odom) == reference(expected, ODOMETRY)
    joy = T[JOY](header(9, "snp"), np.array([-0.42], dtype=np.float32), np.array([1, 0], dtype=np.int32))
    assert encode_joy([-0.42], [1, 0], stamp_ns=9, frame_id="snp") == reference(joy, JOY)


def test_decoders_read_rosbags_payloads() -> None:
    q = quaternion_from_rpy(0.1, -0.2, 2.5)
    P, Q = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"]
    pose_msg = T["geometry_msgs/msg/Pose"](P(0.4, -0.1, 0.9), Q(*q))
    ps = decode_pose_stamped(reference(T[POSE_STAMPED](header(3_000_000_001, "world"), pose_msg), POSE_STAMPED))
    assert (ps.stamp_ns, ps.frame_id, ps.pose.x, ps.pose.y, ps.pose.z) == (3_000_000_001, "world", 0.4, -0.1, 0.9)
    assert ps.pose.rpy == pytest.approx((0.1, -0.2, 2.5))

    js_msg = T[JOINT_STATE](header(7, ""), ["j1", "j2"], np.array([0.5, -1.0]), np.array([0.1, 0.0]), np.array([], dtype=np.float64))
    js = decode_joint_state(reference(js_msg, JOINT_STATE))
    assert (js.names, js.positions, js.velocities, js.efforts) == (("j1", "j2"), (0.5, -1.0), (0.1, 0.0), ())

    V = T["geometry_msgs/msg/Vector3"]
    odom_msg = T[ODOMETRY](
        header(11, "odom"),
        "base_link",
        T["geometry_msgs/msg/PoseWithCovariance"](pose_msg, np.arange(36, dtype=np.float64)),
        T["geometry_msgs/msg/TwistWithCovariance"](T[TWIST](V(0.2, 0, 0), V(0, 0, -0.3)), np.zeros(36)),
    )
    odom = decode_odometry(reference(odom_msg, ODOMETRY))
    assert (odom.frame_id, odom.child_frame_id, odom.linear, odom.angular) == ("odom", "base_link", (0.2, 0, 0), (0, 0, -0.3))
    assert odom.pose.yaw == pytest.approx(2.5)


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (0.3, -0.7, 3.0), (-2.0, 1.2, -1.0)])
def test_rpy_round_trips_and_matches_a_rotation_matrix(rpy) -> None:
    q = quaternion_from_rpy(*rpy)
    assert rpy_from_quaternion(*q) == pytest.approx(rpy)
    x, y, z, w = q
    from_q = np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )
    r, p, yaw = rpy
    rx = np.array([[1, 0, 0], [0, math.cos(r), -math.sin(r)], [0, math.sin(r), math.cos(r)]])
    ry = np.array([[math.cos(p), 0, math.sin(p)], [0, 1, 0], [-math.sin(p), 0, math.cos(p)]])
    rz = np.array([[math.cos(yaw), -math.sin(yaw), 0], [math.sin(yaw), math.cos(yaw), 0], [0, 0, 1]])
    np.testing.assert_allclose(from_q, rz @ ry @ rx, atol=1e-12)


def test_bad_payloads_and_values_are_clear_errors() -> None:
    with pytest.raises(CdrError, match="encapsulation header"):
        decode_odometry(b"\x7b\x22x\x22:1}")
    with pytest.raises(CdrError, match="does not decode"):
        decode_odometry(encode_twist((1, 0, 0)))
    with pytest.raises(ValueError, match="non-finite"):
        encode_twist((float("nan"), 0.0, 0.0))
    with pytest.raises(ValueError, match="3 components"):
        encode_twist((1.0, 0.0))
    with pytest.raises(ValueError, match="stamp"):
        encode_twist_stamped(stamp_ns=-1, frame_id="x")


def test_without_rosbags_the_error_says_what_to_install(monkeypatch) -> None:
    import sys

    from teleassist.ros2 import Ros2Unavailable
    from teleassist.ros2.typestore import typestore

    typestore.cache_clear()
    monkeypatch.setitem(sys.modules, "rosbags.typesys", None)
    try:
        with pytest.raises(Ros2Unavailable, match=r"teleassist\[ros2\]"):
            encode_twist((0.1, 0, 0))
    finally:
        typestore.cache_clear()
