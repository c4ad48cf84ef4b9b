"""Subscriptions: a typed one whose reader thread checks each message before the service sees it, and a raw one its owner drains.

A :class:`Subscription`'s reader decodes each payload with its stream's typed
decoder and checks it; a message that does not decode or names another
session is counted and logged and the service carries on. Sequence gaps are
counted; duplicates, out-of-order and stale messages are counted and
dropped, so a replayed or reordered command never moves the robot. How old
input may be is no check of the bus: the services judge it from the raw
sample (:mod:`teleassist.services.freshness`, the one rule).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import msgspec
import zenoh

from teleassist.bus.events import Event, Received
from teleassist.bus.metrics import BusMetrics
from teleassist.bus.sequence import IN_ORDER, Observation, SequenceTracker, Verdict
from teleassist.bus.turn import Turn
from teleassist.schemas import Stream, keys

MAX_PAYLOAD = 2 << 20
"""Payloads above 2 MiB are rejected before decoding (the largest message, a user model, is a few kB)."""


@dataclass(frozen=True, slots=True)
class _KeyCounters:
    """What one concrete key's messages update, looked up once per key (a family's ``labels()`` is a lookup per call)."""

    label: str
    received: Any
    latency: Any | None
    """None unless the subscription measures latency."""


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


class Subscription:
    """One typed subscription of a node: its checks, its sequence tracker, and :meth:`read`, its reader thread's loop.

    ``session`` is the session in the key expression (a header naming another
    is rejected); ``latency`` records origin-to-receipt time; ``drop_stale``
    drops duplicate, out-of-order and stale messages (else only counts them).
    """

    def __init__(
        self,
        key_expr: str,
        stream: Stream,
        decoder: msgspec.msgpack.Decoder[Any],
        *,
        session: str,
        metrics: BusMetrics,
        log: logging.Logger,
        drop_stale: bool = True,
        latency: bool = False,
    ) -> None:
        self.key_expr, self.stream, self.decoder, self.session = key_expr, stream, decoder, session
        self.drop_stale, self.latency = drop_stale, latency
        self.subscriber: Any = None
        """The Zenoh subscriber, once declared (None again once undeclared)."""
        self.tracker = SequenceTracker()
        """Only the reader thread touches it."""
        self._local = SequenceTracker()
        """The tracker of messages handed over in-process (:meth:`accept`), touched only in the node's turn."""
        self._metrics, self._log, self._warn = metrics, log, _RateLimitedLog(log)
        self._counters: dict[str, _KeyCounters] = {}

    def read(self, samples: Iterable[Any], handle: Callable[[Event], None], turn: Turn) -> None:
        """Check each of ``samples`` (a Zenoh channel) and hand the message's event to ``handle`` in its ``turn``.

        Every Python step here costs most right after a wake (other processes
        ran meanwhile), so an in-order message runs only these checks (the
        tracker's in-order test among them, inline), and a message's objects
        are freed before the wait for the next sample, not after its wake.
        """
        decode, observe, now = self.decoder.decode, self.tracker.observe, time.time_ns
        tracker = self.tracker
        session = self.session
        take, give = turn.take, turn.give
        reject = self._reject
        fixed = None if "*" in self.key_expr else self.key_expr  # a concrete key is every sample's: no str() per message
        counted = c = received = latency = None
        for sample in samples:
            try:
                key_expr = fixed or str(sample.key_expr)
                payload = sample.payload.to_bytes()
                recv_ns = now()
                if key_expr != counted:  # always the same on a concrete key
                    c, counted = self._counters.get(key_expr) or self._count(key_expr), key_expr
                    received, latency = c.received, c.latency
                if len(payload) > MAX_PAYLOAD:
                    reject(c, "oversized", f"rejected {len(payload)}-byte payload on {key_expr}: over {MAX_PAYLOAD} bytes")
                    continue
                try:
                    msg = decode(payload)
                except msgspec.DecodeError as exc:
                    reason = "invalid" if isinstance(exc, msgspec.ValidationError) else "undecodable"
                    reject(c, reason, f"rejected message on {key_expr}: {exc}")
                    continue
                if msg.session != session:
                    reject(c, "session_mismatch", f"rejected message on {key_expr}: header session {msg.session!r} does not match the key")
                    continue
                last, seq = tracker.last, msg.seq
                if (
                    seq == last.last_seq + 1
                    and msg.boot_ns == last.boot_ns
                    and msg.source == tracker.last_source
                    and key_expr == tracker.last_key
                ):
                    last.last_seq = seq  # observe()'s in-order shortcut, inline
                    obs = IN_ORDER
                else:
                    obs = observe(key_expr, msg.source, msg.boot_ns, seq)
                    if obs is not IN_ORDER and not self._sequence_ok(obs, c, key_expr, msg):
                        continue
                received.value += 1
                if latency is not None and msg.origin_ns and recv_ns > msg.origin_ns:
                    latency.observe((recv_ns - msg.origin_ns) * 1e-9)
                event = Received(key_expr, msg, recv_ns, obs)
                take()
                try:
                    handle(event)
                finally:
                    give(None)
            except Exception:  # a failing check or handler must not end the subscription
                self._log.exception("delivery of a message on %s failed", self.key_expr)
            finally:
                sample = payload = msg = event = None  # freed before the wait, not after the next wake

    def accept(self, key_expr: str, msg: Any, recv_ns: int) -> Received | None:
        """The checks :meth:`read` makes after its decode, for a message handed over in-process
        (:mod:`teleassist.bus.local`): the event to hand the service, or None when the message is rejected or
        dropped. Called in the node's turn. (``read`` keeps its own copy inline: a call costs each
        received message ~600 instructions.)

        Sequences are tracked apart from the reader's (whose tracker is its thread's alone): a local
        publisher's messages never come through Zenoh, so no publisher is in both.
        """
        c = self._counters.get(key_expr) or self._count(key_expr)
        if msg.session != self.session:
            self._reject(c, "session_mismatch", f"rejected message on {key_expr}: header session {msg.session!r} does not match the key")
            return None
        tracker = self._local
        last, seq = tracker.last, msg.seq
        if seq == last.last_seq + 1 and msg.boot_ns == last.boot_ns and msg.source == tracker.last_source and key_expr == tracker.last_key:
            last.last_seq = seq  # observe()'s in-order shortcut, inline, as in read()
            obs = IN_ORDER
        else:
            obs = tracker.observe(key_expr, msg.source, msg.boot_ns, seq)
            if obs is not IN_ORDER and not self._sequence_ok(obs, c, key_expr, msg):
                return None
        c.received.value += 1
        if c.latency is not None and msg.origin_ns and recv_ns > msg.origin_ns:
            c.latency.observe((recv_ns - msg.origin_ns) * 1e-9)
        return Received(key_expr, msg, recv_ns, obs)

    def _count(self, key_expr: str) -> _KeyCounters:
        label = keys.metric_label(key_expr)
        latency = self._metrics.latency.labels(self.stream.value) if self.latency else None
        c = self._counters[key_expr] = _KeyCounters(label, self._metrics.received.labels(label), latency)
        return c

    def _reject(self, c: _KeyCounters, reason: str, message: str) -> None:
        self._metrics.decode_errors.labels(c.label, reason).inc()
        self._warn.warning(c.label + reason, message)

    def _sequence_ok(self, obs: Observation, c: _KeyCounters, key_expr: str, msg: Any) -> bool:
        """Count a verdict other than in order; False when the message is to be dropped."""
        verdict = obs.verdict
        if verdict is Verdict.GAP:
            self._metrics.gaps.labels(c.label).inc(obs.missing)
        elif not verdict.accepted:
            self._metrics.rejected.labels(c.label, verdict.value).inc()
            if self.drop_stale:
                self._warn.warning(
                    c.label + verdict.value, f"dropped {verdict.value} message seq={msg.seq} from {msg.source} on {key_expr}"
                )
                return False
        return True


RawRecord = tuple[str, bytes, int]
"""``(key_expr, payload, recv_ns)``: one sample as a recorder sees it, undecoded."""


class RawSubscription:
    """A subscription its owner drains in batches from its own thread (the logger, spy, echo).

    No decode, no sequence check, no per-message event: a recorder's hot loop
    is ``while batch := sub.recv_batch(): ...``. The FIFO channel is bounded,
    so a reader that falls behind pushes back on publishers (blocking
    congestion control) instead of losing messages.
    """

    __slots__ = ("_handler", "_subscriber", "key_expr")

    def __init__(self, key_expr: str, subscriber: Any) -> None:
        self.key_expr = key_expr
        self._subscriber = subscriber
        self._handler = subscriber.handler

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
        subscriber, self._subscriber = self._subscriber, None
        if subscriber is not None:
            subscriber.undeclare()
