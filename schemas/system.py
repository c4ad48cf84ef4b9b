"""Messages about the system itself: heartbeats and latency probes."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.schemas.header import Header
from teleassist.schemas.types import Count, Name, NonNegative

ServiceState = Literal["starting", "running", "stopping"]


class Heartbeat(Header, tag="heartbeat", kw_only=True):
    """Published by every service at a fixed interval; the simulator's watchdog stops the robot without it."""

    service: Name
    """Service kind (adapter, inference, policy, simulator, logger, …)."""
    instance: Name
    """Instance name, unique per session."""
    state: ServiceState = "running"
    """Lifecycle state of the service."""
    pid: Count = 0
    """OS process id."""
    uptime_s: NonNegative = 0.0
    """Seconds since the service started."""
    interval_s: NonNegative = 0.05
    """The heartbeat period, so a watcher knows when one is late."""
    errors: Count = 0
    """Events dropped because handling them raised, since start: alive is not the same as healthy."""


class LatencyProbe(Header, tag="latency_probe", kw_only=True):
    """An opaque payload relayed hop by hop to measure bus latency (benchmarks, `teleassist doctor`)."""

    hop: Count = 0
    """How many relays the probe has passed."""
    payload: Annotated[bytes, msgspec.Meta(max_length=1 << 20)] = b""
    """Filler bytes that set the message size."""


class FrameAck(Header, tag="frame_ack", kw_only=True):
    """Lock-step: an input source has answered one robot-state frame.

    A simulator on simulated time publishes a :class:`~teleassist.schemas.RobotState`
    with ``frame = n`` and waits, before it advances, for this acknowledgement
    and for one :class:`~teleassist.schemas.RobotCommand` per measured action
    the ack counts (the policy turns every measured action into exactly one
    command). Counting instead of marking keeps the streams independent: the
    ack may overtake the commands it counts.
    """

    interface: Name
    """Interface instance that answered."""
    frame: Count
    """The frame answered."""
    measured: Count = 0
    """Measured actions published for this frame; the simulator waits for as many commands with this frame."""
