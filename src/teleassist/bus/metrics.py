"""Prometheus metrics of one bus node, in a registry of its own (never the global one).

Labels are bounded: ``key_expr`` is the key with the session replaced by
``*`` (see :func:`teleassist.schemas.keys.metric_label`), never a session
id, sequence number or participant.

The per-message counters and the latency histogram are plain integers kept
by the node and read by a collector when ``/metrics`` is scraped: every
message passes through them, and prometheus_client's own Counter and
Histogram take a lock and check observability on each call, a noticeable
share of a hop. The exposition is the same.
"""

from __future__ import annotations

import bisect
from collections.abc import Iterator

from prometheus_client import CollectorRegistry, Info
from prometheus_client.core import CounterMetricFamily, HistogramMetricFamily, Metric
from prometheus_client.registry import Collector

from teleassist import __version__

LATENCY_BUCKETS = (5e-5, 1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 5e-3, 1e-2, 2e-2, 5e-2, 0.1, 0.2, 0.5)
"""50 µs … 0.5 s: the scale of one hop to a whole pipeline, not web requests."""


class CounterChild:
    """One labelled counter: an integer. Each is incremented by one thread (its subscription's reader, or in the node's turn)."""

    __slots__ = ("value",)

    def __init__(self) -> None:
        self.value = 0

    def inc(self, amount: int = 1) -> None:
        self.value += amount


class HistogramChild:
    """One labelled histogram: bucket counts and the sum."""

    __slots__ = ("_bounds", "counts", "sum")

    def __init__(self, bounds: tuple[float, ...]) -> None:
        self._bounds = bounds
        self.counts = [0] * (len(bounds) + 1)
        self.sum = 0.0

    def observe(self, value: float) -> None:
        self.counts[bisect.bisect_left(self._bounds, value)] += 1
        self.sum += value


class _Family:
    def __init__(self, name: str, documentation: str, labels: tuple[str, ...]) -> None:
        self.name, self.documentation, self.labelnames = name, documentation, labels
        self.children: dict[tuple[str, ...], object] = {}


class CounterFamily(_Family):
    def labels(self, *values: str) -> CounterChild:
        child = self.children.get(values)
        if child is None:  # setdefault: two readers that meet a new label at once share one child
            child = self.children.setdefault(values, CounterChild())
        return child  # type: ignore[return-value]

    def metric(self) -> Metric:
        family = CounterMetricFamily(self.name, self.documentation, labels=self.labelnames)
        for values, child in list(self.children.items()):
            family.add_metric(list(values), child.value)  # type: ignore[attr-defined]
        return family


class HistogramFamily(_Family):
    def __init__(self, name: str, documentation: str, labels: tuple[str, ...], buckets: tuple[float, ...]) -> None:
        super().__init__(name, documentation, labels)
        self.buckets = tuple(sorted(buckets))

    def labels(self, *values: str) -> HistogramChild:
        child = self.children.get(values)
        if child is None:
            child = self.children.setdefault(values, HistogramChild(self.buckets))
        return child  # type: ignore[return-value]

    def metric(self) -> Metric:
        family = HistogramMetricFamily(self.name, self.documentation, labels=self.labelnames)
        for values, child in list(self.children.items()):
            counts, total = list(child.counts), child.sum  # type: ignore[attr-defined]
            cumulative, running = [], 0
            for bound, n in zip((*map(str, self.buckets), "+Inf"), counts):
                running += n
                cumulative.append((bound, running))
            family.add_metric(list(values), cumulative, total)
        return family


class _Collector(Collector):
    def __init__(self, families: list[_Family]) -> None:
        self.families = families

    def collect(self) -> Iterator[Metric]:
        for family in self.families:
            yield family.metric()  # type: ignore[attr-defined]


class BusMetrics:
    """The counters every node keeps; services add their own to ``registry``."""

    def __init__(self, registry: CollectorRegistry, service: str) -> None:
        self.registry = registry
        Info("teleassist_build", "Version of teleassist running in this process.", registry=registry).info(
            {"version": __version__, "service": service}
        )
        self.published = CounterFamily("teleassist_bus_messages_published_total", "Messages published.", ("key_expr",))
        self.received = CounterFamily("teleassist_bus_messages_received_total", "Messages received and decoded.", ("key_expr",))
        self.decode_errors = CounterFamily(
            "teleassist_bus_decode_errors_total", "Messages that did not decode or validate, by reason.", ("key_expr", "reason")
        )
        self.gaps = CounterFamily(
            "teleassist_bus_sequence_gaps_total", "Messages never received, from skipped sequence numbers.", ("key_expr",)
        )
        self.rejected = CounterFamily(
            "teleassist_bus_sequence_rejected_total", "Duplicate, out-of-order or stale messages dropped.", ("key_expr", "verdict")
        )
        self.local_dropped = CounterFamily(
            "teleassist_bus_local_dropped_total",
            "Messages handed over in-process (co-located nodes) that this node dropped, too far behind to queue them.",
            ("key_expr",),
        )
        self.latency = HistogramFamily(
            "teleassist_pipeline_latency_seconds",
            "Time from the originating raw sample (origin_ns) to receipt of a message (commands by default).",
            ("stream",),
            LATENCY_BUCKETS,
        )
        registry.register(
            _Collector([self.published, self.received, self.decode_errors, self.gaps, self.rejected, self.local_dropped, self.latency])
        )
