"""The ros2 robot live: how soon a killed policy's robot gets its zero twist, and how close the stand-in base ends to each goal.

Runs the session of ``tests/ros2/test_ros2_live.py`` once (``teleassist up``,
every service a process, the ``ros2`` robot on the wall clock, three trials
under none, filter and corrective against the test's ROS 2 stand-in base, which
decodes each Twist with rosbags and publishes its odometry), then SIGKILLs
the policy in the middle of a motion. Prints, per trial, the stand-in's
final position error (Manhattan, task units, against the trial's goal
relative to its start) and heading error, and the time from the kill to the
first zero twist the stand-in received.

    .venv/bin/python benchmarks/ros2_robot.py
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "ros2"))
import msgspec
import test_ros2_live as live_session
from _common import bench_line

from teleassist.task import SUCCESS_DISTANCE, Trial


class _Temp:
    def mktemp(self, name: str) -> Path:
        return Path(tempfile.mkdtemp(prefix=name))


def main() -> int:
    run = live_session.live.__wrapped__(_Temp())  # the test's module fixture, driven by hand
    live = next(run)
    worst = 0.0
    for start, end in zip(live.starts, live.ends):
        trial = msgspec.json.decode(end.config, type=Trial)
        x0, y0, w0 = live.standin.pose_at(start.t_ns)
        x1, y1, w1 = live.standin.pose_at(end.t_ns + 200_000_000)
        error = abs((x1 - x0) - (trial.goal[0] - trial.start[0])) + abs((y1 - y0) - (trial.goal[1] - trial.start[1]))
        turn = math.atan2(math.sin(w1 - w0), math.cos(w1 - w0))
        heading = abs(turn - (trial.goal_orientation - trial.start_orientation))
        worst = max(worst, error)
        print(
            f"{end.condition:11} success {end.success}  time {end.time_s:6.2f} s  position error {error:.4f}  heading error {heading:.4f} rad"
        )
    assert live.zero_after_kill is not None
    waited_ms = (live.zero_after_kill[0] - live.kill_ns) / 1e6
    print(f"zero twist {waited_ms:.1f} ms after the policy was killed; {len(live.standin.twists)} twists received")
    print(bench_line("ros2_zero_twist_after_kill", "<= 200 ms", waited_ms, "ms", waited_ms / 200.0))
    print(bench_line("ros2_goal_error", f"<= {SUCCESS_DISTANCE} units", worst, "units", worst / SUCCESS_DISTANCE))
    for _ in run:  # stops the session
        pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
