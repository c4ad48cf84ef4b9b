"""The inference service: the participant's model, and an inference result for every measured command.

A wall-clock measured command that is older than ``max_input_age_s`` when
it arrives (the service fell behind) gets no result and is counted
(``teleassist_inference_unanswered_total{reason="stale"}``).

It loads the participant's current model from the model store at start
and switches to each model announced for them (``UserModelAnnouncement``,
e.g. after a recalibration). Each measured action that carries a command is
answered on ``inference/<name>`` in the configured forms, with a* and the
robot's mode from the latest robot state (in lock-step: the state of the
measured action's frame).
"""

from __future__ import annotations

import time

from prometheus_client import Counter

from teleassist.bus import Event, Received
from teleassist.model.errors import ModelError
from teleassist.runtime.service import CountMirror, Service
from teleassist.schemas import InferenceResult, MeasuredAction, RobotState, Stream, UserModelAnnouncement
from teleassist.services.freshness import limit_for
from teleassist.services.inference.config import InferenceConfig
from teleassist.services.inference.factory import build_inference


class Inference(Service[InferenceConfig]):
    kind = "inference"
    Config = InferenceConfig

    def setup(self) -> None:
        cfg = self.config = limit_for(self.config, self.context.deployment)
        interface, self.core = build_inference(cfg, self.context.lake)
        self.name = interface.instance
        registry = self.node.metrics.registry
        self.results_total = Counter(
            "teleassist_inference_results_total", "Inference results published, by form.", ["form"], registry=registry
        )
        unanswered = Counter(
            "teleassist_inference_unanswered_total",
            "Measured commands that got no inference result, by reason.",
            ["reason"],
            registry=registry,
        )
        self.unanswered = CountMirror(unanswered, self.core.dropped)
        self.models_total = Counter("teleassist_inference_model_loads_total", "User models taken into use.", registry=registry)
        self.out = self.node.publisher(Stream.INFERENCE, self.name)
        self.node.subscribe(Stream.MEASURED, name=self.name)
        self.node.subscribe(Stream.STATE)
        self.node.subscribe(Stream.MODEL)
        if self.core.model is not None:
            self.models_total.inc()
        self.log.info(
            "model", extra={"fields": {"model": self.core.model.ref if self.core.model else "none yet", "forms": ",".join(cfg.forms)}}
        )

    def handle(self, event: Event) -> None:
        if not isinstance(event, Received):
            return
        msg = event.msg
        if isinstance(msg, MeasuredAction):
            self._publish(self.core.on_measured(msg, msg.seq, now_ns=time.time_ns()))
        elif isinstance(msg, RobotState):
            self._publish(self.core.on_state(msg))
        elif isinstance(msg, UserModelAnnouncement):
            before = self.core.model
            try:
                self._publish(self.core.on_announcement(msg, pinned=self.config.version))
            except ModelError as exc:
                self.log.warning("announced model rejected; keeping the one in use", extra={"fields": {"error": str(exc)}})
            if self.core.model is not before:
                self.models_total.inc()
                self.log.info("model switched", extra={"fields": {"model": self.core.model.ref if self.core.model else ""}})
        self.unanswered.sync()

    def _publish(self, results: list[InferenceResult]) -> None:
        for r in results:
            self.out.publish(r)
            self.results_total.labels(r.form).inc()
