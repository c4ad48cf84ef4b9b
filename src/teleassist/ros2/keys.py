"""Key expressions and graph tokens of ROS 2 over Zenoh: rmw_zenoh's, and zenoh-bridge-ros2dds's plain topic keys.

rmw_zenoh (its design document, ``docs/design.md``):

- data: ``<domain_id>/<topic without its leading />/<DDS type name>/<type hash>``,
  e.g. ``0/cmd_vel/geometry_msgs::msg::dds_::Twist_/RIHS01_…`` on Jazzy;
- graph: one liveliness token per entity,
  ``@ros2_lv/<domain_id>/<zid>/<node_id>/<entity_id>/<kind>/<enclave>/<namespace>/<node>[/<topic>/<type>/<hash>/<qos>]``,
  kinds ``NN`` (node; its entity id is its node id), ``MP``, ``MS``, ``SS``,
  ``SC``; every ``/`` of a name becomes ``%`` and an empty name is ``%``.

The QoS segment is rmw_zenoh's compact form
``<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liveliness>,<lease s>,<ns>``
with rmw's enum values (reliable 1, best effort 2; transient local 1,
volatile 2; keep last 1, keep all 2) and every field equal to rmw_zenoh's
default QoS left empty. That default is reliable, volatile, keep last with
rmw_zenoh's own default depth of 42, so a ``depth=10`` endpoint (rclcpp's
usual ``create_publisher(..., 10)``) writes its depth: ``::,10:,:,:,,``, the
form of the design document's example tokens. rmw_zenoh reads an empty field
as its default and a number as that value, so a peer parses any of these
forms alike. (Written from the design document and the source as
remembered; not checked against rmw_zenoh's source from here.)

zenoh-bridge-ros2dds maps a ROS 2 topic to the key of its name (without the
leading ``/``), optionally under a namespace prefix, with no type in the key.

Everything here is a pure function of names and numbers: the host declares
the tokens and puts the bytes on its own Zenoh session.
"""

from __future__ import annotations

import re
from typing import Literal

from teleassist.ros2.typestore import DEFAULT_DISTRO, Distro, message_type, type_hash

LIVELINESS_ROOT = "@ros2_lv"
EntityKind = Literal["MP", "MS", "SS", "SC"]
Reliability = Literal["reliable", "best_effort"]
Durability = Literal["volatile", "transient_local"]
History = Literal["keep_last", "keep_all"]

_RELIABILITY = {"reliable": 1, "best_effort": 2}
_DURABILITY = {"transient_local": 1, "volatile": 2}
_HISTORY = {"keep_last": 1, "keep_all": 2}
DEFAULT_QOS_DEPTH = 42
"""rmw_zenoh's default history depth: the depth its QoS segment leaves empty."""
_NAME = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")
_ZID = re.compile(r"^[0-9a-f]{1,32}$")
_TYPE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(msg|srv|action)/([A-Z][A-Za-z0-9]*)$")


def _segments(name: str, what: str, *, allow_root: bool = False) -> list[str]:
    """The segments of a ROS 2 name (``/a/b`` or ``a/b``), each a valid token; ValueError names the bad one."""
    stripped = name[1:] if name.startswith("/") else name
    if not stripped:
        if allow_root:
            return []
        raise ValueError(f"{what} {name!r} is empty")
    parts = stripped.split("/")
    for part in parts:
        if not _NAME.match(part):
            raise ValueError(f"{what} {name!r}: segment {part!r} is not a ROS 2 name token ([A-Za-z_][A-Za-z0-9_]*)")
    return parts


def topic_segment(topic: str) -> str:
    """A fully qualified topic name without its leading ``/``: ``/mobile_base/cmd_vel`` → ``mobile_base/cmd_vel``."""
    return "/".join(_segments(topic, "topic"))


def mangle(name: str) -> str:
    """A name as one key-expression chunk: every ``/`` becomes ``%``, an empty name is ``%`` (``/nucleo/cmd_vel`` → ``%nucleo%cmd_vel``)."""
    return name.replace("/", "%") if name else "%"


def dds_type_name(typename: str) -> str:
    """The DDS-mangled type name: ``geometry_msgs/msg/Twist`` → ``geometry_msgs::msg::dds_::Twist_``."""
    match = _TYPE.match(typename)
    if not match:
        raise ValueError(f"type name {typename!r} is not <package>/msg/<Type>")
    package, kind, name = match.groups()
    return f"{package}::{kind}::dds_::{name}_"


def data_key(topic: str, typename: str, *, domain_id: int = 0, distro: Distro = DEFAULT_DISTRO) -> str:
    """The rmw_zenoh key a publisher puts on and a subscriber of the same type listens to."""
    _domain(domain_id)
    message_type(typename, distro)
    return f"{domain_id}/{topic_segment(topic)}/{dds_type_name(typename)}/{type_hash(typename, distro)}"


def bridge_key(topic: str, *, namespace: str = "") -> str:
    """zenoh-bridge-ros2dds's key of a topic: its name without the leading ``/``, under ``namespace`` when the bridge has one."""
    prefix = _segments(namespace, "bridge namespace", allow_root=True)
    return "/".join([*prefix, *_segments(topic, "topic")])


def qos_segment(
    reliability: Reliability = "reliable", durability: Durability = "volatile", history: History = "keep_last", depth: int = 10
) -> str:
    """rmw_zenoh's QoS segment (see the module docstring); deadline, lifespan and liveliness are the defaults (empty)."""
    if reliability not in _RELIABILITY or durability not in _DURABILITY or history not in _HISTORY:
        raise ValueError(f"unknown QoS ({reliability!r}, {durability!r}, {history!r})")
    if history == "keep_last" and depth < 1:
        raise ValueError(f"keep_last needs a depth >= 1 (got {depth})")

    def value(table: dict[str, int], chosen: str, default: str) -> str:
        return "" if chosen == default else str(table[chosen])

    depth_text = "" if history == "keep_all" or depth == DEFAULT_QOS_DEPTH else str(depth)
    return (
        f"{value(_RELIABILITY, reliability, 'reliable')}:{value(_DURABILITY, durability, 'volatile')}:"
        f"{value(_HISTORY, history, 'keep_last')},{depth_text}:,:,:,,"
    )


DEFAULT_QOS = qos_segment()
"""Reliable, volatile, keep last 10: rclcpp's ``create_publisher(topic, 10)``."""


def _domain(domain_id: int) -> None:
    if not 0 <= domain_id <= 232:
        raise ValueError(f"ROS domain id must be in 0 … 232 (got {domain_id})")


class NodeName:
    """Who a node is on the graph: domain, Zenoh session id, node id, name, namespace and enclave."""

    def __init__(self, zid: str, node_id: int, name: str, *, namespace: str = "/", enclave: str = "", domain_id: int = 0) -> None:
        _domain(domain_id)
        if not _ZID.match(zid):
            raise ValueError(f"Zenoh session id {zid!r} is not 1-32 lowercase hex digits")
        if node_id < 0:
            raise ValueError(f"node id must be >= 0 (got {node_id})")
        _segments(name, "node name")
        if "/" in name:
            raise ValueError(f"node name {name!r} may not contain '/' (put it in the namespace)")
        ns = _segments(namespace, "namespace", allow_root=True)
        self.zid, self.node_id, self.name, self.domain_id = zid, node_id, name, domain_id
        self.namespace = "/" + "/".join(ns)
        self.enclave = enclave

    def _prefix(self, entity_id: int, kind: str) -> str:
        ns, enclave = mangle(self.namespace), mangle(self.enclave)  # the root namespace "/" and an empty enclave are both "%"
        return f"{LIVELINESS_ROOT}/{self.domain_id}/{self.zid}/{self.node_id}/{entity_id}/{kind}/{enclave}/{ns}/{self.name}"

    def token(self) -> str:
        """The node's own token (kind ``NN``; its entity id is the node id)."""
        return self._prefix(self.node_id, "NN")

    def endpoint_token(
        self, entity_id: int, kind: EntityKind, topic: str, typename: str, *, qos: str = DEFAULT_QOS, distro: Distro = DEFAULT_DISTRO
    ) -> str:
        """The token of one publisher (``MP``), subscription (``MS``), service server (``SS``) or client (``SC``) of this node."""
        if kind not in ("MP", "MS", "SS", "SC"):
            raise ValueError(f"unknown entity kind {kind!r}; expected MP, MS, SS or SC")
        if entity_id < 0:
            raise ValueError(f"entity id must be >= 0 (got {entity_id})")
        message_type(typename, distro)
        full = "/" + topic_segment(topic)
        return f"{self._prefix(entity_id, kind)}/{mangle(full)}/{dds_type_name(typename)}/{type_hash(typename, distro)}/{qos}"
