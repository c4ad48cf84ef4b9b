"""A live session drives a ROS 2 stand-in robot over rmw_zenoh's keys: to the goal under every condition, and a zero twist when the policy dies.

``teleassist up`` runs every service as its own process with the robot
service hosting the ``ros2`` robot on the wall clock; the stand-in
(:class:`ros2_standin.StandInBase`) is independent code that decodes each
Twist with rosbags, follows it, and publishes its odometry. The session's
lake then goes out as MCAP and is read back with the ``mcap`` library (its
ROS 2 decoder too) and with rosbags.
"""

from __future__ import annotations

import math
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import msgspec
import pytest
import zenoh
from pipeline_helpers import collect, deployment_file
from ports import free_port
from ros2_standin import JAZZY, StandInBase

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.schemas import Stream, TrialEvent
from teleassist.task import SUCCESS_DISTANCE, Trial

pytestmark = pytest.mark.slow
WATCHDOG_MS = 200.0

SERVICES = """
[services.logger]
rotate_s = 1.0
[services.inference]
[services.policy]
[services.adapter]  # started before the simulator: on the wall clock its first trial starts with it, participant or not
source = "synthetic"
[services.adapter.synthetic]
seed = 11
attempts = 100  # Monte Carlo draws behind the user's stored p(phi_m|phi_i): 400 took seconds of the adapter's start
[services.simulator]
robot = "ros2"
clock = "wall"
repeat = true
inter_trial_s = 0.5
robot_config = { linear_speed = 5.0, angular_speed = 2.0 }  # 3 trials in ~30 s; approach_s keeps the stops as precise as at 2.5
[services.simulator.schedule]
conditions = ["none", "filter", "corrective"]
trials_per_block = 1
turns = [1]
seed = 3
time_limit_s = 60.0
"""


@dataclass
class Live:
    lake: Path
    session: str
    ends: list[TrialEvent]
    starts: list[TrialEvent]
    standin: StandInBase
    kill_ns: int = 0
    zero_after_kill: tuple[int, tuple[float, float, float], int | None] | None = None
    moving_at_kill: bool = False
    stop_ns: int = 0
    """When teleassist up was told to stop (SIGINT) in the middle of a motion."""
    after_stop: list[tuple[int, tuple[float, float, float], int | None]] = field(default_factory=list)
    """Every twist the robot got after that."""
    tokens: list[str] = field(default_factory=list)
    output: str = ""


def _follow(proc: subprocess.Popen[str], lines: list[str]) -> None:
    assert proc.stdout is not None
    for line in proc.stdout:
        lines.append(line)


@pytest.fixture(scope="module")
def live(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Live]:
    tmp = tmp_path_factory.mktemp("ros2-live")
    bus = BusConfig(rendezvous=f"tcp/127.0.0.1:{free_port()}")
    session = "ros2live"
    config = deployment_file(tmp, bus, session, SERVICES)
    env = {k: v for k, v in os.environ.items() if not k.startswith("TELEASSIST_")}
    with zenoh.open(bus.zenoh()) as ros, Node(service="probe", session=session, bus=bus) as probe:
        standin = StandInBase(ros)
        probe.subscribe(Stream.TRIAL)
        lines: list[str] = []
        proc = subprocess.Popen(
            [sys.executable, "-m", "teleassist", "up", "--config", str(config), "--log-dir", str(tmp / "logs")],
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
            cwd=tmp,
        )
        threading.Thread(target=_follow, args=(proc, lines), daemon=True).start()
        result = Live(tmp / "lake", session, [], [], standin)
        try:
            try:
                got = collect(probe, lambda ms: sum(isinstance(m, TrialEvent) and m.kind == "end" for m in ms) >= 3, timeout_s=150.0)
            except AssertionError as exc:  # what teleassist up said (a service that exits at start says so there)
                raise AssertionError(f"{exc}\n{''.join(lines)}") from None
            events = [m for m in got if isinstance(m, TrialEvent)]
            result.ends = [e for e in events if e.kind == "end"][:3]
            result.starts = [e for e in events if e.kind == "start"][:3]
            result.tokens = sorted(str(r.ok.key_expr) for r in ros.liveliness().get("@ros2_lv/0/**", timeout=2.0) if r.ok is not None)
            _kill_the_policy_while_moving(result, lines)
            _wait_moving(result.standin, time.time_ns())
            result.stop_ns = time.time_ns()
        finally:
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=60)
            time.sleep(0.2)  # anything still in flight arrives
            result.after_stop = standin.twists_after(result.stop_ns) if result.stop_ns else []
            standin.close()
        result.output = "".join(lines) + (out or "")
        assert proc.returncode == 0, result.output
        yield result


def _moving(twist: tuple[int, tuple[float, float, float], int | None]) -> bool:
    return any(v != 0.0 for v in twist[1])


def _wait_moving(standin: StandInBase, since: int) -> None:
    """Until the robot is moving (its last twist, received within 20 ms, is not zero)."""
    deadline = time.monotonic() + 90.0
    while time.monotonic() < deadline:
        twists = standin.twists_after(since)
        if twists and _moving(twists[-1]) and time.time_ns() - twists[-1][0] < 20_000_000:
            return
        time.sleep(0.005)
    raise AssertionError("the robot did not move again")


def _kill_the_policy_while_moving(live: Live, lines: list[str]) -> None:
    """SIGKILL the policy in the middle of a motion; note when, and the first zero twist the robot got after it."""
    pids = [int(p) for p in re.findall(r"\[up\] policy \(policy\) started, pid (\d+)", "".join(lines))]
    assert pids, "".join(lines)
    _wait_moving(live.standin, time.time_ns())
    live.kill_ns = time.time_ns()
    os.kill(pids[-1], signal.SIGKILL)
    live.moving_at_kill = _moving(live.standin.twists_after(0)[-1])
    assert wait_until(lambda: any(not _moving(t) for t in live.standin.twists_after(live.kill_ns)), 5.0)
    live.zero_after_kill = next(t for t in live.standin.twists_after(live.kill_ns) if not _moving(t))


def test_a_synthetic_session_drives_the_stand_in_robot_to_the_goal_under_every_condition(live: Live) -> None:
    assert [e.condition for e in live.ends] == ["none", "filter", "corrective"]
    assert all(e.success for e in live.ends), [(e.condition, e.final_distance, e.time_s) for e in live.ends]
    for start, end in zip(live.starts, live.ends):
        trial = msgspec.json.decode(end.config, type=Trial)
        x0, y0, yaw0 = live.standin.pose_at(start.t_ns)
        x1, y1, yaw1 = live.standin.pose_at(end.t_ns + 200_000_000)  # after its last zero twist, before the next trial starts
        dx, dy = trial.goal[0] - trial.start[0], trial.goal[1] - trial.start[1]
        assert abs((x1 - x0) - dx) + abs((y1 - y0) - dy) <= SUCCESS_DISTANCE, (end.condition, (x1 - x0, y1 - y0), (dx, dy))
        turn = math.atan2(math.sin(yaw1 - yaw0), math.cos(yaw1 - yaw0))
        assert abs(turn - (trial.goal_orientation - trial.start_orientation)) <= 0.05


def test_the_robot_gets_rmw_zenoh_twists_and_tokens(live: Live) -> None:
    seqs = [s for _, _, s in live.standin.twists if s is not None]
    assert len(seqs) == len(live.standin.twists) > 0 and seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    hashes = {t: JAZZY.hash_rihs01(t) for t in ("geometry_msgs/msg/Twist", "nav_msgs/msg/Odometry")}
    ours = [t for t in live.tokens if "/teleassist_robot" in t]
    kinds = sorted(t.split("/")[5] for t in ours)
    assert kinds == ["MP", "MS", "NN"], live.tokens
    assert any(
        t.endswith(f"/teleassist_robot/%cmd_vel/geometry_msgs::msg::dds_::Twist_/{hashes['geometry_msgs/msg/Twist']}/::,10:,:,:,,")
        for t in ours
    )
    assert any(
        t.endswith(f"/teleassist_robot/%odom/nav_msgs::msg::dds_::Odometry_/{hashes['nav_msgs/msg/Odometry']}/::,10:,:,:,,") for t in ours
    )


def test_a_zero_twist_reaches_the_robot_within_200_ms_of_the_policy_being_killed(live: Live) -> None:
    assert live.moving_at_kill and live.zero_after_kill is not None
    waited_ms = (live.zero_after_kill[0] - live.kill_ns) / 1e6
    assert waited_ms <= WATCHDOG_MS, f"zero twist {waited_ms:.0f} ms after the kill"


def test_the_sessions_mcap_reads_back_with_mcap_and_rosbags_channel_for_channel(live: Live, tmp_path: Path) -> None:
    from lake_export_check import check_mcap_against_lake

    counts = check_mcap_against_lake(live.lake, live.session, tmp_path)
    assert counts["/teleassist/cmd_vel"] == counts["/teleassist/odom"] > 0
    assert Counter({k: v for k, v in counts.items() if k.endswith("/joy")}) == Counter(
        {"/teleassist/sip_and_puff/joy": counts["/teleassist/sip_and_puff/joy"]}
    )


def test_a_stopped_teleassist_sends_one_zero_twist_and_then_nothing(live: Live) -> None:
    assert live.stop_ns and live.after_stop, "no twist after teleassist was stopped in the middle of a motion"
    assert not _moving(live.after_stop[-1])  # the robot's last word from teleassist is a zero twist; then nothing (it has exited)
