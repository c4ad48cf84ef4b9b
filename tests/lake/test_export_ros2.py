"""`lake export --format mcap --ros2`: ROS 2-typed channels beside teleassist's own, read back with mcap and with rosbags."""

from __future__ import annotations

import math
import sys
from collections import Counter
from pathlib import Path

import pytest
from mcap.reader import make_reader

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "analysis"))
from lake_builder import LakeBuilder

from teleassist.cli import main
from teleassist.schemas import HeadArraySample, JoystickSample, RobotCommand, RobotState, SipPuffSample, Stream

pytest.importorskip("rosbags")
S = 1_000_000_000


@pytest.fixture
def lake(tmp_path: Path) -> Path:
    """Session s: 4 robot states, 3 commands, raw samples of a sip-and-puff (3), a joystick (2) and a head array (2)."""
    b = LakeBuilder(tmp_path / "lake")
    for k in range(4):
        b.add("s", RobotState(x=1.0 + k, y=2.0, theta=0.5 * k, vx=3.9 if k % 2 else 0.0, omega=-1.56 * (k == 3), mode="x"), S + k * 10**7)
    for k in range(3):
        b.add("s", RobotCommand(interface="snp", action="Soft Puff", event_id=k), S + k * 10**7 + 1, name="snp")
    for k in range(3):
        b.add("s", SipPuffSample(interface="snp", pressure=-0.1 * k, buttons=[k % 2, 0]), S + k * 10**7 + 2, origin_ns=S + k, name="snp")
    for k in range(2):
        b.add("s", JoystickSample(interface="stick-1", axes=[0.5, -0.25 * k], buttons=[1, k]), S + k * 10**7 + 3, name="stick-1")
        b.add("s", HeadArraySample(interface="ha", pads=[0.2, 0.0, 1.0], switch=bool(k), signal_ok=not k), S + k * 10**7 + 4, name="ha")
    return b.write()


def export(lake: Path, out: Path, *extra: str) -> int:
    return main(["lake", "export", "--lake", str(lake), "--session", "s", "--format", "mcap", "--out", str(out), *extra])


def channels(path: Path) -> tuple[dict[str, tuple[str, str, str]], Counter[str], str]:
    """topic → (schema name, schema encoding, message encoding); messages per topic; the header's profile."""
    with path.open("rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        header = r.get_header()
        assert summary is not None
        by_id = {c.id: c for c in summary.channels.values()}
        found = {
            c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].encoding, c.message_encoding) for c in by_id.values()
        }
        counts = Counter({by_id[i].topic: n for i, n in summary.statistics.channel_message_counts.items()})
    return found, counts, header.profile


def test_ros2_channels_sit_beside_teleassists_own_with_the_lakes_row_counts(lake: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "s.mcap"
    assert export(lake, out) == 0 and "29 messages" in capsys.readouterr().out  # 14 rows + 4 odom + 4 cmd_vel + 7 joy
    found, counts, profile = channels(out)
    ros = {
        "/teleassist/odom": ("nav_msgs/msg/Odometry", "ros2msg", "cdr"),
        "/teleassist/cmd_vel": ("geometry_msgs/msg/Twist", "ros2msg", "cdr"),
        "/teleassist/snp/joy": ("sensor_msgs/msg/Joy", "ros2msg", "cdr"),
        "/teleassist/stick_1/joy": ("sensor_msgs/msg/Joy", "ros2msg", "cdr"),
        "/teleassist/ha/joy": ("sensor_msgs/msg/Joy", "ros2msg", "cdr"),
    }
    own = {
        "/teleassist/s/state": ("teleassist.RobotState", "jsonschema", "json"),
        "/teleassist/s/command/snp": ("teleassist.RobotCommand", "jsonschema", "json"),
        "/teleassist/s/raw/snp/sip_puff_sample": ("teleassist.SipPuffSample", "jsonschema", "json"),
        "/teleassist/s/raw/stick-1/joystick_sample": ("teleassist.JoystickSample", "jsonschema", "json"),
        "/teleassist/s/raw/ha/head_array_sample": ("teleassist.HeadArraySample", "jsonschema", "json"),
    }
    assert found == {**ros, **own} and profile == ""
    rows = {Stream.STATE: 4, Stream.COMMAND: 3, "snp": 3, "stick-1": 2, "ha": 2}
    assert counts == {
        "/teleassist/odom": rows[Stream.STATE],
        "/teleassist/cmd_vel": rows[Stream.STATE],
        "/teleassist/s/state": rows[Stream.STATE],
        "/teleassist/s/command/snp": rows[Stream.COMMAND],
        "/teleassist/snp/joy": rows["snp"],
        "/teleassist/s/raw/snp/sip_puff_sample": rows["snp"],
        "/teleassist/stick_1/joy": rows["stick-1"],
        "/teleassist/s/raw/stick-1/joystick_sample": rows["stick-1"],
        "/teleassist/ha/joy": rows["ha"],
        "/teleassist/s/raw/ha/head_array_sample": rows["ha"],
    }


def test_only_and_off(lake: Path, tmp_path: Path, capsys) -> None:
    assert export(lake, tmp_path / "only.mcap", "--ros2", "only") == 0 and "15 messages" in capsys.readouterr().out
    found, _, profile = channels(tmp_path / "only.mcap")
    assert profile == "ros2" and {enc for _, _, enc in found.values()} == {"cdr"}
    assert export(lake, tmp_path / "off.mcap", "--ros2", "off") == 0 and "14 messages" in capsys.readouterr().out
    assert {enc for _, _, enc in channels(tmp_path / "off.mcap")[0].values()} == {"json"}


def test_rosbags_reads_the_ros2_channels_and_their_values(lake: Path, tmp_path: Path) -> None:
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    out = tmp_path / "only.mcap"
    assert export(lake, out, "--ros2", "only") == 0
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    with out.open("rb") as f:  # the schema data is ros2 bag's text: the definition plus its dependencies, as rosbags generates it
        summary = make_reader(f).get_summary()
        assert {s.name: s.data.decode() for s in summary.schemas.values()} == {
            t: jazzy.generate_msgdef(t, ros_version=2)[0]
            for t in ("nav_msgs/msg/Odometry", "geometry_msgs/msg/Twist", "sensor_msgs/msg/Joy")
        }
    with AnyReader([out]) as reader:  # rosbags' own types from the file's schemas, not teleassist's
        got: dict[str, list] = {}
        for connection, _, raw in reader.messages():
            got.setdefault(connection.topic, []).append(reader.deserialize(raw, connection.msgtype))
    odom, twist = got["/teleassist/odom"], got["/teleassist/cmd_vel"]
    assert [o.pose.pose.position.x for o in odom] == [1.0, 2.0, 3.0, 4.0] and odom[0].child_frame_id == "base_link"
    q = odom[3].pose.pose.orientation
    assert math.isclose(math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y**2 + q.z**2)), 1.5)
    assert [(t.linear.x, t.angular.z) for t in twist] == [(0.0, 0.0), (3.9, 0.0), (0.0, 0.0), (3.9, -1.56)]
    snp = got["/teleassist/snp/joy"]
    assert [a for j in snp for a in j.axes] == pytest.approx([0.0, -0.1, -0.2]) and [list(j.buttons) for j in snp] == [
        [0, 0],
        [1, 0],
        [0, 0],
    ]
    assert snp[1].header.stamp.sec == 1 and snp[1].header.stamp.nanosec == 1 and snp[1].header.frame_id == "snp"
    head = got["/teleassist/ha/joy"]
    assert [a for j in head for a in j.axes] == pytest.approx([0.2, 0.0, 1.0] * 2) and [list(j.buttons) for j in head] == [[0, 1], [1, 0]]
    assert [list(j.axes) for j in got["/teleassist/stick_1/joy"]] == [[0.5, 0.0], [0.5, -0.25]]


def test_a_bad_ros2_choice_is_a_usage_error(lake: Path, tmp_path: Path, capsys) -> None:
    assert export(lake, tmp_path / "x.mcap", "--ros2", "sometimes") == 2
    assert "--ros2" in capsys.readouterr().err
