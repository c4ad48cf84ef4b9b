"""Publishers of one key: typed messages with their header stamped (:class:`Publisher`), or encoded bytes (:class:`RawPublisher`).

Both put through a Zenoh advanced publisher that keeps the stream's history
(:mod:`teleassist.bus.history`), so a recorder that was down recovers what
it missed. A typed publisher of a node on a hub also hands each message to
the process's other nodes that subscribe to its key (:mod:`teleassist.bus.local`).
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING, Generic, TypeVar

import zenoh
import zenoh.ext

from teleassist.bus.history import History
from teleassist.bus.waiting import wait_until
from teleassist.schemas import STREAM_TYPES, Header, Stream, encode, keys

if TYPE_CHECKING:
    from teleassist.bus.local import Route
    from teleassist.bus.node import Node

M = TypeVar("M", bound=Header)


def declare_publisher(
    session: zenoh.Session, key_expr: str, stream: Stream, history: History, *, express: bool = False, remote_only: bool = False
) -> zenoh.ext.AdvancedPublisher:
    """The Zenoh publisher behind every teleassist publisher: reliable, blocking congestion control, commands and
    control at high priority, batched unless ``express``; the stream's ``history`` cached, numbered and announced
    for recorders (:mod:`teleassist.bus.history`). ``remote_only``: not to subscribers of its own session (a hub's
    nodes, which it hands its messages in-process)."""
    return zenoh.ext.declare_advanced_publisher(
        session,
        key_expr,
        congestion_control=zenoh.CongestionControl.BLOCK,
        reliability=zenoh.Reliability.RELIABLE,
        priority=zenoh.Priority.INTERACTIVE_HIGH if stream in (Stream.COMMAND, Stream.CONTROL) else zenoh.Priority.DATA,
        express=express,
        allowed_destination=zenoh.Locality.REMOTE if remote_only else zenoh.Locality.ANY,
        cache=zenoh.ext.CacheConfig(
            history.samples, replies_config=zenoh.ext.RepliesConfig(congestion_control=zenoh.CongestionControl.BLOCK)
        ),
        sample_miss_detection=zenoh.ext.MissDetectionConfig(heartbeat=None, sporadic_heartbeat=None),
        publisher_detection=True,
    )


class _DeclaredPublisher:
    """A Zenoh publisher a node declared on one key: whether anyone listens, and its undeclaration."""

    __slots__ = ("_matching", "_node", "_pub", "_route", "key_expr")

    def __init__(self, node: Node, key_expr: str, pub: zenoh.ext.AdvancedPublisher, route: Route | None = None) -> None:
        self._node = node
        self._pub = pub
        self._matching: zenoh.Publisher | None = None
        self._route = route
        """The node's hub's route of this key (None off a hub): its in-process subscribers."""
        self.key_expr = key_expr

    @property
    def matched(self) -> bool:
        """True when at least one subscriber matches this key: it gets the next put (or, in-process, the message).

        The advanced publisher has no matching status, so the first ask declares a plain publisher on the
        same key that never puts, only to have one (a declaration, no traffic).
        """
        if self._route is not None and self._route.inlets:
            return True
        if self._matching is None:
            self._matching = self._node.zenoh_session.declare_publisher(self.key_expr)
        return bool(self._matching.matching_status.matching)

    def wait_matched(self, timeout_s: float) -> bool:
        """Wait (polling, bounded) until a subscriber matches; False on timeout or when the node stops."""
        node = self._node
        return wait_until(lambda: self.matched or node.stopping, timeout_s, 0.005) and self.matched

    def undeclare(self) -> None:
        if self._route is not None:
            self._route.forget()
        if self._matching is not None:
            self._matching.undeclare()
        self._pub.undeclare()


class Publisher(_DeclaredPublisher, Generic[M]):
    """Publishes one stream's messages on one key, stamping the header (session, source, boot, seq, time)."""

    __slots__ = ("_allowed", "_boot_ns", "_published", "_put", "_seq", "_source", "session", "stream")

    def __init__(self, node: Node, stream: Stream, key_expr: str, pub: zenoh.ext.AdvancedPublisher, route: Route | None = None) -> None:
        super().__init__(node, key_expr, pub, route)
        self.session = keys.parse(key_expr)[0]
        """The session of the key, stamped in every header (subscribers reject a mismatch)."""
        self.stream = stream
        self._source, self._boot_ns = node.source, node.boot_ns
        self._put = pub.put
        self._seq = 0
        self._allowed = STREAM_TYPES[stream]
        self._published = node.metrics.published.labels(keys.metric_label(key_expr))

    def publish(self, msg: M, *, origin_ns: int | None = None) -> M:
        """Stamp and send ``msg``, then hand it to the in-process subscribers; ``origin_ns`` carries the raw sample's time end to end. Returns msg.

        Sent first: what the hand-off sets off (the next stages' messages) goes out after it, in causal order.
        """
        if type(msg) not in self._allowed:
            raise TypeError(f"{type(msg).__name__} cannot be published on stream {self.stream.value!r}")
        msg.session = self.session
        msg.source = self._source
        msg.boot_ns = self._boot_ns
        msg.seq = self._seq
        msg.t_ns = time.time_ns()
        if origin_ns is not None:
            msg.origin_ns = origin_ns
        self._put(encode(msg))
        self._seq += 1
        self._published.value += 1
        route = self._route
        if route is not None and route.inlets:
            route.hand_off(msg.__copy__())  # a copy: publishing this object again re-stamps it (see teleassist.bus.local)
        return msg


class RawPublisher(_DeclaredPublisher):
    """Puts already-encoded bytes on one key (replay keeps logged headers byte for byte)."""

    __slots__ = ()

    def put(self, payload: bytes) -> None:
        self._pub.put(payload)
