"""The logger's receive buffer: Zenoh's threads put samples in, the WAL writer takes them out, and nobody ever waits.

Zenoh hands each sample to :meth:`Inbox.put` on its own network thread
(:mod:`teleassist.bus.recording`), which must return at once whatever the
disk does: if the WAL writer is stuck (a stalled or slow disk) the samples
pile up here up to ``max_bytes`` and beyond that are dropped and counted per
session and stream (:class:`Overflow`). Nothing the logger has written to
its WAL is affected, and the publishers of the control path are never
slowed. The writer records every overflow in the WAL as a note
(:func:`overflow_record`), which lands as ``overflow`` rows in the lake's
``_gaps`` table, and the sequence numbers say which publishers' messages
are missing.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

import msgspec

from teleassist.bus import RawRecord

OVERFLOW_PREFIX = "@overflow/"
"""WAL key of an overflow note: ``@overflow/<session>/<stream>`` (never a bus key: Zenoh reserves ``@``)."""


@dataclass
class Overflow:
    """Samples of one session's stream dropped because the inbox was full."""

    count: int
    first_ns: int
    last_ns: int


class Inbox:
    """Samples received and not yet written to the WAL, bounded by payload bytes (see the module docstring)."""

    def __init__(self, max_bytes: int) -> None:
        self.max_bytes = max_bytes
        self._ready = threading.Condition(threading.Lock())
        self._records: list[RawRecord] = []
        self._bytes = 0
        self._last_ns = 0
        self._overflow: dict[tuple[str, str], Overflow] = {}
        self.dropped: dict[str, int] = {}
        """Samples dropped so far per stream, over the inbox's life (the metrics' view)."""
        self._closed = False

    @property
    def bytes(self) -> int:
        """Payload bytes waiting now."""
        return self._bytes

    def put(self, key_expr: str, payload: bytes, recv_ns: int) -> None:
        """Take one sample, or count it as dropped when full; never waits for the writer.

        Zenoh calls this from several threads, each with the time it took the sample: the times are kept in
        the order the samples come in here (a later one is never before an earlier), so every WAL block and
        every part is sorted by ``recv_ns`` (out of order, compaction must sort a partition in memory).
        """
        with self._ready:
            if recv_ns < self._last_ns:
                recv_ns = self._last_ns
            self._last_ns = recv_ns
            if self._bytes + len(payload) > self.max_bytes:
                self._drop(key_expr, recv_ns)
                return
            self._records.append((key_expr, payload, recv_ns))
            self._bytes += len(payload)
            if len(self._records) == 1:
                self._ready.notify()

    def _drop(self, key_expr: str, recv_ns: int) -> None:
        parts = key_expr.split("/")
        session, stream = (parts[1], parts[2]) if len(parts) > 2 else ("", key_expr)
        o = self._overflow.get((session, stream))
        if o is None:
            self._overflow[(session, stream)] = Overflow(1, recv_ns, recv_ns)
        else:
            o.count += 1
            o.last_ns = recv_ns
        self.dropped[stream] = self.dropped.get(stream, 0) + 1

    def take(self, timeout_s: float) -> tuple[list[RawRecord], dict[tuple[str, str], Overflow]]:
        """Everything waiting, and the overflow since the last take; waits at most ``timeout_s`` for a first sample."""
        with self._ready:
            if not self._records and not self._closed:
                self._ready.wait(timeout_s)
            records, self._records, self._bytes = self._records, [], 0
            overflow, self._overflow = self._overflow, {}
        return records, overflow

    def close(self) -> None:
        """Wake the writer for the last :meth:`take`; later puts are dropped (the subscriptions are closed first)."""
        with self._ready:
            self._closed = True
            self.max_bytes = -1
            self._ready.notify_all()

    @property
    def closed(self) -> bool:
        return self._closed


def overflow_record(session: str, stream: str, o: Overflow) -> RawRecord:
    """The WAL note of one overflow: ``[count, first_ns, last_ns]`` as MessagePack."""
    return (f"{OVERFLOW_PREFIX}{session}/{stream}", msgspec.msgpack.encode([o.count, o.first_ns, o.last_ns]), o.last_ns)


def parse_overflow(key: str, payload: bytes) -> tuple[str, str, Overflow]:
    """``(session, stream, overflow)`` of a note written by :func:`overflow_record`."""
    session, _, stream = key[len(OVERFLOW_PREFIX) :].partition("/")
    count, first_ns, last_ns = msgspec.msgpack.decode(payload, type=tuple[int, int, int])
    return session, stream, Overflow(count, first_ns, last_ns)
