"""The inference service: the participant's model, and an inference result for every measured command.

A wall-clock measured command that is older than ``max_input_age_s`` when
it arrives (the service fell behind) gets no result and is counted
(``teleassist_inference_unanswered_total{reason="stale"}``).

It loads the participant's current model from the model store at start
and switches to each model announced for them (``UserModelAnnouncement``,
e.g. after a recalibration). Each measured action that carries a command is
answered on ``inference/<name>`` in the configured forms, with a* and the
robot's mode from the latest robot state (in lock-step: the state of the
measured action's frame). The interface form also subscribes to
``raw/<name>``: its results come from the raw samples alone.

With ``[services.inference.adaptation] enabled`` it subscribes to
``decision/<name>`` (which samples the policy corrected: never evidence) and
to the control stream (``AdaptationControl``: freeze or resume), and stores
and announces every adapted model as a new version of the participant's model.
"""

from __future__ import annotations

import time

from prometheus_client import Counter

from teleassist.bus import Event, Received, Tick
from teleassist.model.errors import ModelError, StoreError
from teleassist.model.store import ModelStore, store_beside
from teleassist.model.user_model import UserModel
from teleassist.runtime.service import CountMirror, Service
from teleassist.schemas import (
    STREAM_TYPES,
    AdaptationControl,
    AssistanceDecision,
    InferenceResult,
    MeasuredAction,
    RobotState,
    Stream,
    UserModelAnnouncement,
)
from teleassist.services.freshness import limit_for
from teleassist.services.inference.config import InferenceConfig
from teleassist.services.inference.factory import build_inference
from teleassist.services.interfaces import session_robot


class Inference(Service[InferenceConfig]):
    kind = "inference"
    Config = InferenceConfig

    def setup(self) -> None:
        cfg = self.config = limit_for(self.config, self.context.deployment)
        interface, self.core = build_inference(
            cfg, self.context.lake, robot=session_robot(self.context.deployment, cfg.name or cfg.interface)
        )
        self.name = interface.instance
        if "interface" in cfg.forms:
            self.tick_s = cfg.raw_wait_s / 4  # a measured command that waits for its raw sample gives up within a quarter of the wait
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
        if self.core.task_forms:  # the interface form needs no robot state
            self.node.subscribe(Stream.STATE)
        self.node.subscribe(Stream.MODEL)
        if "interface" in cfg.forms:
            self.node.subscribe(Stream.RAW, name=self.name)
        self.store = ModelStore(store_beside(self.context.lake, cfg.store))
        self.model_out = None
        if cfg.adaptation.enabled:
            self.node.subscribe(Stream.DECISION, name=self.name)
            self.node.subscribe(Stream.CONTROL)
            self.model_out = self.node.publisher(Stream.MODEL)
            self.adapted_total = Counter(
                "teleassist_inference_adapted_versions_total", "Adapted model versions stored and announced.", registry=registry
            )
        if self.core.model is not None:
            self.models_total.inc()
        self.log.info(
            "model", extra={"fields": {"model": self.core.model.ref if self.core.model else "none yet", "forms": ",".join(cfg.forms)}}
        )

    def handle(self, event: Event) -> None:
        if isinstance(event, Tick):
            self._publish(self.core.tick(time.time_ns()))
            self.unanswered.sync()
            return
        if not isinstance(event, Received):
            return
        msg = event.msg
        if isinstance(msg, MeasuredAction):
            self._publish(self.core.on_measured(msg, msg.seq, now_ns=time.time_ns()))
        elif isinstance(msg, STREAM_TYPES[Stream.RAW]):
            self._publish(self.core.on_raw(msg, now_ns=time.time_ns()))  # type: ignore[arg-type]
        elif isinstance(msg, AssistanceDecision):
            self._announce(self.core.on_decision(msg), "adapted online")
        elif isinstance(msg, AdaptationControl):
            before = self.core.adaptation.frozen if self.core.adaptation else None
            self._announce(self.core.on_adaptation_control(msg), "adaptation frozen")
            if self.core.adaptation is not None and self.core.adaptation.frozen != before:
                self.log.info("adaptation " + ("frozen" if msg.frozen else "resumed"), extra={"fields": {"reason": msg.reason}})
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

    def _announce(self, model: UserModel | None, why: str) -> None:
        """Store an adapted model as a new version, announce it, and use it (the announcement carries the stored bytes)."""
        if model is None or self.model_out is None:
            return
        try:
            stored, _ = self.store.save(model)
        except (OSError, StoreError) as exc:
            self.log.warning("adapted model not stored; keeping the one in use", extra={"fields": {"error": str(exc)}})
            return
        announcement = stored.announcement(origin_ns=time.time_ns())
        self.model_out.publish(announcement)
        self._publish(self.core.on_announcement(announcement))
        self.adapted_total.inc()
        self.models_total.inc()
        self.log.info(
            why, extra={"fields": {"model": stored.ref, "updates": self.core.adaptation.adapter.updates if self.core.adaptation else 0}}
        )

    def _publish(self, results: list[InferenceResult]) -> None:
        for r in results:
            self.out.publish(r)
            self.results_total.labels(r.form).inc()
