"""The adapter service: one interface instance's raw samples in, measured actions out.

Raw samples come from the configured source (the synthetic user, a device
backend, a recorded-raw replay, the terminal keyboard, or ``bus``: samples
another service publishes on ``raw/<name>``, such as the study app's
keyboard emulation, which are discretised but not republished; when that
publisher's heartbeats stop, an open blow ends). Each is published
on ``raw/<name>`` (the logger records everything; its ``origin_ns`` is the
sample's own time) and then run through the interface's discretiser, whose
measured actions go out on ``measured/<name>``. Time-based rules (ramp
windows) fire on the service's timer between samples.

With the synthetic user against a lock-step simulator, each robot state is
answered with the samples of the time before it, their measured actions
(stamped with the state's frame) and a :class:`~teleassist.schemas.FrameAck`
counting them.
"""

from __future__ import annotations

import time

from prometheus_client import Counter

from teleassist.bus import Event, Injected, Received, Tick
from teleassist.pipeline import parts
from teleassist.pipeline.config import AdapterConfig
from teleassist.pipeline.user import SyntheticUserSource
from teleassist.plugins import MeasuredAction, RawSample, sample_time
from teleassist.runtime.service import Service
from teleassist.schemas import FrameAck, Heartbeat, RobotState, Stream
from teleassist.services.sources import DeviceSource, KeyboardSource, ReplaySource, Source


class Adapter(Service[AdapterConfig]):
    kind = "adapter"
    Config = AdapterConfig
    tick_s = 0.002
    """Ramp windows and the wall-clock synthetic user are resolved to 2 ms."""

    def setup(self) -> None:
        cfg = self.config
        self.plugin, self.interface_config, self.core = parts.adapter(cfg)
        self.name = self.core.instance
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
        self.user: SyntheticUserSource | None = None
        self.source: Source | None = None
        if cfg.source == "synthetic":
            self.user, model, announcement = parts.synthetic_source(cfg, self.plugin, self.interface_config, self.context.lake)
            self.sync = node.publisher(Stream.SYNC, self.name)
            node.publisher(Stream.MODEL, self.name).publish(announcement)
            self.log.info(
                "synthetic user", extra={"fields": {"model": model.ref, "eta_ui": cfg.synthetic.eta_ui, "eta_um": cfg.synthetic.eta_um}}
            )
            node.subscribe(Stream.STATE)
        elif cfg.source == "device":
            self.source = DeviceSource(self.plugin, self.interface_config, self.name, cfg.device, self.log)
        elif cfg.source == "replay":
            self.source = ReplaySource(self.name, cfg.replay, self.log)
        elif cfg.source == "bus":  # e.g. the study app's page keyboard; its heartbeats keep a blow alive
            node.subscribe(Stream.RAW, name=self.name)
            node.subscribe(Stream.HEARTBEAT, name=cfg.bus.publisher)
            self._publisher_seen = 0
            self._publisher_lost = False
            self._since_reset = False
            """A sample arrived since the last reset: there may be a blow to end."""
        else:
            self.source = KeyboardSource(self.plugin, self.interface_config, self.name, cfg.keyboard, self.log)
        self._started = False
        self._answered: tuple[int, str, int] = (0, "", 0)
        # the discretiser's clock is the samples' clock: the wall clock, unless a lock-step simulator or a fast replay sets another
        self._wall_clock = cfg.source in ("device", "keyboard", "bus") or (
            cfg.source == "replay" and cfg.replay.speed == 1.0 and cfg.replay.restamp
        )

    def handle(self, event: Event) -> None:
        if isinstance(event, Received):
            msg = event.msg
            if isinstance(msg, RobotState) and self.user is not None:
                self._answer(msg)
            elif self.config.source == "bus":
                self._from_bus(msg)
        elif isinstance(event, Injected):
            self._emit(event.payload)
        elif isinstance(event, Tick):
            if not self._started and self.source is not None and (self.config.source != "replay" or self.measured.matched):
                self._started = True  # the loop runs now, so nothing the thread injects is lost (and a recording waits for a listener)
                self.source.start(lambda samples: self.node.inject(Injected(samples)))
            if self.config.source == "bus":
                self._watch_publisher()
            if self._wall_clock:
                now = time.time_ns()
                if self.user is not None:
                    self._emit(self.user.due(now))
                self._publish(self.core.due(now))
        if self.core.rejected != self._rejected:
            self.rejected_total.inc(self.core.rejected - self._rejected)
            self._rejected = self.core.rejected

    def _answer(self, state: RobotState) -> None:
        assert self.user is not None
        self._wall_clock = not state.frame
        if not state.frame:  # wall clock: decide now; the samples leave on the timer, at their times
            self.user.observe(state)
            return
        if (state.boot_ns, state.source) == self._answered[:2] and state.frame <= self._answered[2]:
            return  # a frame is answered once (a restarted simulator counts again: its boot differs)
        self._answered = (state.boot_ns, state.source, state.frame)
        n = self._emit(self.user.respond(state), frame=state.frame)
        n += self._publish(self.core.due(state.sim_ns, frame=state.frame))
        self.sync.publish(FrameAck(interface=self.name, frame=state.frame, measured=n))

    def _from_bus(self, msg: object) -> None:
        """A raw sample from the bus (discretised, not republished), or a heartbeat of its publisher."""
        if isinstance(msg, Heartbeat):
            self._publisher_seen = time.monotonic_ns() if msg.state != "stopping" else 0
            self._publisher_lost = False
        else:
            self._publish(self.core.step(msg))  # type: ignore[arg-type]
            self.samples_total.inc()
            self._since_reset = True

    def _watch_publisher(self) -> None:
        """A silent raw publisher ends the open blow: a stop, never a guessed motion."""
        limit = round(self.config.bus.timeout_s * 1e9)
        if not self._publisher_lost and time.monotonic_ns() - self._publisher_seen > limit:
            self._publisher_lost = True
            if self._since_reset:
                self._since_reset = False
                self._publish(self.core.reset(time.time_ns()))

    def _emit(self, samples: list[RawSample], *, frame: int = 0) -> int:
        n = 0
        for sample in samples:
            n += self._publish(self.core.step(sample, frame=frame))  # the measured actions first: they are on the way to the robot
            self.raw.publish(sample, origin_ns=sample_time(sample) or time.time_ns())
            self.samples_total.inc()
        return n

    def _publish(self, actions: list[MeasuredAction]) -> int:
        for a in actions:
            self.measured.publish(a)
        self.actions_total.inc(len(actions))
        return len(actions)

    def teardown(self) -> None:
        if self.source is not None:
            self.source.stop()
        self._publish(self.core.reset(time.time_ns()))  # an open blow ends: the robot stops
