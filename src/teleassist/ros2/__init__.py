"""ROS 2 over Zenoh without a ROS install: CDR messages, rmw_zenoh keys and graph tokens, zenoh-bridge-ros2dds keys.

Pure functions and small classes, no Zenoh session: they return the bytes and
key strings a host puts on its own session.

- :mod:`~teleassist.ros2.typestore`: the distribution's definitions and type hashes (rosbags, the ``ros2`` extra);
- :mod:`~teleassist.ros2.messages`: Twist / TwistStamped / Odometry / Joy to CDR; Odometry, PoseStamped, JointState from CDR;
- :mod:`~teleassist.ros2.keys`: data keys, liveliness tokens and the QoS segment of rmw_zenoh; bridge keys;
- :mod:`~teleassist.ros2.attachment`: the per-sample attachment (sequence number, source timestamp, gid).
"""

from teleassist.ros2.attachment import GID_SIZE, Attachment, PublisherStamp, publisher_gid
from teleassist.ros2.keys import DEFAULT_QOS, NodeName, bridge_key, data_key, dds_type_name, mangle, qos_segment, topic_segment
from teleassist.ros2.messages import (
    JOINT_STATE,
    JOY,
    ODOMETRY,
    POSE_STAMPED,
    TWIST,
    TWIST_STAMPED,
    CdrError,
    JointState,
    Odometry,
    Pose,
    PoseStamped,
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
from teleassist.ros2.typestore import (
    DEFAULT_DISTRO,
    DISTROS,
    TYPE_HASH_NOT_SUPPORTED,
    Distro,
    Ros2Unavailable,
    message_definition,
    type_hash,
)

__all__ = [
    "DEFAULT_DISTRO",
    "DEFAULT_QOS",
    "DISTROS",
    "GID_SIZE",
    "JOINT_STATE",
    "JOY",
    "ODOMETRY",
    "POSE_STAMPED",
    "TWIST",
    "TWIST_STAMPED",
    "TYPE_HASH_NOT_SUPPORTED",
    "Attachment",
    "CdrError",
    "Distro",
    "JointState",
    "NodeName",
    "Odometry",
    "Pose",
    "PoseStamped",
    "PublisherStamp",
    "Ros2Unavailable",
    "bridge_key",
    "data_key",
    "dds_type_name",
    "decode_joint_state",
    "decode_odometry",
    "decode_pose_stamped",
    "encode_joy",
    "encode_odometry",
    "encode_twist",
    "encode_twist_stamped",
    "mangle",
    "message_definition",
    "publisher_gid",
    "qos_segment",
    "quaternion_from_rpy",
    "rpy_from_quaternion",
    "topic_segment",
    "type_hash",
]
