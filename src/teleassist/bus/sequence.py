"""Per-publisher sequence tracking: gaps, duplicates and out-of-order messages.

A publisher incarnation is (source, boot_ns) and counts ``seq`` from 0 on each
key expression. A restart shows up as a new boot_ns, not as a gap; a message
from an older incarnation than the newest one seen is stale.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import msgspec


class Verdict(enum.Enum):
    FIRST = "first"
    """The first message seen from this publisher incarnation."""
    IN_ORDER = "in_order"
    GAP = "gap"
    """Accepted, but messages before it were never received."""
    DUPLICATE = "duplicate"
    OUT_OF_ORDER = "out_of_order"
    STALE = "stale"
    """From an incarnation older than the newest one seen for this source and key."""

    @property
    def accepted(self) -> bool:
        return self in (Verdict.FIRST, Verdict.IN_ORDER, Verdict.GAP)


class Observation(msgspec.Struct, frozen=True, gc=False):
    """The verdict on one message; all but GAP are shared singletons (this runs per message)."""

    verdict: Verdict
    missing: int = 0
    """For GAP: how many sequence numbers were skipped."""


FIRST = Observation(Verdict.FIRST)
IN_ORDER = Observation(Verdict.IN_ORDER)
"""The verdicts of almost every message: a caller on the hot path tests ``obs is IN_ORDER`` before looking at the verdict."""
_DUPLICATE = Observation(Verdict.DUPLICATE)
_OUT_OF_ORDER = Observation(Verdict.OUT_OF_ORDER)
_STALE = Observation(Verdict.STALE)


@dataclass(slots=True)
class Track:
    """What is known of one publisher incarnation on one key."""

    boot_ns: int
    last_seq: int


class SequenceTracker:
    """Classifies each (key, source, boot_ns, seq) against what was seen before. Pure state, no I/O.

    Almost every message is the next one of the previous message's publisher,
    so :meth:`observe` asks that publisher's track first (``last``, of
    ``last_source`` on ``last_key``) and looks the (key, source) up only for
    any other message (:meth:`_classify`). A subscription's reader makes that
    first test itself, inline (a call costs each message ~600 instructions),
    and calls :meth:`observe` only when it fails.
    """

    __slots__ = ("_tracks", "last", "last_key", "last_source")

    def __init__(self) -> None:
        self._tracks: dict[tuple[str, str], Track] = {}
        self._forget_last()

    def observe(self, key_expr: str, source: str, boot_ns: int, seq: int) -> Observation:
        """The verdict on one message, which is then remembered (a reader calls this once per message)."""
        last = self.last
        if seq == last.last_seq + 1 and boot_ns == last.boot_ns and source == self.last_source and key_expr == self.last_key:
            last.last_seq = seq
            return IN_ORDER
        return self._classify(key_expr, source, boot_ns, seq)

    def _classify(self, key_expr: str, source: str, boot_ns: int, seq: int) -> Observation:
        """The verdict from the (key, source)'s track, which becomes the last publisher's."""
        track = self._tracks.get((key_expr, source))
        # a newer incarnation, or one that starts at seq 0 after the wall clock stepped back
        if track is None or boot_ns > track.boot_ns or (boot_ns != track.boot_ns and seq == 0):
            track = self._tracks[(key_expr, source)] = Track(boot_ns, seq)
            verdict = FIRST  # a first message with seq > 0 means we joined late: that is not a loss we caused
        elif boot_ns < track.boot_ns:
            verdict = _STALE
        elif seq == track.last_seq + 1:
            track.last_seq = seq
            verdict = IN_ORDER
        elif seq > track.last_seq:
            verdict = Observation(Verdict.GAP, missing=seq - track.last_seq - 1)
            track.last_seq = seq
        else:
            verdict = _DUPLICATE if seq == track.last_seq else _OUT_OF_ORDER
        self.last, self.last_key, self.last_source = track, key_expr, source
        return verdict

    def _forget_last(self) -> None:
        """No last publisher: the next message is looked up (a key of None matches none)."""
        self.last, self.last_key, self.last_source = Track(0, 0), None, None

    def snapshot(self) -> list[tuple[str, str, int, int]]:
        """``(key_expr, source, boot_ns, last_seq)`` per tracked publisher: what a restarted
        recorder needs to see the messages it missed while down as a gap, not as a new start."""
        return [(k, src, t.boot_ns, t.last_seq) for (k, src), t in self._tracks.items()]

    def restore(self, tracks: list[tuple[str, str, int, int]]) -> None:
        """Continue from a :meth:`snapshot`."""
        self._tracks = {(k, src): Track(boot_ns, last_seq) for k, src, boot_ns, last_seq in tracks}
        self._forget_last()
