"""The bus runtime: a thin layer over eclipse-zenoh.

:mod:`~teleassist.bus.node` (a service's :class:`Node`), :mod:`~teleassist.bus.publisher`,
:mod:`~teleassist.bus.subscription` (the checks each message passes), :mod:`~teleassist.bus.events`
(what a service's loop is handed), :mod:`~teleassist.bus.sequence` (gaps, duplicates, reordering),
:mod:`~teleassist.bus.history` (what publishers keep for a recorder), :mod:`~teleassist.bus.recording`
(a recorder's subscription, which recovers it) and :mod:`~teleassist.bus.local` (nodes of one process on one
session, handing messages over in-process).
"""

from teleassist.bus.config import DEFAULT_ENDPOINT, BusConfig
from teleassist.bus.events import Event, Injected, QueryReceived, Received, Tick
from teleassist.bus.history import DEFAULT_HISTORY, History
from teleassist.bus.local import Hub
from teleassist.bus.metrics import BusMetrics
from teleassist.bus.node import Node
from teleassist.bus.publisher import Publisher, RawPublisher
from teleassist.bus.recording import Recording, Sink
from teleassist.bus.sequence import Observation, SequenceTracker, Verdict
from teleassist.bus.subscription import MAX_PAYLOAD, RawRecord, RawSubscription
from teleassist.bus.waiting import wait_until

__all__ = [
    "DEFAULT_ENDPOINT",
    "DEFAULT_HISTORY",
    "MAX_PAYLOAD",
    "BusConfig",
    "BusMetrics",
    "Event",
    "History",
    "Hub",
    "Injected",
    "Node",
    "Observation",
    "Publisher",
    "QueryReceived",
    "RawPublisher",
    "RawRecord",
    "RawSubscription",
    "Received",
    "Recording",
    "SequenceTracker",
    "Sink",
    "Tick",
    "Verdict",
    "wait_until",
]
