"""A service's handle on the bus: one Zenoh session, its publishers, its subscriptions and its events.

Each subscription is a Zenoh FIFO channel read by a thread of its own, which
checks each message (:class:`~teleassist.bus.subscription.Subscription`) and
hands the event to the service in the node's :class:`~teleassist.bus.turn.Turn`.
So a service sees one event at a time (``node.run(handle, tick_s=0.05)``), no
message waits for a second thread hop, and nothing ever calls Zenoh from
inside a Zenoh callback (which has deadlocked). A full channel blocks the
network thread, which pushes back on publishers using blocking congestion
control instead of dropping messages. ``node.events()`` yields the same events
as a generator for tools and tests.

Memory and latency stay bounded under overload: a channel holds at most
``channel_capacity`` samples (each keeps the network buffer it arrived in
alive until it is read), and publishers let Zenoh batch (``express`` off): on
an idle link a message still leaves at once, and under load many share one
write and one wake-up of the receiver instead of one each.

Nodes of one process may share one Zenoh session through a
:class:`~teleassist.bus.local.Hub` (``Node(..., hub=hub)``, the co-located
profile): then what one publishes reaches the others of the process as the
message object itself, and every other process over Zenoh as before.
"""

from __future__ import annotations

import contextlib
import logging
import queue
import threading
import time
from collections.abc import Callable, Collection, Iterator
from typing import Any

import zenoh
import zenoh.ext
from prometheus_client import CollectorRegistry

from teleassist.bus import signals
from teleassist.bus.config import BusConfig
from teleassist.bus.events import Event, QueryReceived, Tick
from teleassist.bus.local import Hub, Inlet, Mailbox
from teleassist.bus.metrics import BusMetrics
from teleassist.bus.publisher import Publisher, RawPublisher, declare_publisher
from teleassist.bus.recording import Recording, Sink
from teleassist.bus.subscription import RawSubscription, Subscription, _RateLimitedLog
from teleassist.bus.turn import Turn
from teleassist.schemas import Header, Stream, decoder, encode, keys

CHANNEL_CAPACITY = 1024
"""Samples a subscription's channel holds before it pushes back on the publisher: bounds memory (a few MB) and queueing."""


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
        hub: Hub | None = None,
    ) -> None:
        """``hub``: share its Zenoh session and hand messages over in-process to its other nodes (the bus is the hub's)."""
        self.service = keys.check_segment(service, "service")
        self.instance = keys.check_segment(instance or service, "instance")
        self.session_id = keys.check_segment(session, "session id")
        self.source = self.instance
        self.bus = hub.bus if hub is not None else bus or BusConfig()
        self.boot_ns = time.time_ns()
        self.metrics = BusMetrics(registry or CollectorRegistry(), self.service)
        self.log = log or logging.getLogger(f"teleassist.{self.instance}")
        self._capacity = channel_capacity
        self._subs: list[Subscription] = []
        self._publishers: list[Publisher[Any] | RawPublisher] = []
        self._raw_subs: list[RawSubscription] = []
        self._recordings: list[Recording] = []
        self._queryables: list[Any] = []
        self._turn = Turn()
        self._deliver: Callable[[Event], None] | None = None
        self._readers: list[threading.Thread] = []
        self._events: queue.SimpleQueue[Event] | None = None
        self._stop = threading.Event()
        self._zs: zenoh.Session | None = None
        self._token: zenoh.LivelinessToken | None = None
        self._hub = hub
        self._mailbox = None if hub is None else Mailbox(self._turn, channel_capacity, self.log, self._dropped)
        self._warn = _RateLimitedLog(self.log)

    # --- lifecycle -------------------------------------------------------
    def open(self) -> Node:
        self._zs = zenoh.open(self.bus.zenoh()) if self._hub is None else self._hub.session
        self._token = self._zs.liveliness().declare_token(keys.alive_key(self.session_id, self.service, self.instance))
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
        """Undeclare everything, then close the session (a hub's: only leave it). Idempotent; an unclosed session hangs at exit."""
        self._stop.set()
        zs, self._zs = self._zs, None
        if zs is None:
            return
        self._stop_readers()
        if self._mailbox is not None:
            self._hub.leave(self._mailbox)  # type: ignore[union-attr]
        for raw in self._raw_subs:
            raw.close()
        self._raw_subs.clear()
        for rec in self._recordings:
            rec.close()
        self._recordings.clear()
        for pub in self._publishers:
            pub.undeclare()
        self._publishers.clear()
        if self._token is not None:
            self._token.undeclare()
            self._token = None
        if self._hub is None:
            zs.close()

    # --- publishing ------------------------------------------------------
    def _declare_publisher(self, key_expr: str, stream: Stream, express: bool, *, local: bool = False) -> zenoh.ext.AdvancedPublisher:
        """``local``: its messages reach this process's nodes by the hub, so Zenoh sends them to other processes only."""
        return declare_publisher(
            self.zenoh_session, key_expr, stream, self.bus.history_of(stream), express=express, remote_only=local and self._hub is not None
        )

    def publisher(self, stream: Stream, name: str | None = None, *, session: str | None = None, express: bool = False) -> Publisher[Any]:
        """A publisher on ``teleassist/<session>/<stream>[/<name>]``: reliable, blocking congestion control.

        ``express`` sends each message in a write of its own; the default lets Zenoh batch under load
        (an idle link sends at once, so latency is the same; see the module docstring).
        """
        key_expr = keys.key(session or self.session_id, stream, name)
        if any(p.key_expr == key_expr for p in self._publishers):
            raise RuntimeError(f"a publisher on {key_expr} exists already: reuse it (two would both count seq from 0)")
        declared = self._declare_publisher(key_expr, stream, express, local=True)
        p: Publisher[Any] = Publisher(self, Stream(stream), key_expr, declared, None if self._hub is None else self._hub.route(key_expr))
        self._publishers.append(p)
        return p

    def put_raw(self, key_expr: str, payload: bytes) -> None:
        """Put already-encoded bytes (replay of logged messages keeps their original header)."""
        self.zenoh_session.put(key_expr, payload, congestion_control=zenoh.CongestionControl.BLOCK)

    def raw_publisher(self, key_expr: str, *, express: bool = False) -> RawPublisher:
        """A declared publisher of encoded bytes on one concrete key, same QoS as :meth:`publisher`."""
        _, stream, _ = keys.parse(key_expr)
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
    ) -> None:
        """Receive ``stream`` (any name, or one ``name``) of this session, decoded by the stream's typed decoder.

        ``latency`` records origin-to-receipt time in ``teleassist_pipeline_latency_seconds``; by
        default only for commands, the end of the pipeline. How old a message may be is the services'
        rule, from its raw sample (:mod:`teleassist.services.freshness`).
        """
        if self._readers:
            raise RuntimeError("subscribe() before run()/events(): a subscription declared later would never be read")
        sess = session or self.session_id
        if name is None:
            key_expr = keys.key(sess, stream)
        elif name == "*":
            key_expr = keys.pattern(sess, stream)
        else:
            key_expr = keys.key(sess, stream, name)
        stream = Stream(stream)
        sub = Subscription(
            key_expr,
            stream,
            decoder(stream),
            session=sess,
            metrics=self.metrics,
            log=self.log,
            drop_stale=drop_stale,
            latency=(stream is Stream.COMMAND) if latency is None else latency,
        )
        sub.subscriber = self.zenoh_session.declare_subscriber(key_expr, zenoh.handlers.FifoChannel(self._capacity))
        self._subs.append(sub)
        if self._mailbox is not None:
            self._hub.join(Inlet(key_expr, sub, self._mailbox))  # type: ignore[union-attr]

    def subscribe_raw(self, key_expr: str, *, capacity: int | None = None) -> RawSubscription:
        """A raw subscription on any key that the caller drains itself (see :class:`~teleassist.bus.subscription.RawSubscription`)."""
        subscriber = self.zenoh_session.declare_subscriber(key_expr, zenoh.handlers.FifoChannel(capacity or self._capacity))
        raw = RawSubscription(key_expr, subscriber)
        self._raw_subs.append(raw)
        return raw

    def record(self, stream: Stream, sink: Sink, *, session: str | None = None) -> Recording:
        """Record ``stream`` of ``session`` (None: of every session) into ``sink``, recovering the history publishers kept.

        ``sink(key_expr, payload, recv_ns)`` runs on Zenoh's thread and must never wait (see
        :mod:`~teleassist.bus.recording`); the recording is closed with the node.
        """
        history = self.bus.history_of(Stream(stream))
        rec = Recording(self.zenoh_session, keys.pattern(session, stream), history, sink, self.log)
        self._recordings.append(rec)
        return rec

    def serve(self, key_expr: str) -> None:
        """Declare a queryable; queries arrive as :class:`~teleassist.bus.events.QueryReceived` events."""
        self._queryables.append(self.zenoh_session.declare_queryable(key_expr, zenoh.handlers.FifoChannel(self._capacity)))

    def reply(self, event: QueryReceived, msg: Header) -> None:
        event.query.reply(event.key_expr, encode(msg))

    def query(self, key_expr: str, payload: bytes = b"", *, timeout_s: float = 1.0) -> list[bytes]:
        """Ask a queryable; the payloads of all replies received within ``timeout_s``."""
        replies = self.zenoh_session.get(key_expr, payload=payload, timeout=timeout_s)
        return [r.ok.payload.to_bytes() for r in replies if r.ok is not None]

    def wait_linked(self, timeout_s: float, *, expect: Collection[str] = (), settle_s: float = 0.05) -> list[str]:
        """Wait until this session's other services are seen from here, at most ``timeout_s``; the tokens seen.

        With ``expect`` (the deployment's instances), until every one of them is seen; without, until the tokens
        seen stop changing (two looks ``settle_s`` apart). A recorder declares its recordings after this, so their
        history query reaches every publisher already on the bus: links to a mesh's peers form one by one, slowly
        on a busy host, and a publisher linked after the query is never asked for what it kept."""
        deadline = time.monotonic() + timeout_s
        own = keys.alive_key(self.session_id, self.service, self.instance)
        wanted = set(expect) - {self.instance}
        seen: list[str] | None = None
        while True:
            now = [k for k in self.alive(timeout_s=min(0.5, timeout_s)) if k != own]
            done = wanted <= {k.rsplit("/", 1)[-1] for k in now} if wanted else bool(now) and now == seen
            if done or time.monotonic() >= deadline or self.stopping:
                return now
            seen = now
            time.sleep(settle_s)

    def alive(self, pattern: str | None = None, *, timeout_s: float = 1.0) -> list[str]:
        """Key expressions of the liveliness tokens currently declared (default: this session's services)."""
        replies = self.zenoh_session.liveliness().get(pattern or keys.alive_pattern(self.session_id), timeout=timeout_s)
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
        """Deliver an event from another thread (e.g. a device reader) in the node's turn; False before ``run`` started or after it ended."""
        deliver = self._deliver
        if deliver is None or self._stop.is_set():
            return False
        deliver(event)
        return True

    def _start_readers(self, handle: Callable[[Event], None]) -> Callable[[Event], None]:
        """One thread per subscription and queryable; each hands its events to ``handle`` in the node's turn.

        Returns that hand-over, for the events of the caller's own thread (ticks; ``inject`` uses it too).
        """
        if any(sub.subscriber is None for sub in self._subs):
            raise RuntimeError("a node runs once: its subscriptions were undeclared when the last run()/events() ended")
        take, give = self._turn.take, self._turn.give

        def deliver(event: Event) -> None:
            take()
            try:
                handle(event)
            finally:
                give(None)

        self._deliver = deliver
        if self._mailbox is not None:
            self._mailbox.start(handle, self.instance)
        for sub in self._subs:
            args = (sub.subscriber.handler, handle, self._turn)
            self._readers.append(threading.Thread(target=sub.read, args=args, name=f"sub:{sub.key_expr}", daemon=True))
        for q in self._queryables:
            self._readers.append(threading.Thread(target=self._read_queries, args=(q,), name=f"query:{q.key_expr}", daemon=True))
        for t in self._readers:
            t.start()
        return deliver

    def _stop_readers(self) -> None:
        if self._mailbox is not None:
            self._mailbox.stop()
        for sub in self._subs:
            if sub.subscriber is not None:
                sub.subscriber.undeclare()
                sub.subscriber = None
        for q in self._queryables:
            q.undeclare()
        self._queryables.clear()
        for t in self._readers:
            t.join(2.0)
        self._readers.clear()

    def _dropped(self, key_expr: str) -> None:
        """One message handed over in-process dropped: this node is too far behind (see :mod:`~teleassist.bus.local`)."""
        label = keys.metric_label(key_expr)
        self.metrics.local_dropped.labels(label).inc()
        self._warn.warning(label + "dropped", f"dropped a message on {key_expr}: {self._capacity} handed over in-process wait already")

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
