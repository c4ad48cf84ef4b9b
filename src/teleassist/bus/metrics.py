"""Prometheus metrics of one bus node, in a registry of its own (never the global one).

Labels are bounded: ``key_expr`` is the key with the session replaced by
``*`` (see :func:`teleassist.schemas.keys.metric_label`), never a session
id, sequence number or participant.
"""

from __future__ import annotations

from collections import Counter as Tally
from collections.abc import Callable, Iterable, Iterator

from prometheus_client import CollectorRegistry, Counter, Histogram, Info
from prometheus_client.core import CounterMetricFamily, Metric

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
        self.published_sources: list[Callable[[], Iterable[tuple[str, int]]]] = []
        self.received_sources: list[Callable[[], Iterable[tuple[str, int]]]] = []
        registry.register(_Tallies("teleassist_bus_messages_published_total", "Messages published.", self.published_sources))
        registry.register(_Tallies("teleassist_bus_messages_received_total", "Messages received, decoded and accepted.", self.received_sources))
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


class _Tallies:
    """A counter family read at scrape time from plain per-key ints.

    Every message passes through these counts, so they are ints owned by one
    thread each (a publisher, a subscription's reader) instead of
    prometheus Counters, whose ``inc`` takes a lock and costs microseconds.
    """

    def __init__(self, name: str, documentation: str, sources: list[Callable[[], Iterable[tuple[str, int]]]]) -> None:
        self._name = name
        self._doc = documentation
        self._sources = sources

    def collect(self) -> Iterator[Metric]:
        total: Tally[str] = Tally()
        for source in self._sources:
            for label, n in source():
                total[label] += n
        family = CounterMetricFamily(self._name, self._doc, labels=["key_expr"])
        for label, n in sorted(total.items()):
            family.add_metric([label], n)
        yield family
