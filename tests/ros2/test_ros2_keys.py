"""rmw_zenoh keys, liveliness tokens, the QoS segment and the attachment, against the documented formats and Zenoh's serializer."""

from __future__ import annotations

import re

import pytest
from ros2_standin import JAZZY, rmw_zenoh_key
from zenoh import ZBytes
from zenoh.ext import Int64, z_serialize

from teleassist.ros2 import (
    DEFAULT_QOS,
    JOINT_STATE,
    ODOMETRY,
    TWIST,
    TWIST_STAMPED,
    TYPE_HASH_NOT_SUPPORTED,
    Attachment,
    NodeName,
    PublisherStamp,
    bridge_key,
    data_key,
    dds_type_name,
    mangle,
    publisher_gid,
    qos_segment,
)

ZID = "aac3178e146ba6f1fc6e6a4085e77f21"
KEY = re.compile(r"^(\d+)/(.+)/([a-z_]+::msg::dds_::[A-Za-z0-9]+_)/(RIHS01_[0-9a-f]{64}|TypeHashNotSupported)$")


def test_the_notes_twist_key_with_the_hash_computed_by_rosbags() -> None:
    key = data_key("/cmd_vel", TWIST)
    assert key == f"0/cmd_vel/geometry_msgs::msg::dds_::Twist_/{JAZZY.hash_rihs01(TWIST)}" == rmw_zenoh_key("/cmd_vel", TWIST)
    assert KEY.match(key)


@pytest.mark.parametrize("typename", [TWIST, TWIST_STAMPED, ODOMETRY, JOINT_STATE])
@pytest.mark.parametrize("topic,segment", [("/cmd_vel", "cmd_vel"), ("/mobile_base/cmd_vel", "mobile_base/cmd_vel"), ("odom", "odom")])
def test_data_keys_follow_the_design_document(typename: str, topic: str, segment: str) -> None:
    key = data_key(topic, typename, domain_id=7)
    domain, top, dds, hashed = KEY.match(key).groups()
    assert (domain, top, hashed) == ("7", segment, JAZZY.hash_rihs01(typename))
    assert dds == typename.split("/")[0] + "::msg::dds_::" + typename.split("/")[2] + "_" == dds_type_name(typename)


def test_humble_writes_no_type_hash() -> None:
    assert data_key("/cmd_vel", TWIST, distro="humble") == f"0/cmd_vel/geometry_msgs::msg::dds_::Twist_/{TYPE_HASH_NOT_SUPPORTED}"


@pytest.mark.parametrize("bad", ["", "/", "/cmd vel", "/a//b", "/a/", "/1abc", "/a*"])
def test_names_that_would_break_a_key_are_refused(bad: str) -> None:
    with pytest.raises(ValueError):
        data_key(bad, TWIST)


def test_liveliness_tokens_of_a_node_and_its_endpoints() -> None:
    node = NodeName(ZID, 3, "teleassist_robot", namespace="/mobile_base")
    assert node.token() == f"@ros2_lv/0/{ZID}/3/3/NN/%/%mobile_base/teleassist_robot"
    hashed = JAZZY.hash_rihs01(TWIST)
    assert node.endpoint_token(4, "MP", "/mobile_base/cmd_vel", TWIST) == (
        f"@ros2_lv/0/{ZID}/3/4/MP/%/%mobile_base/teleassist_robot/%mobile_base%cmd_vel/geometry_msgs::msg::dds_::Twist_/{hashed}/::,10:,:,:,,"
    )
    odom = node.endpoint_token(5, "MS", "/odom", ODOMETRY, distro="humble")
    assert odom.endswith(
        f"/MS/%/%mobile_base/teleassist_robot/%odom/nav_msgs::msg::dds_::Odometry_/{TYPE_HASH_NOT_SUPPORTED}/{DEFAULT_QOS}"
    )
    root = NodeName(ZID, 0, "listener", enclave="/secure")
    assert root.token() == f"@ros2_lv/0/{ZID}/0/0/NN/%secure/%/listener"
    with pytest.raises(ValueError, match="entity kind"):
        node.endpoint_token(6, "NN", "/odom", ODOMETRY)  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="session id"):
        NodeName("NOT-HEX", 0, "n")


def test_mangling() -> None:
    assert mangle("/nucleo/cmd_vel") == "%nucleo%cmd_vel" and mangle("") == "%" and mangle("/") == "%"


def test_qos_segment_elides_rmw_zenoh_defaults() -> None:
    assert qos_segment() == DEFAULT_QOS == "::,10:,:,:,,"
    assert qos_segment("best_effort", depth=5) == "2::,5:,:,:,,"
    assert qos_segment(durability="transient_local", depth=1) == ":1:,1:,:,:,,"
    assert qos_segment(history="keep_all") == "::2,:,:,:,,"
    assert qos_segment(depth=42) == "::,:,:,:,,"
    assert all(len(q.split(":")) == 6 for q in (qos_segment(), qos_segment("best_effort", "transient_local", "keep_all")))
    with pytest.raises(ValueError):
        qos_segment(depth=0)


def test_bridge_keys_are_the_topic_name() -> None:
    assert bridge_key("/cmd_vel") == "cmd_vel"
    assert bridge_key("/mobile_base/odom", namespace="/robot1") == "robot1/mobile_base/odom"
    assert bridge_key("cmd_vel", namespace="") == "cmd_vel"


def test_attachment_is_zenoh_serialization_of_seq_timestamp_gid() -> None:
    gid = publisher_gid("@ros2_lv/0/x/0/1/MP/%/%/n/%cmd_vel/t/h/q")
    a = Attachment(sequence_number=12, source_timestamp_ns=1_700_000_000_000_000_001, gid=gid)
    expected = z_serialize((Int64(12), Int64(1_700_000_000_000_000_001), gid)).to_bytes()
    assert a.encode() == expected and len(expected) == 33
    assert expected[:8] == (12).to_bytes(8, "little") and expected[16] == 16 and expected[17:] == gid
    assert Attachment.decode(expected) == a and Attachment.decode(bytes(ZBytes(expected).to_bytes())) == a
    stamp = PublisherStamp(gid)
    assert [Attachment.decode(stamp.next(t)).sequence_number for t in (5, 6, 7)] == [1, 2, 3]
    with pytest.raises(ValueError, match="16 bytes"):
        PublisherStamp(b"short")
    with pytest.raises(ValueError, match="attachment"):
        Attachment.decode(expected + b"\x00")
    with pytest.raises(ValueError, match="attachment"):
        Attachment.decode(b"\x01\x02")
