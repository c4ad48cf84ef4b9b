"""The ros2 robot without a bus: its puts equal rosbags' bytes on the documented keys, its tokens the documented format, and it stops safely."""

from __future__ import annotations

import hashlib
import math
from typing import Any

import numpy as np
import pytest
from ros2_standin import JAZZY, rmw_zenoh_key
from zenoh import ZBytes
from zenoh.ext import Int64, z_deserialize

from teleassist.errors import ConfigError
from teleassist.plugins import NO_INPUT, RobotInput, load_interface, load_robot
from teleassist.runtime.config import DeploymentConfig
from teleassist.services.interfaces import SessionRobot
from teleassist.services.simulator.config import SimulatorConfig
from teleassist.services.simulator.factory import build_simulator
from teleassist.services.simulator.schedule import ScheduleConfig
from teleassist.task import make_trial

ZID = "0123456789abcdef0123456789abcdef"
T0 = 1_700_000_000_000_000_000
MS = 1_000_000
TRIAL = make_trial(turns=1, corner="bottom_right", direction="x", start_mode="t", turn_corner=1)
SNP = load_interface("sip_and_puff")


def robot(**config: Any) -> Any:
    loaded = SessionRobot.load("ros2", config)
    mapping = loaded.plugin.mapping(interface=SNP, config=loaded.config)
    return loaded.plugin.open(config=loaded.config, mapping=mapping, dt=0.01)


def odometry(x: float, y: float, yaw: float, stamp_ns: int = 0) -> bytes:
    t = JAZZY.types
    V, cov = t["geometry_msgs/msg/Vector3"], np.zeros(36)
    msg = t["nav_msgs/msg/Odometry"](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id="odom"
        ),
        child_frame_id="base_link",
        pose=t["geometry_msgs/msg/PoseWithCovariance"](
            pose=t["geometry_msgs/msg/Pose"](
                position=t["geometry_msgs/msg/Point"](x, y, 0.0),
                orientation=t["geometry_msgs/msg/Quaternion"](0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)),
            ),
            covariance=cov,
        ),
        twist=t["geometry_msgs/msg/TwistWithCovariance"](twist=t["geometry_msgs/msg/Twist"](V(0, 0, 0), V(0, 0, 0)), covariance=cov.copy()),
    )
    return bytes(JAZZY.serialize_cdr(msg, "nav_msgs/msg/Odometry"))


def optimal_input(r: Any, event_id: int) -> RobotInput:
    """The input of the interface action that f maps a* onto in the robot's mode."""
    msg = r.message("t")
    label = r.mapping.phi(msg.mode, msg.optimal_action)
    return RobotInput(phi=r.mapping.interface.actions.index(label), event_id=event_id)


def started(r: Any, at: tuple[float, float, float] = (3.0, -2.0, 0.4)) -> int:
    """Begin the trial with the robot measured at ``at``; returns the clock."""
    r.receive(r.state_key, odometry(*at), t_ns=T0)
    r.begin(TRIAL)
    return T0


def drive_until_moving(r: Any, t: int) -> int:
    """Switch to the first segment's mode (one blow, ended), then hold its motion for one step; returns the clock."""
    r.step(optimal_input(r, 1), dt=0.01, t_ns=t)
    r.step(RobotInput(phi=NO_INPUT, event_id=1, end=True), dt=0.01, t_ns=t + 10 * MS)
    r.receive(r.state_key, odometry(3.0, -2.0, 0.4), t_ns=t + 15 * MS)
    r.step(optimal_input(r, 2), dt=0.01, t_ns=t + 20 * MS)
    return t + 20 * MS


def twist_of(payload: bytes, typename: str = "geometry_msgs/msg/Twist") -> tuple[float, ...]:
    msg = JAZZY.deserialize_cdr(payload, typename)
    twist = msg.twist if typename.endswith("Stamped") else msg
    return (twist.linear.x, twist.linear.y, twist.linear.z, twist.angular.x, twist.angular.y, twist.angular.z)


def test_every_twist_equals_rosbags_bytes_on_the_rmw_zenoh_key_with_its_attachment() -> None:
    r = robot(linear_speed=0.5)
    wiring = r.wiring(zid=ZID)
    t = drive_until_moving(r, started(r))
    puts = r.outbox()
    assert puts and all(p.key == rmw_zenoh_key("/cmd_vel", "geometry_msgs/msg/Twist") for p in puts)
    moving = puts[-1]
    T = JAZZY.types
    V = T["geometry_msgs/msg/Vector3"]
    vx, vy, _, _, _, wz = twist_of(moving.payload)
    assert abs(vx) == 0.5 and vy == 0.0 and wz == 0.0  # the first segment runs along x at full speed
    assert moving.payload == bytes(
        JAZZY.serialize_cdr(T["geometry_msgs/msg/Twist"](V(vx, 0.0, 0.0), V(0.0, 0.0, 0.0)), "geometry_msgs/msg/Twist")
    )
    seq, stamp, gid = z_deserialize(tuple[Int64, Int64, bytes], ZBytes(moving.attachment))
    assert (seq, stamp) == (1, t) and len(gid) == 16
    publisher = next(tok for tok in wiring.tokens if "/MP/" in tok)
    assert gid == hashlib.sha256(publisher.encode()).digest()[:16]  # stable per publisher, from its token


def test_liveliness_tokens_follow_the_design_document() -> None:
    r = robot(namespace="/chair", node="teleassist_robot", domain_id=3)
    wiring = r.wiring(zid=ZID)
    hashes = {t: JAZZY.hash_rihs01(t) for t in ("geometry_msgs/msg/Twist", "nav_msgs/msg/Odometry")}
    assert wiring.tokens == (
        f"@ros2_lv/3/{ZID}/0/0/NN/%/%chair/teleassist_robot",
        f"@ros2_lv/3/{ZID}/0/1/MP/%/%chair/teleassist_robot/%cmd_vel/geometry_msgs::msg::dds_::Twist_/{hashes['geometry_msgs/msg/Twist']}/::,10:,:,:,,",
        f"@ros2_lv/3/{ZID}/0/2/MS/%/%chair/teleassist_robot/%odom/nav_msgs::msg::dds_::Odometry_/{hashes['nav_msgs/msg/Odometry']}/::,10:,:,:,,",
    )
    assert wiring.subscriptions == (f"3/odom/nav_msgs::msg::dds_::Odometry_/{hashes['nav_msgs/msg/Odometry']}",)


def test_twist_stamped_for_moveit_servo_carries_the_frame_and_the_command_time() -> None:
    r = robot(command_type="twist_stamped", command_topic="/servo_node/delta_twist_cmds", frame_id="tool0")
    t = drive_until_moving(r, started(r))
    put = r.outbox()[-1]
    assert put.key == rmw_zenoh_key("/servo_node/delta_twist_cmds", "geometry_msgs/msg/TwistStamped")
    msg = JAZZY.deserialize_cdr(put.payload, "geometry_msgs/msg/TwistStamped")
    assert msg.header.frame_id == "tool0" and msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == t
    T = JAZZY.types
    V = T["geometry_msgs/msg/Vector3"]
    lin, ang = msg.twist.linear, msg.twist.angular
    expected = T["geometry_msgs/msg/TwistStamped"](msg.header, T["geometry_msgs/msg/Twist"](V(lin.x, lin.y, lin.z), V(ang.x, ang.y, ang.z)))
    assert put.payload == bytes(JAZZY.serialize_cdr(expected, "geometry_msgs/msg/TwistStamped"))


def test_the_bridge_keys_are_the_topic_names_without_tokens_or_attachments() -> None:
    r = robot(keys="bridge", bridge_namespace="/robot1")
    wiring = r.wiring(zid=ZID)
    assert wiring.tokens == () and wiring.subscriptions == ("robot1/odom",)
    drive_until_moving(r, started(r))
    assert {(p.key, p.attachment) for p in r.outbox()} == {("robot1/cmd_vel", None)}


def test_a_stop_sends_one_zero_twist_and_then_nothing() -> None:
    r = robot()
    t = drive_until_moving(r, started(r))
    r.outbox()
    r.stop(t_ns=t + MS)
    (zero,) = r.outbox()
    assert twist_of(zero.payload) == (0.0,) * 6
    for k in range(1, 50):  # the robot idles on: nothing more goes out, so the robot's own command timeout takes over
        r.receive(r.state_key, odometry(3.0, -2.0, 0.4), t_ns=t + k * 10 * MS)
        r.step(RobotInput(), dt=0.01, t_ns=t + k * 10 * MS)
    assert r.outbox() == []
    r.stop(t_ns=t + 600 * MS)
    assert r.outbox() == []  # a stop of a robot already told to stand still sends nothing


def test_a_held_motion_is_sent_on_change_and_every_publish_s_and_its_release_is_one_zero() -> None:
    r = robot(publish_s=0.05, linear_speed=0.1)
    t = drive_until_moving(r, started(r))
    r.outbox()
    held = optimal_input(r, 2)
    sent = []
    for k in range(1, 21):
        now = t + k * 10 * MS
        r.receive(r.state_key, odometry(3.0 - 0.001 * k, -2.0, 0.4), t_ns=now)
        r.step(held, dt=0.01, t_ns=now)
        sent += [(now, p) for p in r.outbox()]
    assert [(now - t) // MS for now, _ in sent] == [50, 100, 150, 200]
    r.step(RobotInput(phi=NO_INPUT, event_id=2, end=True), dt=0.01, t_ns=t + 210 * MS)
    (release,) = r.outbox()
    assert twist_of(release.payload) == (0.0,) * 6


@pytest.mark.parametrize("approach_s", [0.1, 0.0])
def test_near_a_waypoint_the_command_slows_so_a_late_stop_overshoots_by_little(approach_s: float) -> None:
    """A base that follows every twist at once, measured every step: holding the motion as long as ``time_to_next_s``
    says brings it onto the waypoint, and the last moving twist is slow (full speed with ``approach_s = 0``)."""
    r = robot(linear_speed=5.0, approach_s=approach_s)
    t = drive_until_moving(r, started(r))
    held, x, vx = optimal_input(r, 2), 3.0, twist_of(r.outbox()[-1].payload)[0]
    hold_s, speeds = r.message("t").time_to_next_s, []
    for k in range(1, 1000):
        x += vx * 0.01
        r.receive(r.state_key, odometry(x, -2.0, 0.4), t_ns=t + k * 10 * MS)
        r.step(held, dt=0.01, t_ns=t + k * 10 * MS)
        for put in r.outbox():
            vx = twist_of(put.payload)[0]
            speeds.append(abs(vx))
        if vx == 0.0:
            break
    waypoint = TRIAL.waypoints[1][0] - TRIAL.start[0]
    assert abs((x - 3.0) - waypoint) <= 0.01 + 0.05 * 0.01  # within the tolerance, and one step's travel at the last speed
    assert k * 0.01 <= hold_s + 0.011  # the user who holds as long as the state says reaches it
    last = next(v for v in reversed(speeds) if v > 0.0)
    if approach_s:
        assert last <= 0.2 and sorted(speeds[-10:-1], reverse=True) == speeds[-10:-1]  # slowing down: 50 ms late, 0.01 further
    else:
        assert last == 5.0  # full speed until the waypoint: 50 ms late, 0.25 further


def test_without_a_fresh_state_it_does_not_move() -> None:
    r = robot()
    r.begin(TRIAL)  # no odometry yet
    for k in range(5):
        r.step(RobotInput(phi=2, event_id=1), dt=0.01, t_ns=T0 + k * 10 * MS)
    assert r.outbox() == [] and r.stale_steps == 5 and not r.message().optimal_known
    r.receive(r.state_key, odometry(0.0, 0.0, 0.0), t_ns=T0)
    r.step(RobotInput(), dt=0.01, t_ns=T0 + 600 * MS)  # the state is 600 ms old by now: over the 0.5 s limit
    assert not r.message().optimal_known and r.stale_steps == 6


def test_the_task_frame_is_anchored_where_the_robot_stands_when_the_trial_starts() -> None:
    r = robot()
    t = started(r, at=(3.0, -2.0, 0.4))
    r.receive(r.state_key, odometry(3.5, -1.25, 0.4 + math.pi / 4), t_ns=t + 5 * MS)
    r.step(RobotInput(), dt=0.01, t_ns=t + 10 * MS)
    msg = r.message("t")
    assert (msg.x, msg.y, msg.theta) == pytest.approx((TRIAL.start[0] + 0.5, TRIAL.start[1] + 0.75, math.pi / 4))
    assert msg.robot == "ros2" and msg.optimal_known and msg.optimal_action == "mode_r"


def test_garbage_on_the_state_topic_is_counted_and_changes_nothing() -> None:
    r = robot()
    t = started(r)
    before = r.message("t")
    for bad in (b"", b"\x00\x01\x00\x00", b"\x07" * 40, odometry(1.0, 2.0, 0.0)[:-8]):
        r.receive(r.state_key, bad, t_ns=t)
    r.receive("0/elsewhere", odometry(0.0, 0.0, 0.0), t_ns=t)
    nan = odometry(float("nan"), 0.0, 0.0)
    r.receive(r.state_key, nan, t_ns=t)
    assert r.rejected == 6
    r.step(RobotInput(), dt=0.01, t_ns=t + 10 * MS)
    assert (r.message("t").x, r.message("t").y) == (before.x, before.y)


def test_without_a_state_topic_a_star_is_unknown_and_assistance_that_needs_it_is_refused_at_start() -> None:
    r = robot(state_topic="")
    r.begin(TRIAL)
    msg = r.message("t")
    assert (msg.optimal_known, msg.optimal_action, msg.action_costs) == (False, "", [])
    cfg = SimulatorConfig(robot="ros2", clock="wall", robot_config={"state_topic": ""})
    with pytest.raises(ConfigError, match=r"no state input, so a\* is unknown and conditions filter, corrective cannot assist"):
        build_simulator(cfg, DeploymentConfig())
    only_none = SimulatorConfig(robot="ros2", clock="wall", robot_config={"state_topic": ""}, schedule=ScheduleConfig(conditions=["none"]))
    assert not build_simulator(only_none, DeploymentConfig()).robot.knows
    with pytest.raises(ConfigError, match='runs on the wall clock; set clock = "wall"'):
        build_simulator(SimulatorConfig(robot="ros2"), DeploymentConfig())


def test_the_ros2_robot_runs_the_arm_task_with_twist_stamped() -> None:
    loaded = load_robot("ros2")
    cfg = loaded.config({"task": "arm6", "command_type": "twist_stamped", "state_type": "pose_stamped", "state_topic": "/ee_pose"})
    mapping = loaded.mapping(interface=SNP, config=cfg)
    assert mapping.task.name == "arm6" and loaded.trial_type_of(config=cfg).__name__ == "ArmTrial"
    (trial,) = loaded.trials(n=1, seed=3, time_limit_s=60.0, config=cfg)
    assert loaded.decode_trial(trial.to_json(), config=cfg) == trial


def pose_stamped(pose: tuple[float, float, float, float, float, float], stamp_ns: int = 0) -> bytes:
    from teleassist.ros2 import quaternion_from_rpy

    t = JAZZY.types
    msg = t["geometry_msgs/msg/PoseStamped"](
        header=t["std_msgs/msg/Header"](
            stamp=t["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9), frame_id="base"
        ),
        pose=t["geometry_msgs/msg/Pose"](
            position=t["geometry_msgs/msg/Point"](*pose[:3]), orientation=t["geometry_msgs/msg/Quaternion"](*quaternion_from_rpy(*pose[3:]))
        ),
    )
    return bytes(JAZZY.serialize_cdr(msg, "geometry_msgs/msg/PoseStamped"))


def test_an_arm_on_moveit_servo_gets_the_mode_s_axis_as_a_twist_stamped_from_its_measured_pose() -> None:
    loaded = SessionRobot.load(
        "ros2",
        {
            "task": "arm6",
            "command_type": "twist_stamped",
            "command_topic": "/servo_node/delta_twist_cmds",
            "state_topic": "/ee_pose",
            "state_type": "pose_stamped",
            "frame_id": "base",
            "angular_speed": 0.4,
        },
    )
    mapping = loaded.plugin.mapping(interface=SNP, config=loaded.config)
    r = loaded.plugin.open(config=loaded.config, mapping=mapping, dt=0.01)
    (trial,) = loaded.plugin.trials(n=1, seed=5, time_limit_s=60.0, config=loaded.config)
    here = (0.4, 0.1, 0.3, 0.2, -0.1, 1.0)
    r.receive(r.state_key, pose_stamped(here), t_ns=T0)
    r.begin(trial)
    t, event = T0, 0
    while True:  # switch modes as a* says until a* is a motion
        msg = r.message("t")
        if msg.optimal_action not in mapping.task.mode_switches:
            break
        event += 1
        t += 10 * MS
        r.receive(r.state_key, pose_stamped(here), t_ns=t)
        r.step(optimal_input(r, event), dt=0.01, t_ns=t)
        r.step(RobotInput(phi=NO_INPUT, event_id=event, end=True), dt=0.01, t_ns=t + MS)
    assert msg.robot == "ros2" and msg.optimal_known and (msg.x, msg.y, msg.z) == pytest.approx(trial.start[:3])
    axis = mapping.task.modes.index(msg.mode)  # one degree per mode: the mode's index is the pose axis
    t += 10 * MS
    r.receive(r.state_key, pose_stamped(here), t_ns=t)
    r.outbox()
    r.step(optimal_input(r, event + 1), dt=0.01, t_ns=t)
    (put,) = r.outbox()
    twist = twist_of(put.payload, "geometry_msgs/msg/TwistStamped")
    speed = 0.3 if axis < 3 else 0.4  # this robot's linear (its default) and angular speed
    assert [i for i, v in enumerate(twist) if v != 0.0] == [axis] and abs(twist[axis]) == pytest.approx(speed)
    assert JAZZY.deserialize_cdr(put.payload, "geometry_msgs/msg/TwistStamped").header.frame_id == "base"
