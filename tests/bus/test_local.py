"""Nodes of one process on one hub (real Zenoh on loopback): messages handed over in-process, every other process still served."""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterator
from typing import Any

import pytest
import zenoh

from teleassist.bus import BusConfig, Event, Hub, Node, Received, wait_until
from teleassist.schemas import MeasuredAction, RobotCommand, Stream


class Running:
    """A node's loop in a thread, recording what it receives (and on which thread it ran)."""

    def __init__(self, node: Node, react: Callable[[Received], None] | None = None, *, tick_s: float | None = 0.05) -> None:
        self.node = node
        self.got: list[Received] = []
        self._react = react
        self._thread = threading.Thread(target=node.run, args=(self._handle,), kwargs={"tick_s": tick_s}, daemon=True)
        self._thread.start()
        assert wait_until(lambda: node._deliver is not None, 5.0)  # its loop runs

    def _handle(self, event: Event) -> None:
        if isinstance(event, Received):
            self.got.append(event)
            if self._react is not None:
                self._react(event)

    def stop(self) -> None:
        self.node.request_stop()
        self._thread.join(5.0)
        assert not self._thread.is_alive()


@pytest.fixture
def hub(bus: BusConfig) -> Iterator[Hub]:
    with Hub(bus) as h:
        yield h


def measured(i: int) -> MeasuredAction:
    return MeasuredAction(interface="snp", action="Soft Puff", label="Soft Puff", event_id=i + 1)


def test_a_node_of_the_hub_gets_the_message_object_in_process_and_another_process_gets_it_over_zenoh(
    hub: Hub, bus: BusConfig, session_id: str
) -> None:
    with (
        Node(service="adapter", session=session_id, hub=hub) as a,
        Node(service="policy", session=session_id, hub=hub) as b,
        Node(service="logger", session=session_id, bus=bus) as remote,
    ):
        b.subscribe(Stream.MEASURED)
        remote.subscribe(Stream.MEASURED)
        pub = a.publisher(Stream.MEASURED, "snp")
        local, far = Running(b, tick_s=None), Running(remote)  # no ticks: nothing else ever holds the policy's turn
        try:
            assert pub.matched
            probe = hub.session.declare_publisher(pub.key_expr, allowed_destination=zenoh.Locality.REMOTE)
            assert wait_until(lambda: probe.matching_status.matching, 5.0)  # the other process's subscriber is linked
            probe.undeclare()
            sent = [pub.publish(measured(i)) for i in range(200)]
            assert wait_until(lambda: len(far.got) == 200 and len(local.got) == 200, 10.0), (len(local.got), len(far.got))
            assert not wait_until(lambda: len(local.got) > 200, 0.3)  # never twice: the hub's publishers send Zenoh's copy elsewhere only
        finally:
            local.stop()
            far.stop()
    assert [e.msg.seq for e in local.got] == list(range(200)) == [e.msg.seq for e in far.got]
    assert all(e.msg == m and e.msg is not m for e, m in zip(local.got, sent))  # a copy of the object, never encoded
    assert b.metrics.received.labels("teleassist/*/measured/snp").value == 200


def test_every_local_subscriber_gets_a_message_before_what_it_sets_off(hub: Hub, session_id: str) -> None:
    """The policy sees each measured action before the command the inference publishes on it, however the turns fall:
    the measured action is queued for the policy before the inference is handed it."""
    with (
        Node(service="adapter", session=session_id, hub=hub) as adapter,
        Node(service="inference", session=session_id, hub=hub) as inference,
        Node(service="policy", session=session_id, hub=hub) as policy,
    ):
        inference.subscribe(Stream.MEASURED)
        policy.subscribe(Stream.MEASURED)
        policy.subscribe(Stream.COMMAND)
        out = inference.publisher(Stream.COMMAND, "snp")
        pub = adapter.publisher(Stream.MEASURED, "snp")
        inf = Running(inference, lambda ev: out.publish(RobotCommand(interface="snp", event_id=ev.msg.event_id, action="")))
        pol = Running(policy)
        try:
            for i in range(50):
                pub.publish(measured(i))
            assert wait_until(lambda: len(pol.got) == 100, 5.0)
        finally:
            inf.stop()
            pol.stop()
    seen = [(type(e.msg).__name__, e.msg.event_id) for e in pol.got]
    for kind in ("MeasuredAction", "RobotCommand"):  # each publisher's messages in the order it sent them
        assert [i for k, i in seen if k == kind] == list(range(1, 51))
    assert all(seen.index(("MeasuredAction", i)) < seen.index(("RobotCommand", i)) for i in range(1, 51))  # each before what it set off


def test_nodes_that_publish_to_each_other_and_to_themselves_never_deadlock(hub: Hub, session_id: str) -> None:
    """A ping-pong between two nodes, each also hearing itself: a busy or own turn queues, nobody waits holding one."""
    with Node(service="a", session=session_id, hub=hub) as a, Node(service="b", session=session_id, hub=hub) as b:
        for n in (a, b):
            n.subscribe(Stream.COMMAND)  # both keys: its own too
        pa, pb = a.publisher(Stream.COMMAND, "a"), b.publisher(Stream.COMMAND, "b")

        def bounce(pub: Any, own: str) -> Callable[[Received], None]:
            def react(ev: Received) -> None:
                if not ev.key_expr.endswith(own) and ev.msg.event_id < 400:
                    pub.publish(RobotCommand(interface=own, event_id=ev.msg.event_id + 1, action=""))

            return react

        ra, rb = Running(a, bounce(pa, "a")), Running(b, bounce(pb, "b"))
        try:
            pa.publish(RobotCommand(interface="a", event_id=0, action=""))
            assert wait_until(lambda: len(ra.got) + len(rb.got) == 2 * 401, 10.0), (len(ra.got), len(rb.got))
        finally:
            ra.stop()
            rb.stop()
    assert [e.msg.event_id for e in ra.got] == list(range(401)) == [e.msg.event_id for e in rb.got]


def test_a_busy_node_gets_what_was_handed_over_in_order_and_drops_and_counts_what_is_beyond_its_capacity(hub: Hub, session_id: str) -> None:
    with (
        Node(service="adapter", session=session_id, hub=hub) as a,
        Node(service="policy", session=session_id, hub=hub, channel_capacity=8) as b,
    ):
        b.subscribe(Stream.MEASURED)
        pub = a.publisher(Stream.MEASURED, "snp")
        r = Running(b)
        try:
            b._turn.take()  # the policy is busy (a handler that takes long)
            for i in range(12):
                pub.publish(measured(i))
            b._turn.give(None)
            assert wait_until(lambda: len(r.got) == 8, 5.0)
            assert not wait_until(lambda: len(r.got) > 8, 0.3)
        finally:
            r.stop()
    assert [e.msg.seq for e in r.got] == list(range(8))
    assert b.metrics.local_dropped.labels("teleassist/*/measured/snp").value == 4


def test_a_closed_node_leaves_the_hub(hub: Hub, session_id: str) -> None:
    with Node(service="adapter", session=session_id, hub=hub) as a:
        pub = a.publisher(Stream.MEASURED, "snp")
        with Node(service="policy", session=session_id, hub=hub) as b:
            b.subscribe(Stream.MEASURED)
            assert pub.matched
        assert not pub._route.inlets  # type: ignore[union-attr]
        pub.publish(measured(0))  # reaches nobody, raises nothing
    assert hub.session is not None  # the nodes left; the hub's session is closed by the hub
