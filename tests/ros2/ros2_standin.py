"""A ROS 2 stand-in for tests: what an rmw_zenoh node does on the wire, written from the documented formats with rosbags alone.

Nothing here imports :mod:`teleassist.ros2`: the keys are the design
document's format strings filled in by hand, the payloads come from rosbags'
serializer and deserializer, and the attachment from Zenoh's own
serialization, so a test that passes through it checks teleassist against
independent code.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass

import numpy as np
import zenoh
from rosbags.typesys import Stores, get_typestore
from zenoh.ext import Int64, z_deserialize, z_serialize

JAZZY = get_typestore(Stores.ROS2_JAZZY)


def rmw_zenoh_key(topic: str, typename: str, domain_id: int = 0) -> str:
    """``<domain>/<topic without />/<pkg>::msg::dds_::<Type>_/<RIHS01 hash>``, straight from the design document's format."""
    package, _, name = typename.split("/")
    return f"{domain_id}/{topic.lstrip('/')}/{package}::msg::dds_::{name}_/{JAZZY.hash_rihs01(typename)}"


@dataclass
class Sample:
    message: object
    """The rosbags dataclass the payload decodes to."""
    payload: bytes
    sequence_number: int | None
    source_timestamp_ns: int | None
    gid: bytes | None


class Ros2Subscriber:
    """A subscription of one ROS 2 topic and type on the rmw_zenoh key; :meth:`next` waits (bounded) for a sample and decodes it."""

    def __init__(self, session: zenoh.Session, topic: str, typename: str) -> None:
        self.typename = typename
        self.key = rmw_zenoh_key(topic, typename)
        self._sub = session.declare_subscriber(self.key, zenoh.handlers.FifoChannel(64))

    def next(self, timeout_s: float = 5.0) -> Sample:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            s = self._sub.try_recv()
            if s is None:
                time.sleep(0.005)
                continue
            payload = s.payload.to_bytes()
            seq = ts = gid = None
            if s.attachment is not None:
                seq, ts, gid = z_deserialize(tuple[Int64, Int64, bytes], s.attachment)
            return Sample(JAZZY.deserialize_cdr(payload, self.typename), payload, seq, ts, gid)
        raise TimeoutError(f"no sample on {self.key} within {timeout_s} s")

    def close(self) -> None:
        self._sub.undeclare()


class FakeOdometry:
    """A robot's odometry publisher: rosbags-serialized ``nav_msgs/msg/Odometry`` on the rmw_zenoh key, with an attachment."""

    TYPE = "nav_msgs/msg/Odometry"

    def __init__(self, session: zenoh.Session, topic: str = "/odom", gid: bytes = bytes(range(16))) -> None:
        self.key = rmw_zenoh_key(topic, self.TYPE)
        self._pub = session.declare_publisher(self.key)
        self.gid, self.seq = gid, 0

    def message(self, x: float, y: float, qz: float, qw: float, vx: float, wz: float, stamp_ns: int) -> object:
        t = JAZZY.types
        V, Cov = t["geometry_msgs/msg/Vector3"], np.zeros(36)
        return t[self.TYPE](
            header=t["std_msgs/msg/Header"](
                stamp=t["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id="odom"
            ),
            child_frame_id="base_link",
            pose=t["geometry_msgs/msg/PoseWithCovariance"](
                pose=t["geometry_msgs/msg/Pose"](
                    position=t["geometry_msgs/msg/Point"](x, y, 0.0), orientation=t["geometry_msgs/msg/Quaternion"](0.0, 0.0, qz, qw)
                ),
                covariance=Cov,
            ),
            twist=t["geometry_msgs/msg/TwistWithCovariance"](
                twist=t["geometry_msgs/msg/Twist"](V(vx, 0.0, 0.0), V(0.0, 0.0, wz)), covariance=Cov.copy()
            ),
        )

    def matched(self) -> bool:
        return bool(self._pub.matching_status.matching)

    def publish(self, message: object) -> None:
        self.seq += 1
        attachment = z_serialize((Int64(self.seq), Int64(time.time_ns()), self.gid))
        self._pub.put(bytes(JAZZY.serialize_cdr(message, self.TYPE)), attachment=attachment)

    def close(self) -> None:
        self._pub.undeclare()


class StandInBase:
    """A holonomic base that does what rmw_zenoh's /cmd_vel subscribers do: decodes each Twist with rosbags and follows it.

    The pose integrates the last twist received over the time until the next one
    (x, y in the odometry frame, yaw about z). A thread publishes the pose as
    ``nav_msgs/msg/Odometry`` on the rmw_zenoh key every ``period_s``. Every
    twist is kept with its receive time, sequence number and gid.
    """

    def __init__(self, session: zenoh.Session, *, cmd_topic: str = "/cmd_vel", odom_topic: str = "/odom", period_s: float = 0.01) -> None:
        self.key = rmw_zenoh_key(cmd_topic, "geometry_msgs/msg/Twist")
        self.odom = FakeOdometry(session, odom_topic)
        self.twists: list[tuple[int, tuple[float, float, float], int | None]] = []
        """(receive ns, (vx, vy, wz), sequence number) of every twist."""
        self.poses: list[tuple[int, tuple[float, float, float]]] = []
        """(ns, (x, y, yaw)) of every odometry sample published."""
        self._lock = threading.Lock()
        self._pose = [3.0, -2.0, 0.4]
        self._twist = (0.0, 0.0, 0.0)
        self._since = time.time_ns()
        self._sub = session.declare_subscriber(self.key, self._on_twist)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._publish, args=(period_s,), daemon=True)
        self._thread.start()

    def _advance(self, now: int) -> None:
        dt = (now - self._since) / 1e9
        vx, vy, wz = self._twist
        self._pose[0] += vx * dt
        self._pose[1] += vy * dt
        self._pose[2] += wz * dt
        self._since = now

    def _on_twist(self, sample: zenoh.Sample) -> None:
        now = time.time_ns()
        msg = JAZZY.deserialize_cdr(sample.payload.to_bytes(), "geometry_msgs/msg/Twist")
        seq = z_deserialize(tuple[Int64, Int64, bytes], sample.attachment)[0] if sample.attachment is not None else None
        with self._lock:
            self._advance(now)
            self._twist = (msg.linear.x, msg.linear.y, msg.angular.z)
            self.twists.append((now, self._twist, seq))

    def _publish(self, period_s: float) -> None:
        while not self._stop.wait(period_s):
            now = time.time_ns()
            with self._lock:
                self._advance(now)
                x, y, yaw = self._pose
                self.poses.append((now, (x, y, yaw)))
            self.odom.publish(self.odom.message(x, y, math.sin(yaw / 2), math.cos(yaw / 2), self._twist[0], self._twist[2], now))

    def pose_at(self, t_ns: int) -> tuple[float, float, float]:
        """The last published pose at or before ``t_ns``."""
        with self._lock:
            return next((p for t, p in reversed(self.poses) if t <= t_ns), self.poses[0][1] if self.poses else tuple(self._pose))  # type: ignore[return-value]

    def twists_after(self, t_ns: int) -> list[tuple[int, tuple[float, float, float], int | None]]:
        with self._lock:
            return [t for t in self.twists if t[0] >= t_ns]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self._sub.undeclare()
        self.odom.close()
