"""How much of each stream its publishers keep for a recorder that missed it (a restarted logger).

Every publisher is a Zenoh *advanced* publisher (``zenoh.ext``): it keeps its
last ``samples`` messages in a cache that answers history queries, numbers
its samples so a subscriber detects a miss and tells history from live
messages, and announces itself by a liveliness token so a subscriber that
joined late finds it. The logger subscribes with Zenoh's advanced
subscriber, which asks every publisher it finds for what it has not seen
(no older than ``age_s``) and delivers it in order before the live
messages. Nothing here resends anything by hand.

No heartbeat-driven recovery: on a reliable link nothing is lost between
two live peers, and under a flood a heartbeat overtook the samples it
counted, so the subscriber asked the cache for samples still on their way,
found them rolled out, and dropped the originals when they came
(``benchmarks/notes.md``).

The cache is bounded by count (Zenoh's cache has no age); a recovering
subscriber bounds it by age. The defaults cover at least 10 s of each
stream at its nominal rate (the lock-step demo at 4x runs the control
streams at about 200 messages/s) with a margin; a deployment changes one
stream with ``[bus.history.<stream>]``.
"""

from __future__ import annotations

import msgspec

from teleassist.schemas import Stream


class History(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The history of one stream: what each publisher caches, and how far back a recovering subscriber asks."""

    samples: int = 256
    """Messages each publisher of the stream keeps (its memory is bounded by this times the message size)."""
    age_s: float = 60.0
    """A recovering subscriber asks for no message older than this, seconds."""

    def __post_init__(self) -> None:
        if self.samples < 1 or self.age_s <= 0:
            raise msgspec.ValidationError("history: samples must be at least 1 and age_s positive")


_CONTROL_RATE = History(samples=8192)
"""The streams that follow every raw sample or robot frame: 40 s at 200/s."""

DEFAULT_HISTORY: dict[Stream, History] = {
    Stream.RAW: _CONTROL_RATE,
    Stream.MEASURED: _CONTROL_RATE,
    Stream.INFERENCE: _CONTROL_RATE,
    Stream.DECISION: _CONTROL_RATE,
    Stream.COMMAND: _CONTROL_RATE,
    Stream.STATE: _CONTROL_RATE,
    Stream.SYNC: _CONTROL_RATE,
    Stream.PROBE: _CONTROL_RATE,
    Stream.HEARTBEAT: History(samples=1024),  # one publisher per service, 20 beats/s
    Stream.TRIAL: History(),
    Stream.CONTROL: History(),
    Stream.CALIBRATION: History(samples=1024),
    Stream.SESSION: History(),
    Stream.QUESTIONNAIRE: History(),
    Stream.MODEL: History(samples=16),  # announcements of a few kB each, one per model saved
}
"""Every stream's history unless the deployment's ``[bus.history]`` says otherwise."""
