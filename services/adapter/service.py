"""The adapter service: one interface instance's raw samples in, measured actions out.

Raw samples come from the configured source (see :mod:`.sources`: the synthetic
user, a device backend, a replay source's recording, the terminal keyboard, or
``bus``: samples another service publishes on ``raw/<name>``). Each is published
on ``raw/<name>`` (the logger records everything; its ``origin_ns`` is the
sample's own time) and run through the interface's discretiser, whose measured
actions go out on ``measured/<name>`` first: they are on the way to the robot.
Time-based rules (ramp windows) fire on the service's timer between samples.

With the synthetic user against a lock-step simulator, each robot state is
answered with the samples of the time before it, their measured actions
(stamped with the state's frame) and a :class:`~teleassist.schemas.FrameAck`
counting them.
"""

from __future__ import annotations

import time

from prometheus_client import Counter

from teleassist.bus import Event, Injected, Received, Tick
from teleassist.plugins import MeasuredAction, RawSample, sample_time
from teleassist.runtime.service import Service
from teleassist.schemas import Stream
from teleassist.services.adapter.config import AdapterConfig
from teleassist.services.adapter.factory import build_adapter
from teleassist.services.adapter.sources import Source, build_source
from teleassist.services.interfaces import session_robot

UNHEARD_S = 5.0
"""How long the adapter runs without a subscriber of its measured actions before it warns that no stage serves it."""


class Adapter(Service[AdapterConfig]):
    kind = "adapter"
    Config = AdapterConfig
    tick_s = 0.002
    """Ramp windows and the wall-clock synthetic user are resolved to 2 ms."""

    def setup(self) -> None:
        self.interface, self.core = build_adapter(
            self.config, robot=session_robot(self.context.deployment, self.config.name or self.config.interface)
        )
        self.name = self.interface.instance
        node = self.node
        self.raw = node.publisher(Stream.RAW, self.name)
        self.measured = node.publisher(Stream.MEASURED, self.name)
        registry = node.metrics.registry
        self.samples_total = Counter("teleassist_adapter_samples_total", "Raw samples read from the source.", registry=registry)
        self.actions_total = Counter("teleassist_adapter_measured_total", "Measured actions published.", registry=registry)
        self.rejected_total = Counter(
            "teleassist_adapter_rejected_samples_total",
            "Raw samples the discretiser refused (out of range, wrong type).",
            registry=registry,
        )
        self._rejected = 0
        self.source: Source = build_source(self.config, self, self.interface, self.context.lake)
        self._unheard_at: float | None = time.monotonic() + UNHEARD_S

    def handle(self, event: Event) -> None:
        if isinstance(event, Received):
            self.source.on_message(event.msg)
        elif isinstance(event, Injected):
            self.source.on_samples(event.payload)
        elif isinstance(event, Tick):
            self.source.on_tick(event.now_ns)
            if self.source.wall_clock:
                self.due(time.time_ns())
            if self._unheard_at is not None and time.monotonic() >= self._unheard_at:
                self._unheard_at = None
                if not self.listened():
                    plugin = self.interface.plugin.name
                    self.log.warning(
                        f"nobody subscribes to measured/{self.name}: no stage of session {self.context.session} serves interface "
                        f"instance {self.name} ({plugin}), so the robot gets no command; start them for it (teleassist up --interface {plugin})"
                    )
        if self.core.rejected != self._rejected:
            self.rejected_total.inc(self.core.rejected - self._rejected)
            self._rejected = self.core.rejected

    # --- what a source asks of the adapter ---------------------------------------------
    def emit(self, samples: list[RawSample], *, frame: int = 0) -> int:
        n = 0
        for sample in samples:
            n += self.publish(self.core.step(sample, frame=frame))  # the measured actions first: they are on the way to the robot
            self.raw.publish(sample, origin_ns=sample_time(sample) or time.time_ns())
            self.samples_total.inc()
        return n

    def discretise(self, sample: RawSample) -> None:
        self.publish(self.core.step(sample))
        self.samples_total.inc()

    def publish(self, actions: list[MeasuredAction]) -> int:
        for a in actions:
            self.measured.publish(a)
        self.actions_total.inc(len(actions))
        return len(actions)

    def reset(self, now_ns: int) -> None:
        self.publish(self.core.reset(now_ns))

    def due(self, now_ns: int, *, frame: int = 0) -> int:
        return self.publish(self.core.due(now_ns, frame=frame))

    def listened(self) -> bool:
        return self.measured.matched

    def teardown(self) -> None:
        self.source.stop()
        self.reset(time.time_ns())  # an open blow ends: the robot stops
