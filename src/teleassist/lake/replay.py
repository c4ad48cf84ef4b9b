"""Re-publishing a logged session: the log player behind ``teleassist replay``.

Two ways to put a logged message back on the bus:

* **verbatim** (default): the original bytes, header and all (source,
  boot_ns, seq, t_ns, origin_ns), on the original key — or on the same key
  under another session id with ``as_session``. A consumer cannot tell it
  from the original, which is what re-running a recorded session needs.
* **restamp**: the message is published afresh through a runtime publisher
  of this replay node (new source, boot_ns, seq and t_ns; ``origin_ns``
  shifted so that ``t_ns - origin_ns`` is kept). Needed for ``loop``: a
  consumer drops a repeated sequence number as a duplicate.

*Replacing a live source* is a replay of just that source's streams into a
session where the live source is not running, optionally with fields
overridden (``overrides``): e.g. the measured actions, robot states and
per-trial assistance settings of a no-assistance session, replayed with
``as_session`` into a fresh session where only inference and policy run, and
with ``control.policy = "corrective"``, give the decisions the corrective
policy would have taken on exactly those inputs (counterfactual analysis),
logged like any live session.

Timing follows the logged ``recv_ns`` scaled by ``speed``; ``speed = 0``
publishes as fast as the bus accepts (blocking congestion control, so no
consumer is overrun).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import msgspec

from teleassist.bus import Node, Publisher, RawPublisher
from teleassist.errors import UsageError
from teleassist.lake import reader
from teleassist.schemas import STREAM_TYPES, Header, Stream, encode, keys


class ReplayOptions(msgspec.Struct, kw_only=True, frozen=True):
    session: str
    """The logged session to replay."""
    streams: tuple[Stream, ...] = ()
    """Streams to replay; empty: every logged stream except heartbeats."""
    start_s: float = 0.0
    """Skip messages received earlier than this many seconds after the session's first message."""
    end_s: float | None = None
    """Stop after this many seconds from the session's first message (None: to the end)."""
    speed: float = 1.0
    """Time scale: 2.0 twice as fast; 0 as fast as possible."""
    loop: int = 1
    """Passes over the selection; 0 repeats until stopped (needs ``restamp``)."""
    as_session: str | None = None
    """Publish under this session id instead of the logged one."""
    restamp: bool = False
    """Publish with fresh headers from this node (see the module docstring)."""
    wait_matched_s: float = 2.0
    """Wait up to this long, s, for a subscriber on every key before starting."""
    overrides: tuple[tuple[Stream, str, Any], ...] = ()
    """``(stream, field, value)``: replayed messages of ``stream`` carry ``value`` in ``field`` (validated)."""

    def __post_init__(self) -> None:
        if self.speed < 0:
            raise UsageError("--speed must be >= 0 (0: as fast as possible)")
        if self.loop != 1 and not self.restamp:
            raise UsageError("--loop needs --restamp: consumers drop a repeated sequence number as a duplicate")
        if self.end_s is not None and self.end_s < self.start_s:
            raise UsageError("--end must not be before --start")
        if self.as_session is not None:
            try:
                keys.check_segment(self.as_session, "session id")
            except ValueError as exc:
                raise UsageError(str(exc)) from None
        for stream, name, _ in self.overrides:
            if name in HEADER_FIELDS:
                raise UsageError(
                    f"--override {stream.value}.{name}: header fields are set by the replay itself (see --restamp, --as-session)"
                )
            if not any(name in cls.__struct_fields__ for cls in STREAM_TYPES[stream]):
                fields = sorted({f for cls in STREAM_TYPES[stream] for f in cls.__struct_fields__} - HEADER_FIELDS)
                raise UsageError(f"--override: stream {stream.value!r} has no field {name!r}; its fields: {', '.join(fields)}")


HEADER_FIELDS = frozenset(Header.__struct_fields__)


def _overrider(overrides: tuple[tuple[Stream, str, Any], ...]) -> Callable[[Stream, Header], Header]:
    """A function applying the overrides of one stream to a message, validated like a received one."""
    by_stream: dict[Stream, dict[str, Any]] = {}
    for stream, name, value in overrides:
        by_stream.setdefault(stream, {})[name] = value

    def apply(stream: Stream, msg: Header) -> Header:
        changes = by_stream.get(stream)
        if not changes:
            return msg
        data = msgspec.to_builtins(msg)
        data.update({k: v for k, v in changes.items() if k in type(msg).__struct_fields__})
        try:
            return msgspec.convert(data, type(msg))
        except msgspec.ValidationError as exc:
            raise UsageError(f"--override on {stream.value}: {exc}") from None

    return apply


class ReplayStats(msgspec.Struct, kw_only=True):
    published: int = 0
    passes: int = 0
    duration_s: float = 0.0
    keys: int = 0
    unmatched: list[str] = []
    """Keys that had no subscriber when the replay started."""


DEFAULT_EXCLUDED = (Stream.HEARTBEAT,)
"""Not replayed unless asked for: heartbeats belong to the processes of the original run."""


class _Sink:
    """Publishes one logged message the configured way, on publishers declared up front."""

    def __init__(
        self, node: Node, key_exprs: list[str], target: str, restamp: bool, overrides: tuple[tuple[Stream, str, Any], ...]
    ) -> None:
        self.target = target
        self.restamp = restamp
        self.override = _overrider(overrides)
        self.pubs: dict[str, Publisher[Header] | RawPublisher] = {}
        self.streams: dict[str, Stream] = {}
        for k in key_exprs:
            _, stream, name = keys.parse(k)
            self.streams[k] = stream
            self.pubs[k] = node.publisher(stream, name, session=target) if restamp else node.raw_publisher(keys.key(target, stream, name))

    def send(self, key: str, msg: Header) -> None:
        msg = self.override(self.streams[key], msg)
        msg.session = self.target
        pub = self.pubs[key]
        if isinstance(pub, RawPublisher):
            pub.put(encode(msg))
        else:
            pub.publish(msg, origin_ns=time.time_ns() - (msg.t_ns - msg.origin_ns) if msg.origin_ns else None)


def replay(node: Node, lake: Path, opts: ReplayOptions, *, on_message: Callable[[str, Header], None] | None = None) -> ReplayStats:
    """Replay ``opts.session`` from ``lake`` through ``node`` until done or ``node.request_stop()``."""
    streams = list(opts.streams) or [s for s in reader.session_streams(lake, opts.session) if s not in DEFAULT_EXCLUDED]
    first, last = reader.span(lake, opts.session, streams)
    start_ns = first + int(opts.start_s * 1e9)
    end_ns = last if opts.end_s is None else min(last, first + int(opts.end_s * 1e9))
    key_exprs = sorted({k for s in streams for k in reader.keys(lake, opts.session, s, start_ns, end_ns)})
    sink = _Sink(node, key_exprs, opts.as_session or opts.session, opts.restamp, opts.overrides)
    stats = ReplayStats(keys=len(key_exprs))
    deadline = time.monotonic() + opts.wait_matched_s
    for k, pub in sink.pubs.items():
        if not pub.wait_matched(max(0.0, deadline - time.monotonic())):
            stats.unmatched.append(k)
    t_begin = time.monotonic()
    while opts.loop == 0 or stats.passes < opts.loop:
        t0 = time.monotonic()
        for recv_ns, key, msg in reader.read_session(lake, opts.session, streams, start_ns, end_ns):
            if node.stopping:
                stats.duration_s = time.monotonic() - t_begin
                return stats
            if opts.speed:
                delay = t0 + (recv_ns - start_ns) / 1e9 / opts.speed - time.monotonic()
                if delay > 0:
                    time.sleep(delay)
            sink.send(key, msg)
            stats.published += 1
            if on_message is not None:
                on_message(key, msg)
        stats.passes += 1
    stats.duration_s = time.monotonic() - t_begin
    return stats
