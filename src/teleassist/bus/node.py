"""A service's handle on the bus: one Zenoh session, its publishers, and its events.

Each subscription is a Zenoh FIFO channel read by a thread of its own, which
decodes and checks each payload and hands the event to the service while
holding the node's lock. So a service sees one event at a time
(``node.run(handle, tick_s=0.05)``), no message waits for a second thread
hop, and nothing ever calls Zenoh from inside a Zenoh callback (which has
deadlocked). A full channel blocks the network thread, which pushes back on
publishers using blocking congestion control instead of dropping messages.
``node.events()`` yields the same events as a generator for tools and tests.

Memory and latency stay bounded under overload: a channel holds at most
``channel_capacity`` samples (each keeps the network buffer it arrived in
alive until it is read), and publishers let Zenoh batch (``express`` off):
on an idle link a message still leaves at once, and under load many share
one write and one wake-up of the receiver instead of one each, which cost
~40 µs of CPU per message on both ends (``benchmarks/load.py`` saturated
two cores at 2,500 samples/s with express publishers).

A message that does not decode is counted and logged and the service
carries on; sequence gaps are counted; duplicates, out-of-order and stale
messages are counted and dropped, so a replayed or reordered command never
moves the robot.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

import msgspec
import zenoh
from prometheus_client import CollectorRegistry

from teleassist.bus import signals
from teleassist.bus.config import BusConfig
from teleassist.bus.metrics import BusMetrics
from teleassist.bus.sequence import FIRST, IN_ORDER, Observation, SequenceTracker, Verdict
from teleassist.schemas import STREAM_TYPES, Header, Stream, decoder, encode
from teleassist.schemas import keys as K

M = TypeVar("M", bound=Header)

COMMAND_MAX_AGE_S = 0.5
"""A command older than this when it arrives is dropped: acting on it late would be a guessed motion."""

MAX_PAYLOAD = 2 << 20
"""Payloads above 2 MiB are rejected before decoding (the largest message, a user model, is a few kB)."""

CHANNEL_CAPACITY = 1024
"""Samples a subscription's channel holds before it pushes back on the publisher: bounds memory (a few MB) and queueing."""


class Received(msgspec.Struct, frozen=True, gc=False):
    """A decoded, validated message and where it came from."""

    key_expr: str
    msg: Any
    recv_ns: int
    observation: Observation


class Tick(msgspec.Struct, frozen=True, gc=False):
    """The timer fired (see ``Node.run(..., tick_s=...)``)."""

    now_ns: int


class QueryReceived(msgspec.Struct, frozen=True):
    """A query on one of the node's queryables; reply with ``node.reply(event, msg)``."""

    key_expr: str
    query: Any
    payload: bytes


class Injected(msgspec.Struct, frozen=True):
    """Something a service's own thread hands to its loop with ``node.inject`` (e.g. samples a device reader read)."""

    payload: Any
    t_ns: int = 0


Event = Received | Tick | QueryReceived | Injected


@dataclass(frozen=True, slots=True)
class _KeyCounters:
    """What one concrete key's messages update, looked up once per key (``labels()`` costs µs per call)."""

    label: str
    received: Any
    latency: Any | None
    """None unless the subscription measures latency (a histogram observation costs µs per message)."""


_UNCHECKED = Observation(Verdict.FIRST)


@dataclass(slots=True)
class _Subscription:
    key_expr: str
    stream: Stream | None
    decoder: msgspec.msgpack.Decoder[Any] | None
    drop_stale: bool
    session: str = ""
    """The session in the key expression: a header naming another one is rejected."""
    latency: bool = False
    max_age_ns: int = 0
    """Drop messages published longer ago than this (0 = no limit)."""
    handle: Any = None
    tracker: SequenceTracker = field(default_factory=SequenceTracker)
    """One per subscription: its reader thread is the only one that touches it."""


class _RateLimitedLog:
    """At most one line per key and second, with the number of suppressed repeats."""

    def __init__(self, log: logging.Logger) -> None:
        self._log = log
        self._last: dict[str, tuple[float, int]] = {}

    def warning(self, key: str, message: str) -> None:
        now = time.monotonic()
        last, suppressed = self._last.get(key, (0.0, 0))
        if now - last >= 1.0:
            extra = f" ({suppressed} similar suppressed)" if suppressed else ""
            self._log.warning("%s%s", message, extra)
            self._last[key] = (now, 0)
        else:
            self._last[key] = (last, suppressed + 1)


class Publisher(Generic[M]):
    """Publishes one stream's messages on one key, stamping the header (source, boot, seq, time)."""

    __slots__ = ("_allowed", "_boot_ns", "_node", "_pub", "_published", "_put", "_seq", "_source", "key_expr", "session", "stream")

    def __init__(self, node: Node, stream: Stream, key_expr: str, pub: zenoh.Publisher) -> None:
        self._node = node
        self.session = K.parse(key_expr)[0]
        """The session of the key, stamped in every header (subscribers reject a mismatch)."""
        self._source, self._boot_ns = node.source, node.boot_ns
        self._pub = pub
        self._put = pub.put
        self._seq = 0
        self._allowed = STREAM_TYPES[stream]
        self._published = node.metrics.published.labels(K.metric_label(key_expr))
        self.stream = stream
        self.key_expr = key_expr

    def publish(self, msg: M, *, origin_ns: int | None = None) -> M:
        """Stamp and send ``msg``; ``origin_ns`` carries the raw sample's time end to end. Returns msg."""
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
        return msg

    @property
    def matched(self) -> bool:
        """True when at least one subscriber matches this publisher."""
        return bool(self._pub.matching_status.matching)

    def wait_matched(self, timeout_s: float) -> bool:
        """Wait (polling, bounded) until a subscriber matches; False on timeout or stop."""
        return _wait(lambda: self.matched, self._node, timeout_s)

    def undeclare(self) -> None:
        self._pub.undeclare()


def _wait(predicate: Callable[[], bool], node: Node, timeout_s: float) -> bool:
    """``wait_until`` that also gives up when the node is stopping."""
    return wait_until(lambda: predicate() or node.stopping, timeout_s, 0.005) and predicate()


RawRecord = tuple[str, bytes, int]
"""``(key_expr, payload, recv_ns)``: one sample as a recorder sees it, undecoded."""


class RawSubscription:
    """A subscription its owner drains in batches from its own thread (the logger, spy, echo).

    No decode, no sequence check, no per-message event: a recorder's hot loop
    is ``while batch := sub.recv_batch(): ...``. The FIFO channel is bounded,
    so a reader that falls behind pushes back on publishers (blocking
    congestion control) instead of losing messages.
    """

    __slots__ = ("_handle", "_handler", "key_expr")

    def __init__(self, key_expr: str, handle: Any) -> None:
        self.key_expr = key_expr
        self._handle = handle
        self._handler = handle.handler

    def recv_batch(self, max_n: int = 4096) -> list[RawRecord]:
        """Wait for one sample, then take what else is queued (at most ``max_n``); [] once closed and drained.

        ``recv_ns`` is the wall clock when the sample left the channel.
        """
        h = self._handler
        try:
            s = h.recv()
        except zenoh.ZError:  # closed (undeclared) and empty
            return []
        now = time.time_ns
        out = [(str(s.key_expr), s.payload.to_bytes(), now())]
        try_recv = h.try_recv
        append = out.append
        while len(out) < max_n:
            try:
                s = try_recv()
            except zenoh.ZError:
                break
            if s is None:
                break
            append((str(s.key_expr), s.payload.to_bytes(), now()))
        return out

    def close(self) -> None:
        """Undeclare; a blocked ``recv_batch`` then returns what is left, then []. Idempotent."""
        handle, self._handle = self._handle, None
        if handle is not None:
            handle.undeclare()


class RawPublisher:
    """Puts already-encoded bytes on one key (replay keeps logged headers byte for byte)."""

    __slots__ = ("_node", "_pub", "key_expr")

    def __init__(self, node: Node, key_expr: str, pub: zenoh.Publisher) -> None:
        self._node = node
        self._pub = pub
        self.key_expr = key_expr

    def put(self, payload: bytes) -> None:
        self._pub.put(payload)

    @property
    def matched(self) -> bool:
        return bool(self._pub.matching_status.matching)

    def wait_matched(self, timeout_s: float) -> bool:
        """Wait (polling, bounded) until a subscriber matches; False on timeout or stop."""
        return _wait(lambda: self.matched, self._node, timeout_s)

    def undeclare(self) -> None:
        self._pub.undeclare()


class Node:
    """One service instance on the bus. Use as a context manager; it always closes its session."""

    def __init__(
        self,
        *,
        service: str,
        instance: str | None = None,
        session: str,
        bus: BusConfig | None = None,
        registry: CollectorRegistry | None = None,
        channel_capacity: int = CHANNEL_CAPACITY,
        log: logging.Logger | None = None,
    ) -> None:
        self.service = K.check_segment(service, "service")
        self.instance = K.check_segment(instance or service, "instance")
        self.session_id = K.check_segment(session, "session id")
        self.source = self.instance
        self.bus = bus or BusConfig()
        self.boot_ns = time.time_ns()
        self.metrics = BusMetrics(registry or CollectorRegistry(), self.service)
        self.log = log or logging.getLogger(f"teleassist.{self.instance}")
        self._warn = _RateLimitedLog(self.log)
        self._capacity = channel_capacity
        self._subs: list[_Subscription] = []
        self._publishers: list[Publisher[Any] | RawPublisher] = []
        self._raw_subs: list[RawSubscription] = []
        self._queryables: list[Any] = []
        self._lock = threading.Lock()
        self._deliver: Callable[[Event], None] | None = None
        self._readers: list[threading.Thread] = []
        self._events: queue.SimpleQueue[Event] | None = None
        self._key_counters: dict[str, _KeyCounters] = {}
        self._stop = threading.Event()
        self._zs: zenoh.Session | None = None
        self._token: zenoh.LivelinessToken | None = None

    # --- lifecycle -------------------------------------------------------
    def open(self) -> Node:
        self._zs = zenoh.open(self.bus.zenoh())
        self._token = self._zs.liveliness().declare_token(K.alive_key(self.session_id, self.service, self.instance))
        return self

    def __enter__(self) -> Node:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def zenoh_session(self) -> zenoh.Session:
        if self._zs is None:
            raise RuntimeError("node is not open")
        return self._zs

    @property
    def stopping(self) -> bool:
        return self._stop.is_set()

    def request_stop(self) -> None:
        """Ask ``run``/``events`` to end, from any thread (a signal handler goes through :func:`~teleassist.bus.signals.on_stop_signals`)."""
        self._stop.set()

    def install_signal_handlers(self) -> None:
        """SIGINT and SIGTERM end the loop cleanly (main thread only; :mod:`teleassist.bus.signals` says why from a thread)."""
        if threading.current_thread() is threading.main_thread():
            signals.on_stop_signals(self.request_stop)

    def close(self) -> None:
        """Undeclare everything, then close the session. Idempotent; an unclosed session hangs at exit."""
        self._stop.set()
        zs, self._zs = self._zs, None
        if zs is None:
            return
        self._stop_readers()
        for raw in self._raw_subs:
            raw.close()
        self._raw_subs.clear()
        for pub in self._publishers:
            pub.undeclare()
        self._publishers.clear()
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        zs.close()

    # --- publishing ------------------------------------------------------
    def _declare_publisher(self, key_expr: str, stream: Stream, express: bool) -> zenoh.Publisher:
        """Reliable, blocking congestion control; commands and control at high priority; batched unless ``express``."""
        return self.zenoh_session.declare_publisher(
            key_expr,
            congestion_control=zenoh.CongestionControl.BLOCK,
            reliability=zenoh.Reliability.RELIABLE,
            priority=zenoh.Priority.INTERACTIVE_HIGH if stream in (Stream.COMMAND, Stream.CONTROL) else zenoh.Priority.DATA,
            express=express,
        )

    def publisher(self, stream: Stream, name: str | None = None, *, session: str | None = None, express: bool = False) -> Publisher[Any]:
        """A publisher on ``teleassist/<session>/<stream>[/<name>]``: reliable, blocking congestion control.

        ``express`` sends each message in a write of its own; the default lets Zenoh batch under load
        (an idle link sends at once, so latency is the same; see the module docstring).
        """
        key_expr = K.key(session or self.session_id, stream, name)
        if any(p.key_expr == key_expr for p in self._publishers):
            raise RuntimeError(f"a publisher on {key_expr} exists already: reuse it (two would both count seq from 0)")
        p: Publisher[Any] = Publisher(self, Stream(stream), key_expr, self._declare_publisher(key_expr, stream, express))
        self._publishers.append(p)
        return p

    def put_raw(self, key_expr: str, payload: bytes) -> None:
        """Put already-encoded bytes (replay of logged messages keeps their original header)."""
        self.zenoh_session.put(key_expr, payload, congestion_control=zenoh.CongestionControl.BLOCK)

    def raw_publisher(self, key_expr: str, *, express: bool = False) -> RawPublisher:
        """A declared publisher of encoded bytes on one concrete key, same QoS as :meth:`publisher`."""
        _, stream, _ = K.parse(key_expr)
        raw = RawPublisher(self, key_expr, self._declare_publisher(key_expr, stream, express))
        self._publishers.append(raw)
        return raw

    # --- subscribing -----------------------------------------------------
    def subscribe(
        self,
        stream: Stream,
        *,
        name: str | None = "*",
        session: str | None = None,
        drop_stale: bool = True,
        latency: bool | None = None,
        max_age_s: float | None = None,
    ) -> None:
        """Receive ``stream`` (any name, or one ``name``) of this session, decoded by the stream's typed decoder.

        ``latency`` records origin-to-receipt time in ``teleassist_pipeline_latency_seconds``; by
        default only for commands, the end of the pipeline. ``max_age_s`` drops (and counts, reason
        ``too_old``) messages published longer ago than that — by default 0.5 s for commands, so a
        command that waited in a backed-up channel is never acted on late; ``0`` disables it.
        """
        if self._readers:
            raise RuntimeError("subscribe() before run()/events(): a subscription declared later would never be read")
        sess = session or self.session_id
        if name is None:
            key_expr = K.key(sess, stream)
        elif name == "*":
            key_expr = K.pattern(sess, stream)
        else:
            key_expr = K.key(sess, stream, name)
        measure = (stream is Stream.COMMAND) if latency is None else latency
        age = (COMMAND_MAX_AGE_S if stream is Stream.COMMAND else 0.0) if max_age_s is None else max_age_s
        self._declare(key_expr, _Subscription(key_expr, Stream(stream), decoder(stream), drop_stale, sess, measure, int(age * 1e9)))

    def subscribe_bytes(self, key_expr: str) -> None:
        """Receive raw payloads on any key (the logger decodes and records everything itself)."""
        self._declare(key_expr, _Subscription(key_expr, None, None, drop_stale=False))

    def subscribe_raw(self, key_expr: str, *, capacity: int | None = None) -> RawSubscription:
        """A raw subscription on any key that the caller drains itself (see :class:`RawSubscription`)."""
        handle = self.zenoh_session.declare_subscriber(key_expr, zenoh.handlers.FifoChannel(capacity or self._capacity))
        raw = RawSubscription(key_expr, handle)
        self._raw_subs.append(raw)
        return raw

    def _declare(self, key_expr: str, sub: _Subscription) -> None:
        sub.handle = self.zenoh_session.declare_subscriber(key_expr, zenoh.handlers.FifoChannel(self._capacity))
        self._subs.append(sub)

    def serve(self, key_expr: str) -> None:
        """Declare a queryable; queries arrive as :class:`QueryReceived` events."""
        self._queryables.append(self.zenoh_session.declare_queryable(key_expr, zenoh.handlers.FifoChannel(self._capacity)))

    def reply(self, event: QueryReceived, msg: Header) -> None:
        event.query.reply(event.key_expr, encode(msg))

    def query(self, key_expr: str, payload: bytes = b"", *, timeout_s: float = 1.0) -> list[bytes]:
        """Ask a queryable; the payloads of all replies received within ``timeout_s``."""
        replies = self.zenoh_session.get(key_expr, payload=payload, timeout=timeout_s)
        return [r.ok.payload.to_bytes() for r in replies if r.ok is not None]

    def alive(self, pattern: str | None = None, *, timeout_s: float = 1.0) -> list[str]:
        """Key expressions of the liveliness tokens currently declared (default: this session's services)."""
        replies = self.zenoh_session.liveliness().get(pattern or K.alive_pattern(self.session_id), timeout=timeout_s)
        return sorted(str(r.ok.key_expr) for r in replies if r.ok is not None)

    # --- delivery -------------------------------------------------------
    def run(self, handle: Callable[[Event], None], *, tick_s: float | None = None) -> None:
        """Hand every event to ``handle``, one at a time, until a stop is requested.

        Ticks come from the calling thread every ``tick_s``; messages and queries
        from the readers. On stop the subscriptions are undeclared, what their
        channels still hold is delivered, and then ``run`` returns.
        """
        deliver = self._start_readers(handle)
        try:
            while not signals.wait(self._stop, tick_s):  # in slices without ticks: an unbounded wait can sleep through SIGTERM
                deliver(Tick(time.time_ns()))
        finally:
            self._stop_readers()

    def events(self, *, tick_s: float | None = None) -> Iterator[Event]:
        """The events of ``run`` as a generator (tools, tests): one extra thread hop per message.

        Events keep queueing between generators, so a caller may break out and call again.
        """
        if self._events is None:
            self._events = queue.SimpleQueue()
            self._start_readers(self._events.put)
        q = self._events
        next_tick = time.monotonic() + tick_s if tick_s else None
        while not self._stop.is_set():
            timeout = 0.1 if next_tick is None else min(0.1, max(0.0, next_tick - time.monotonic()))
            with contextlib.suppress(queue.Empty):
                yield q.get(timeout=timeout)
            if next_tick is not None and time.monotonic() >= next_tick:
                next_tick = max(next_tick + tick_s, time.monotonic())  # type: ignore[operator]
                yield Tick(time.time_ns())

    def inject(self, event: Event) -> bool:
        """Deliver an event from another thread (e.g. a device reader) under the node's lock; False before ``run`` started or after it ended."""
        deliver = self._deliver
        if deliver is None or self._stop.is_set():
            return False
        deliver(event)
        return True

    def _start_readers(self, handle: Callable[[Event], None]) -> Callable[[Event], None]:
        """One thread per subscription and queryable; each hands its events to ``handle`` under the node's lock.

        Returns that locked hand-over, for the events of the caller's own thread (ticks; ``inject`` uses it too).
        """
        if any(sub.handle is None for sub in self._subs):
            raise RuntimeError("a node runs once: its subscriptions were undeclared when the last run()/events() ended")
        acquire, release = self._lock.acquire, self._lock.release

        def deliver(event: Event) -> None:
            acquire()  # not ``with``: its special-method calls cost ~1,000 instructions per event
            try:
                handle(event)
            finally:
                release()

        self._deliver = deliver
        for sub in self._subs:
            t = threading.Thread(target=self._receiver(sub, handle), args=(sub.handle.handler,), name=f"sub:{sub.key_expr}", daemon=True)
            self._readers.append(t)
        for q in self._queryables:
            self._readers.append(threading.Thread(target=self._read_queries, args=(q,), name=f"query:{q.key_expr}", daemon=True))
        for t in self._readers:
            t.start()
        return deliver

    def _stop_readers(self) -> None:
        for sub in self._subs:
            if sub.handle is not None:
                sub.handle.undeclare()
                sub.handle = None
        for q in self._queryables:
            q.undeclare()
        self._queryables.clear()
        for t in self._readers:
            t.join(2.0)
        self._readers.clear()

    def _read_queries(self, queryable: Any) -> None:
        for query in queryable.handler:
            payload = query.payload.to_bytes() if query.payload is not None else b""
            try:
                if self._deliver is not None:
                    self._deliver(QueryReceived(str(query.key_expr), query, payload))
            except Exception:
                self.log.exception("handling of a query on %s failed", query.key_expr)
            finally:
                query.drop()  # the final reply: without it the asker waits for its whole timeout

    def _counters(self, key_expr: str, sub: _Subscription) -> _KeyCounters:
        label = K.metric_label(key_expr)
        m = self.metrics
        latency = m.latency.labels(sub.stream.value) if sub.latency and sub.stream else None
        c = _KeyCounters(label, m.received.labels(label), latency)
        self._key_counters[key_expr] = c
        return c

    def _receiver(self, sub: _Subscription, handle: Callable[[Event], None]) -> Callable[[Iterable[Any]], None]:
        """The reader loop of one subscription over its Zenoh samples: check each, hand the event to ``handle`` under the node's lock.

        A message that does not decode, names another session or is too old is
        counted and logged (:meth:`_reject`) and never handed over; a duplicate,
        out-of-order or stale one is counted, and dropped with a warning when
        ``drop_stale``. One loop holds everything a message touches in its own
        locals, and an in-order message calls no Python function of ours but the
        handler: a service wakes for each message after other processes ran, and
        then every Python step costs about ten times its warm price (these checks
        took ~19 µs after a 4 ms idle and ~1.8 µs back to back on the 2-core
        development VM), so each step saved shortens every hop. For the same
        reason a message's objects (sample, payload, message, event) are freed
        as soon as it is handled: left to the loop's next assignment, their
        release would run after the next wake, on the next message's path.
        """
        acquire, release, log = self._lock.acquire, self._lock.release, self.log
        fixed = None if "*" in sub.key_expr else sub.key_expr  # a concrete key: every sample has it, no str() per message
        now = time.time_ns
        if sub.decoder is None:

            def receive_bytes(samples: Iterable[Any]) -> None:
                for sample in samples:
                    try:
                        event = Received(fixed or str(sample.key_expr), sample.payload.to_bytes(), now(), _UNCHECKED)
                        acquire()
                        try:
                            handle(event)
                        finally:
                            release()
                    except Exception:  # a failing handler must not end the subscription
                        log.exception("delivery of a message on %s failed", sub.key_expr)
                    finally:
                        sample = event = None  # freed before the wait, not after the next wake

            return receive_bytes
        decode, session, max_age_ns, drop_stale = sub.decoder.decode, sub.session, sub.max_age_ns, sub.drop_stale
        tracker = sub.tracker
        observe = tracker.observe
        known = self._key_counters
        counters, reject, metrics = self._counters, self._reject, self.metrics

        def receive(samples: Iterable[Any]) -> None:
            last_key, last_source, last_track = "", "", None  # the previous message's publisher: almost every message is its next one
            c_key, c = None, None
            for sample in samples:
                try:
                    key_expr = fixed or str(sample.key_expr)
                    payload = sample.payload.to_bytes()
                    recv_ns = now()
                    if key_expr != c_key:  # the same key as the last message (always, on a concrete one): no lookup
                        c = known.get(key_expr) or counters(key_expr, sub)
                        c_key = key_expr
                    if len(payload) > MAX_PAYLOAD:
                        reject(c.label, "oversized", f"rejected {len(payload)}-byte payload on {key_expr}: over {MAX_PAYLOAD} bytes")
                        continue
                    try:
                        msg = decode(payload)
                    except msgspec.ValidationError as exc:
                        reject(c.label, "invalid", f"rejected message on {key_expr}: {exc}")
                        continue
                    except msgspec.DecodeError as exc:
                        reject(c.label, "undecodable", f"rejected message on {key_expr}: {exc}")
                        continue
                    if msg.session != session:
                        reject(
                            c.label,
                            "session_mismatch",
                            f"rejected message on {key_expr}: header session {msg.session!r} does not match the key",
                        )
                        continue
                    if max_age_ns and recv_ns - msg.t_ns > max_age_ns:
                        reject(
                            c.label,
                            "too_old",
                            f"dropped message seq={msg.seq} from {msg.source} on {key_expr}: published {(recv_ns - msg.t_ns) / 1e9:.3f} s ago",
                        )
                        continue
                    source, seq = msg.source, msg.seq
                    if (
                        last_track is not None
                        and seq == last_track.last_seq + 1
                        and msg.boot_ns == last_track.boot_ns
                        and source == last_source
                        and key_expr == last_key
                    ):
                        last_track.last_seq = seq  # in order: the tracker's verdict, without its call and its (key, source) lookup
                        obs = IN_ORDER
                    else:
                        obs = observe(key_expr, source, msg.boot_ns, seq)
                        last_key, last_source, last_track = key_expr, source, tracker.track(key_expr, source)
                        if obs is not FIRST and obs is not IN_ORDER:
                            verdict = obs.verdict
                            if verdict is Verdict.GAP:
                                metrics.gaps.labels(c.label).inc(obs.missing)
                            elif not verdict.accepted:
                                metrics.rejected.labels(c.label, verdict.value).inc()
                                if drop_stale:
                                    self._warn.warning(
                                        c.label + verdict.value, f"dropped {verdict.value} message seq={seq} from {source} on {key_expr}"
                                    )
                                    continue
                    c.received.value += 1
                    if c.latency is not None and msg.origin_ns and recv_ns > msg.origin_ns:
                        c.latency.observe((recv_ns - msg.origin_ns) * 1e-9)
                    event = Received(key_expr, msg, recv_ns, obs)
                    acquire()
                    try:
                        handle(event)
                    finally:
                        release()
                except Exception:  # a failing check or handler must not end the subscription
                    log.exception("delivery of a message on %s failed", sub.key_expr)
                finally:
                    sample = payload = msg = event = None  # freed before the wait, not after the next wake

        return receive

    def _reject(self, label: str, reason: str, message: str) -> None:
        self.metrics.decode_errors.labels(label, reason).inc()
        self._warn.warning(label + reason, message)
        return None


def wait_until(predicate: Callable[[], bool], timeout_s: float, interval_s: float = 0.01) -> bool:
    """Poll ``predicate`` until true or ``timeout_s`` passes (tests and start-up handshakes)."""
    deadline = time.monotonic() + timeout_s
    while True:
        if predicate():
            return True
        if time.monotonic() >= deadline:
            return False
        time.sleep(interval_s)
