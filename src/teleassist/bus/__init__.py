"""The bus runtime: a thin layer over eclipse-zenoh (see :mod:`teleassist.bus.node`)."""

from teleassist.bus.config import DEFAULT_ENDPOINT, BusConfig
from teleassist.bus.metrics import BusMetrics
from teleassist.bus.node import (
    MAX_PAYLOAD,
    Event,
    Injected,
    Node,
    Publisher,
    QueryReceived,
    RawPublisher,
    RawRecord,
    RawSubscription,
    Received,
    Tick,
    wait_until,
)
from teleassist.bus.sequence import Observation, SequenceTracker, Verdict

__all__ = [
    "DEFAULT_ENDPOINT",
    "MAX_PAYLOAD",
    "BusConfig",
    "BusMetrics",
    "Event",
    "Injected",
    "Node",
    "Observation",
    "Publisher",
    "QueryReceived",
    "RawPublisher",
    "RawRecord",
    "RawSubscription",
    "Received",
    "SequenceTracker",
    "Tick",
    "Verdict",
    "wait_until",
]
