"""The bus runtime on a real Zenoh over loopback: round trips, bad input, sequence checks, shutdown."""

from __future__ import annotations

import copy
import logging
import math
import signal
import subprocess
import sys
import textwrap
import time
import weakref
from collections.abc import Iterator
from typing import NamedTuple

import msgspec
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from prometheus_client import CollectorRegistry

from teleassist.bus import MAX_PAYLOAD, BusMetrics, Node, Received, Tick, Verdict, wait_until
from teleassist.bus.subscription import Subscription
from teleassist.bus.turn import Turn
from teleassist.schemas import MeasuredAction, Stream, encode, keys, stream_of, tag_of
from teleassist.schemas.examples import EXAMPLES


def collect(node: Node, until: int, timeout_s: float = 5.0) -> list[Received]:
    """Received events until ``until`` of them arrived or the timeout passed."""
    out: list[Received] = []
    deadline = time.monotonic() + timeout_s
    for ev in node.events(tick_s=0.05):
        if isinstance(ev, Received):
            out.append(ev)
        if len(out) >= until or time.monotonic() > deadline:
            break
    return out


def test_every_message_type_round_trips_over_zenoh(node_pair: tuple[Node, Node]) -> None:
    a, b = node_pair
    for stream in Stream:
        b.subscribe(stream)
    pubs = {}
    for example in EXAMPLES:
        stream = stream_of(example)
        name = getattr(example, "interface", None) or "x"
        if (stream, name) not in pubs:
            pubs[(stream, name)] = a.publisher(stream, name)
    for p in pubs.values():
        assert p.wait_matched(5.0)
    sent = []
    for example in EXAMPLES:
        msg = copy.deepcopy(example)
        pubs[(stream_of(msg), getattr(msg, "interface", None) or "x")].publish(msg, origin_ns=time.time_ns())
        sent.append(msg)
    got = collect(b, len(sent))
    assert sorted(encode(r.msg) for r in got) == sorted(encode(m) for m in sent)
    for r in got:
        assert r.msg.session == a.session_id and r.msg.source == "pub" and r.msg.boot_ns == a.boot_ns
        assert r.msg.t_ns >= r.msg.origin_ns > 0
        assert r.key_expr.startswith(f"teleassist/{a.session_id}/{stream_of(r.msg).value}")


def test_publisher_refuses_a_message_of_another_stream(node_pair: tuple[Node, Node]) -> None:
    a, _ = node_pair
    pub = a.publisher(Stream.COMMAND, "snp")
    with pytest.raises(TypeError, match="MeasuredAction cannot be published on stream 'command'"):
        pub.publish(MeasuredAction(interface="snp", action="Soft Puff"))


class BadInputRig:
    """Puts arbitrary bytes on a subscribed key, then a valid sentinel, and reports what got through."""

    def __init__(self, a: Node, b: Node) -> None:
        self.a, self.b = a, b
        self.key = keys.key(a.session_id, Stream.MEASURED, "snp")
        b.subscribe(Stream.MEASURED)
        self.pub = a.publisher(Stream.MEASURED, "snp")
        assert self.pub.wait_matched(5.0)
        self.n = 0

    def rejected(self) -> float:
        reg = self.b.metrics.registry
        return sum(
            reg.get_sample_value("teleassist_bus_decode_errors_total", {"key_expr": "teleassist/*/measured/snp", "reason": r}) or 0.0
            for r in ("undecodable", "invalid", "oversized", "session_mismatch")
        )

    def send(self, payload: bytes) -> list[Received]:
        self.a.put_raw(self.key, payload)
        self.n += 1
        self.pub.publish(MeasuredAction(interface="snp", action="Soft Puff", event_id=self.n))
        got = collect(self.b, 1)
        while got and got[-1].msg.event_id != self.n:
            got += collect(self.b, 1)
        return got[:-1]  # everything but the sentinel


@pytest.fixture
def rig(node_pair: tuple[Node, Node]) -> BadInputRig:
    return BadInputRig(*node_pair)


def _valid_map(session: str) -> dict[str, object]:
    return {"type": "measured_action", "session": session, "interface": "snp", "action": "Soft Puff"}


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    payload=st.one_of(
        st.binary(max_size=512),
        st.builds(
            lambda v: msgspec.msgpack.encode(v),
            st.recursive(
                st.none() | st.booleans() | st.floats() | st.text(max_size=8),
                lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c, max_size=4),
                max_leaves=12,
            ),
        ),
    )
)
def test_random_bytes_never_crash_and_are_counted(rig: BadInputRig, payload: bytes) -> None:
    before = rig.rejected()
    leaked = rig.send(payload)
    assert leaked == []
    assert rig.rejected() == before + 1


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    field=st.sampled_from(["magnitude", "event_id", "action", "end"]),
    value=st.one_of(
        st.just(math.nan),
        st.just(math.inf),
        st.just(-math.inf),
        st.just(-1),
        st.just(2.5),
        st.text(min_size=200, max_size=300),
        st.lists(st.integers(-(2**63), 2**63 - 1), max_size=3),
    ),
)
def test_wrong_types_nan_and_out_of_range_are_rejected_with_a_reason(rig: BadInputRig, field: str, value: object) -> None:
    data = _valid_map(rig.a.session_id)
    data[field] = value
    before = rig.rejected()
    assert rig.send(msgspec.msgpack.encode(data)) == []  # every value drawn is invalid for every field drawn
    assert rig.rejected() == before + 1


def test_messages_of_another_stream_and_oversized_payloads_are_rejected(rig: BadInputRig) -> None:
    state = next(e for e in EXAMPLES if tag_of(e) == "robot_state")
    before = rig.rejected()
    assert rig.send(encode(msgspec.structs.replace(state, session=rig.a.session_id))) == []
    assert rig.send(b"\x00" * (MAX_PAYLOAD + 1)) == []
    assert rig.send(msgspec.msgpack.encode({**_valid_map("another"), "seq": 1})) == []  # header session != key session
    assert rig.rejected() == before + 3


def test_gaps_duplicates_and_stale_incarnations(rig: BadInputRig) -> None:
    """Hand-made headers: a gap is counted and accepted; duplicates, reordering and an old boot are dropped."""
    sess = rig.a.session_id

    def msg(seq: int, boot: int, event: int) -> bytes:
        return msgspec.msgpack.encode({**_valid_map(sess), "source": "forged", "boot_ns": boot, "seq": seq, "event_id": 1000 + event})

    verdicts = []
    for seq, boot in [(0, 10), (1, 10), (4, 10), (4, 10), (2, 10), (3, 5), (0, 20)]:
        for r in rig.send(msg(seq, boot, seq)):
            verdicts.append((r.msg.seq, r.msg.boot_ns, r.observation.verdict))
    assert verdicts == [(0, 10, Verdict.FIRST), (1, 10, Verdict.IN_ORDER), (4, 10, Verdict.GAP), (0, 20, Verdict.FIRST)]
    reg = rig.b.metrics.registry
    label = {"key_expr": "teleassist/*/measured/snp"}
    assert reg.get_sample_value("teleassist_bus_sequence_gaps_total", label) == 2
    for verdict in ("duplicate", "out_of_order", "stale"):
        assert reg.get_sample_value("teleassist_bus_sequence_rejected_total", {**label, "verdict": verdict}) == 1


def test_ticks_arrive_without_traffic(node_pair: tuple[Node, Node]) -> None:
    _, b = node_pair
    t0 = time.monotonic()
    ticks = 0
    for ev in b.events(tick_s=0.02):
        ticks += isinstance(ev, Tick)
        if ticks == 5:
            break
    assert 0.08 <= time.monotonic() - t0 < 2.0


def test_liveliness_tokens_come_and_go(node_pair: tuple[Node, Node], bus, session_id: str) -> None:
    a, _ = node_pair
    token = keys.alive_key(session_id, "extra", "extra-1")
    with Node(service="extra", instance="extra-1", session=session_id, bus=bus):
        assert wait_until(lambda: token in a.alive(), 5.0)
    assert wait_until(lambda: token not in a.alive(), 5.0)


_CHILD = textwrap.dedent(
    """
    import sys
    from teleassist.bus import BusConfig, Node
    from teleassist.schemas import Stream
    node = Node(service="child", session="shutdown", bus=BusConfig(rendezvous=sys.argv[1]))
    node.install_signal_handlers()
    with node:
        node.subscribe(Stream.MEASURED)
        print("ready", flush=True)
        for _ in node.events(tick_s=0.05):
            pass
    print("closed", flush=True)
    """
)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_a_node_process_exits_promptly_on_signal(bus, sig: signal.Signals) -> None:
    proc = subprocess.Popen([sys.executable, "-c", _CHILD, bus.rendezvous], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
    t0 = time.monotonic()
    proc.send_signal(sig)
    out, _ = proc.communicate(timeout=10)
    assert proc.returncode == 0 and "closed" in out
    assert time.monotonic() - t0 < 3.0


def test_sequence_tracker_accepts_a_restart_after_the_clock_stepped_back() -> None:
    from teleassist.bus import SequenceTracker

    t = SequenceTracker()
    assert t.observe("k", "s", 10, 0).verdict is Verdict.FIRST
    assert t.observe("k", "s", 10, 1).verdict is Verdict.IN_ORDER
    assert t.observe("k", "s", 5, 0).verdict is Verdict.FIRST  # restarted; its boot time is earlier
    assert t.observe("k", "s", 5, 1).verdict is Verdict.IN_ORDER
    assert t.observe("k", "s", 3, 7).verdict is Verdict.STALE


class _Payload:
    """What a Zenoh sample's payload gives the reader: its bytes."""

    def __init__(self, data: bytes) -> None:
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class _Sample(NamedTuple):
    key_expr: str
    payload: _Payload


_HEADERS = st.lists(
    st.tuples(st.sampled_from(["a", "b"]), st.sampled_from([5, 10]), st.integers(0, 6), st.sampled_from(["one", "two"])), max_size=40
)
"""(source, boot_ns, seq, name) of messages from few publishers: in order, gaps, repeats, reordering, restarts and interleaving."""


@settings(max_examples=300, deadline=None)
@given(_HEADERS)
def test_the_trackers_in_order_shortcut_gives_the_verdicts_of_its_lookup(msgs: list[tuple[str, int, int, str]]) -> None:
    """``observe`` takes the last publisher's next message without the (key, source) lookup; each verdict and state must be the lookup's."""
    from teleassist.bus import SequenceTracker

    tracker = SequenceTracker()
    for source, boot, seq, name in msgs:
        looked_up = SequenceTracker()
        looked_up.restore(tracker.snapshot())  # a restored tracker knows no last publisher: it looks every message up
        key = keys.key("s1", Stream.PROBE, name)
        assert tracker.observe(key, source, boot, seq) == looked_up.observe(key, source, boot, seq)
        assert tracker.snapshot() == looked_up.snapshot()


class _Collect(logging.Handler):
    """Keeps the records of ERROR and above."""

    def __init__(self, into: list[logging.LogRecord]) -> None:
        super().__init__(logging.ERROR)
        self.into = into

    def emit(self, record: logging.LogRecord) -> None:
        self.into.append(record)


def _subscription(key_expr: str, decoder: object, log: logging.Logger | None = None) -> Subscription:
    """A subscription of session s1 that is never declared: its reader's checks need no Zenoh session."""
    log = log or logging.getLogger("test.reader")
    return Subscription(key_expr, Stream.PROBE, decoder, session="s1", metrics=BusMetrics(CollectorRegistry(), "check"), log=log)  # type: ignore[arg-type]


@settings(max_examples=300, deadline=None)
@given(_HEADERS)
def test_the_reader_hands_over_what_the_tracker_accepts_and_drops_the_rest(msgs: list[tuple[str, int, int, str]]) -> None:
    """One reader loop over a subscription's samples: every event carries a fresh tracker's verdict, and a rejected verdict is no event."""
    from teleassist.bus import SequenceTracker
    from teleassist.schemas import LatencyProbe, decoder

    errors: list[logging.LogRecord] = []
    log = logging.getLogger("test.reader")
    log.addHandler(handler := _Collect(errors))
    sub = _subscription(keys.pattern("s1", Stream.PROBE), decoder(Stream.PROBE), log)
    reference, samples, want = SequenceTracker(), [], []
    for source, boot, seq, name in msgs:
        key = keys.key("s1", Stream.PROBE, name)
        samples.append(_Sample(key, _Payload(encode(LatencyProbe(session="s1", source=source, boot_ns=boot, seq=seq, t_ns=1)))))
        verdict = reference.observe(key, source, boot, seq).verdict
        if verdict.accepted:
            want.append((key, source, boot, seq, verdict))
    got: list[Received] = []
    try:
        sub.read(samples, got.append, Turn())  # as over a subscription's channel
    finally:
        log.removeHandler(handler)
    assert [(e.key_expr, e.msg.source, e.msg.boot_ns, e.msg.seq, e.observation.verdict) for e in got] == want
    assert not errors, errors[0].getMessage()  # the loop logs what raised and carries on: a drop must not be an error


class _Watched:
    """A decoded message (or sample) a weak reference can watch: msgspec Structs take none."""

    def __init__(self, **fields: object) -> None:
        self.__dict__.update(fields)


def test_the_reader_frees_a_handled_message_before_it_waits_for_the_next() -> None:
    """Freed only by the next sample's assignment, a message's objects would be released after the wake, on that sample's path."""
    watched: list[weakref.ref[_Watched]] = []
    alive_while_waiting: list[bool] = []

    class Decoder:  # "session:seq" -> a message with that header
        def decode(self, data: bytes) -> _Watched:
            session, seq = data.decode().split(":")
            msg = _Watched(session=session, source="src", boot_ns=1, seq=int(seq), t_ns=1, origin_ns=0)
            watched.append(weakref.ref(msg))
            return msg

    key = keys.key("s1", Stream.PROBE, "x")

    def samples() -> Iterator[_Watched]:  # the channel: asked for the next sample only when the reader waits for it
        for payload in (b"s1:0", b"other:1", b"s1:2"):  # the second names another session: rejected, and freed all the same
            sample = _Watched(key_expr=key, payload=_Payload(payload))
            watched.append(weakref.ref(sample))
            yield sample
            del sample
            alive_while_waiting.append(any(ref() is not None for ref in watched))

    handled: list[object] = []  # what the handler read, never the event itself
    _subscription(key, Decoder()).read(samples(), lambda event: handled.append(event.msg.seq), Turn())
    assert handled == [0, 2]
    assert len(watched) == 6  # the samples, and the messages decoded from them
    assert alive_while_waiting == [False, False, False]  # at each wait, nothing is left of the messages before it


def test_overlapping_subscriptions_track_sequences_independently(node_pair: tuple[Node, Node]) -> None:
    a, b = node_pair
    b.subscribe(Stream.MEASURED)
    b.subscribe(Stream.MEASURED, name="snp")
    pub = a.publisher(Stream.MEASURED, "snp")
    assert pub.wait_matched(5.0)
    for i in range(50):
        pub.publish(MeasuredAction(interface="snp", action="Soft Puff", event_id=i))
    got = collect(b, 100)
    assert len(got) == 100 and all(r.observation.verdict.accepted for r in got)
    label = {"key_expr": "teleassist/*/measured/snp"}
    assert b.metrics.registry.get_sample_value("teleassist_bus_messages_received_total", label) == 100
    assert a.metrics.registry.get_sample_value("teleassist_bus_messages_published_total", label) == 50
    assert (
        b.metrics.registry.get_sample_value(
            "teleassist_bus_sequence_rejected_total", {"key_expr": "teleassist/*/measured/snp", "verdict": "duplicate"}
        )
        is None
    )


def test_the_bus_judges_no_age_the_services_judge_it_from_the_raw_sample(node_pair: tuple[Node, Node]) -> None:
    """A command published long ago is delivered: how old input may be is one rule of the services, from its raw sample
    (services/freshness.py, tests/deploy/test_freshness.py), not a second one of the bus from publication time."""
    from teleassist.schemas import RobotCommand

    a, b = node_pair
    b.subscribe(Stream.COMMAND)
    key = keys.key(a.session_id, Stream.COMMAND, "snp")
    pub = a.publisher(Stream.COMMAND, "snp")
    assert pub.wait_matched(5.0)
    old = RobotCommand(session=a.session_id, source="old", interface="snp", action="Soft Puff", t_ns=time.time_ns() - 600_000_000)
    a.put_raw(key, encode(old))
    got = collect(b, 1)
    assert [(r.msg.source, r.msg.action) for r in got] == [("old", "Soft Puff")]


def test_node_api_misuse_fails_loudly(node_pair: tuple[Node, Node]) -> None:
    a, b = node_pair
    a.publisher(Stream.MEASURED, "snp")
    with pytest.raises(RuntimeError, match="exists already"):
        a.publisher(Stream.MEASURED, "snp")
    fresh = Node(service="fresh", session=a.session_id, bus=a.bus)
    assert fresh.inject(Tick(0)) is False  # nothing would receive it: said, not silently dropped
    b.subscribe(Stream.MEASURED)
    next(iter(b.events(tick_s=0.01)))
    with pytest.raises(RuntimeError, match="subscribe\\(\\) before run"):
        b.subscribe(Stream.STATE)


def test_a_node_runs_once(node_pair: tuple[Node, Node]) -> None:
    """The subscriptions are undeclared when ``run`` ends: a second run says so instead of reading nothing."""
    a, _ = node_pair
    a.subscribe(Stream.PROBE)
    a.request_stop()
    a.run(lambda event: None)  # the stop was asked already: starts, drains, ends
    with pytest.raises(RuntimeError, match="runs once"):
        a.run(lambda event: None)
