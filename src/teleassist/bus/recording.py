"""A recorder's subscription: it recovers what its publishers kept for it, and it never holds Zenoh up.

A :class:`Recording` is a Zenoh advanced subscriber (``zenoh.ext``) on one
stream: on declaration it asks the cache of every publisher it can reach
for the history it has not seen (:mod:`teleassist.bus.history`), holds the
live samples back until the answers are in, and hands the sink each
publisher's samples in order, recovered ones first. So declare it once the
node is linked to the mesh (:meth:`~teleassist.bus.node.Node.wait_linked`).
A jump in a publisher's sample numbers is reported as a miss (counted here;
the recorder sees the hole in the header's ``seq`` too).

Publishers are not detected late (``detect_late_publishers``): that path
raced the first history query, and a publisher found during it lost its
history to its first live sample (``benchmarks/notes.md``). A publisher that
links after the declaration is a service that started later, whose
messages start arriving live from its first.

Each sample goes to ``sink(key_expr, payload, recv_ns)`` on Zenoh's own
thread, so the sink must never wait (the logger's takes the sample into
memory or counts it as dropped): a recorder that falls behind can never
fill a channel, stall the network thread and so push back on the
publishers of the control path.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import Any

import zenoh
import zenoh.ext

from teleassist.bus.history import History

Sink = Callable[[str, bytes, int], None]
"""``sink(key_expr, payload, recv_ns)``, called on Zenoh's thread: it must return at once."""


class Recording:
    """One advanced subscription handing every sample to a sink; :meth:`close` undeclares it."""

    def __init__(self, session: zenoh.Session, key_expr: str, history: History, sink: Sink, log: logging.Logger) -> None:
        self.key_expr = key_expr
        self.missed = 0
        """Samples Zenoh reported lost for good (the publisher's cache no longer held them)."""
        now = time.time_ns

        def on_sample(sample: Any) -> None:
            try:
                sink(str(sample.key_expr), sample.payload.to_bytes(), now())
            except Exception:  # never into Zenoh's thread
                log.exception("recording a sample on %s failed", key_expr)

        self._sub: Any = zenoh.ext.declare_advanced_subscriber(
            session,
            key_expr,
            on_sample,
            history=zenoh.ext.HistoryConfig(detect_late_publishers=False, max_samples=history.samples, max_age=history.age_s),
            subscriber_detection=True,
        )
        self._misses: Any = self._sub.sample_miss_listener(self._on_miss)

    def _on_miss(self, miss: Any) -> None:
        self.missed += miss.nb

    def close(self) -> None:
        """Undeclare; no sample reaches the sink afterwards. Idempotent."""
        sub, self._sub = self._sub, None
        if sub is not None:
            self._misses.undeclare()
            sub.undeclare()
