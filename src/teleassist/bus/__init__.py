"""The bus runtime: a thin layer over eclipse-zenoh.

:mod:`~teleassist.bus.node` (a service's :class:`Node`), :mod:`~teleassist.bus.publisher`,
:mod:`~teleassist.bus.subscription` (the checks each message passes), :mod:`~teleassist.bus.events`
(what a service's loop is handed) and :mod:`~teleassist.bus.sequence` (gaps, duplicates, reordering).
"""

from teleassist.bus.config import DEFAULT_ENDPOINT, BusConfig
from teleassist.bus.events import Event, Injected, QueryReceived, Received, Tick
from teleassist.bus.metrics import BusMetrics
from teleassist.bus.node import Node
from teleassist.bus.publisher import Publisher, RawPublisher
from teleassist.bus.sequence import Observation, SequenceTracker, Verdict
from teleassist.bus.subscription import COMMAND_MAX_AGE_S, MAX_PAYLOAD, RawRecord, RawSubscription
from teleassist.bus.waiting import wait_until

__all__ = [
    "COMMAND_MAX_AGE_S",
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
