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
"""The verdicts of almost every message: callers test ``obs is IN_ORDER`` before looking at the verdict
(an enum member or property lookup costs ~0.5 µs on Python 3.11, a noticeable share of a hop)."""
_DUPLICATE = Observation(Verdict.DUPLICATE)
_OUT_OF_ORDER = Observation(Verdict.OUT_OF_ORDER)
_STALE = Observation(Verdict.STALE)


@dataclass(slots=True)
class Track:
    """What is known of one publisher incarnation on one key."""

    boot_ns: int
    last_seq: int


class SequenceTracker:
    """Classifies each (key, source, boot_ns, seq) against what was seen before. Pure state, no I/O."""

    __slots__ = ("_tracks",)

    def __init__(self) -> None:
        self._tracks: dict[tuple[str, str], Track] = {}

    def observe(self, key_expr: str, source: str, boot_ns: int, seq: int) -> Observation:
        track = self._tracks.get((key_expr, source))
        # a newer incarnation, or one that starts at seq 0 after the wall clock stepped back
        if track is None or boot_ns > track.boot_ns or (boot_ns != track.boot_ns and seq == 0):
            self._tracks[(key_expr, source)] = Track(boot_ns, seq)
            # a first message with seq > 0 means we joined late: that is not a loss we caused
            return FIRST
        if boot_ns < track.boot_ns:
            return _STALE
        expected = track.last_seq + 1
        if seq == expected:
            track.last_seq = seq
            return IN_ORDER
        if seq > expected:
            track.last_seq = seq
            return Observation(Verdict.GAP, missing=seq - expected)
        return _DUPLICATE if seq == track.last_seq else _OUT_OF_ORDER

    def track(self, key_expr: str, source: str) -> Track | None:
        """The state :meth:`observe` keeps for one publisher (None before its first message).

        For a reader's in-order fast path: while ``boot_ns`` is the track's and
        ``seq`` is ``last_seq + 1``, the verdict is IN_ORDER and the reader may
        set ``last_seq`` itself (observe replaces a track only for a new incarnation).
        """
        return self._tracks.get((key_expr, source))

    def snapshot(self) -> list[tuple[str, str, int, int]]:
        """``(key_expr, source, boot_ns, last_seq)`` per tracked publisher: what a restarted
        recorder needs to see the messages it missed while down as a gap, not as a new start."""
        return [(k, src, t.boot_ns, t.last_seq) for (k, src), t in self._tracks.items()]

    def restore(self, tracks: list[tuple[str, str, int, int]]) -> None:
        """Continue from a :meth:`snapshot`."""
        self._tracks = {(k, src): Track(boot_ns, last_seq) for k, src, boot_ns, last_seq in tracks}
