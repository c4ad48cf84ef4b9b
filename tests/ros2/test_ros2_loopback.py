"""Real Zenoh on loopback: teleassist's Twist reaches a ROS 2 stand-in on the rmw_zenoh key, and a fake robot's odometry decodes."""

from __future__ import annotations

import time

import pytest
import zenoh
from ros2_standin import FakeOdometry, Ros2Subscriber, rmw_zenoh_key

from teleassist.bus import BusConfig
from teleassist.ros2 import ODOMETRY, TWIST, Attachment, NodeName, PublisherStamp, data_key, decode_odometry, encode_twist, publisher_gid


@pytest.fixture
def sessions(bus: BusConfig):
    with zenoh.open(bus.zenoh()) as a, zenoh.open(bus.zenoh()) as b:
        yield a, b


def wait_for(check, timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if check():
            return True
        time.sleep(0.01)
    return False


def test_a_twist_put_on_the_rmw_zenoh_key_reaches_the_stand_in(sessions) -> None:
    host, ros = sessions
    sub = Ros2Subscriber(ros, "/cmd_vel", TWIST)
    node = NodeName(str(host.zid()), 0, "teleassist_robot")
    token = node.endpoint_token(1, "MP", "/cmd_vel", TWIST)
    declared = [host.liveliness().declare_token(node.token()), host.liveliness().declare_token(token)]
    pub = host.declare_publisher(data_key("/cmd_vel", TWIST))
    assert wait_for(lambda: pub.matching_status.matching)
    gid = publisher_gid(token)
    stamp = PublisherStamp(gid)
    pub.put(encode_twist((0.4, 0.0, 0.0), (0.0, 0.0, -0.8)), attachment=stamp.next(time.time_ns()))
    got = sub.next()
    assert (got.message.linear.x, got.message.linear.y, got.message.angular.z) == (0.4, 0.0, -0.8)
    assert (got.sequence_number, got.gid) == (1, gid)

    def tokens() -> list[str]:
        return sorted(str(r.ok.key_expr) for r in ros.liveliness().get("@ros2_lv/0/**", timeout=1.0) if r.ok is not None)

    assert wait_for(lambda: tokens() == sorted([node.token(), token]))
    for t in declared:
        t.undeclare()
    sub.close()


def test_a_fake_robots_odometry_decodes(sessions) -> None:
    robot, host = sessions
    odom = FakeOdometry(robot)
    sub = host.declare_subscriber(data_key("/odom", ODOMETRY), zenoh.handlers.FifoChannel(8))
    assert odom.key == rmw_zenoh_key("/odom", ODOMETRY) == data_key("/odom", ODOMETRY)
    assert wait_for(odom.matched)
    odom.publish(odom.message(x=1.25, y=-0.5, qz=0.7071067811865476, qw=0.7071067811865476, vx=0.3, wz=0.1, stamp_ns=5_000_000_123))
    sample = next(s for s in iter(lambda: sub.recv(), None))
    state = decode_odometry(sample.payload.to_bytes())
    assert (state.pose.x, state.pose.y, state.linear[0], state.angular[2], state.stamp_ns) == (1.25, -0.5, 0.3, 0.1, 5_000_000_123)
    assert abs(state.pose.yaw - 1.5707963267948966) < 1e-12
    assert Attachment.decode(sample.attachment.to_bytes()).sequence_number == 1
    odom.close()


def test_the_simulator_service_hands_the_robots_odometry_to_the_ros2_robot(bus, session_id, services, tmp_path) -> None:
    """The robot's own subscriptions reach it through the service: fresh odometry makes a* known, garbage is counted."""
    from pipeline_helpers import deployment
    from ros2_standin import StandInBase

    from teleassist.bus import Node
    from teleassist.schemas import RobotState, Stream

    dep = deployment(bus, session_id, tmp_path / "lake", {"simulator": {"robot": "ros2", "clock": "wall", "repeat": True}})
    with zenoh.open(bus.zenoh()) as ros, Node(service="probe", session=session_id, bus=bus) as probe:
        probe.subscribe(Stream.STATE)
        states = probe.events(tick_s=0.05)
        runner = services.start(dep, "simulator")
        standin = StandInBase(ros)
        try:
            deadline = time.monotonic() + 10.0
            known = False
            while not known and time.monotonic() < deadline:
                ev = next(states)
                known = isinstance(getattr(ev, "msg", None), RobotState) and ev.msg.optimal_known
            assert known, "no robot state with a* known: the odometry never reached the robot"
            garbage = ros.declare_publisher(standin.odom.key)
            garbage.put(b"\x07" * 40)
            assert wait_for(lambda: (runner.registry.get_sample_value("teleassist_robot_samples_rejected") or 0.0) >= 1.0)
            garbage.undeclare()
        finally:
            standin.close()
