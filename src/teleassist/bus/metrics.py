"""Prometheus metrics of one bus node, in a registry of its own (never the global one).

Labels are bounded: ``key_expr`` is the key with the session replaced by
``*`` (see :func:`teleassist.schemas.keys.metric_label`), never a session
id, sequence number or participant.
"""

from __future__ import annotations

from prometheus_client import CollectorRegistry, Counter, Histogram, Info

from teleassist import __version__

LATENCY_BUCKETS = (5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 0.1, 0.2, 0.5)
"""50 µs … 0.5 s: the scale of one hop to a whole pipeline, not web requests."""


class BusMetrics:
    """The counters every node keeps; services add their own to ``registry``."""

    def __init__(self, registry: CollectorRegistry, service: str) -> None:
        self.registry = registry
        Info("teleassist_build", "Version of teleassist running in this process.", registry=registry).info(
            {"version": __version__, "service": service}
        )
        self.published = Counter("teleassist_bus_messages_published_total", "Messages published.", ["key_expr"], registry=registry)
        self.received = Counter("teleassist_bus_messages_received_total", "Messages received and decoded.", ["key_expr"], registry=registry)
        self.decode_errors = Counter(
            "teleassist_bus_decode_errors_total", "Messages that did not decode or validate, by reason.", ["key_expr", "reason"], registry=registry
        )
        self.gaps = Counter(
            "teleassist_bus_sequence_gaps_total", "Messages never received, from skipped sequence numbers.", ["key_expr"], registry=registry
        )
        self.rejected = Counter(
            "teleassist_bus_sequence_rejected_total", "Duplicate, out-of-order or stale messages dropped.", ["key_expr", "verdict"], registry=registry
        )
        self.latency = Histogram(
            "teleassist_pipeline_latency_seconds",
            "Time from the originating raw sample (origin_ns) to receipt of a message (commands by default).",
            ["stream"],
            buckets=LATENCY_BUCKETS,
            registry=registry,
        )
