"""The inference service's core: one inference result per measured command, from the participant's model and the robot state.

The robot state carries what the inference needs (a* and the robot's mode,
the action costs for the full form's prior), so no query is made per sample.
The mode used is the robot's mode when the inference runs, as in the 2020
study (its logs match that mode, not the one at the raw sample; see
the 2020 study's trial logs).

On the wall clock the latest state is used, and without a model or a state
nothing is published (the policy then gives no command). In lock-step a
measured action answers one state frame: it waits for that frame's state
and for the model, so the result never depends on which message arrived
first.

A result with ``inferred == ""`` says that nothing could be inferred; with
``optimal_action == ""`` in the known-goal form it says the task has no
optimal action (the robot is at the goal): the policy gives no command.

The interface form (:mod:`.intent`) needs no robot state and no user model:
an intent model infers φi from the raw samples of the blow so far, so it
works with any robot plugin and any task. Online adaptation of p(φm | φi)
(:mod:`.adapting`) learns from the known-goal results and the decisions the
policy made on them.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from collections.abc import Mapping
from dataclasses import dataclass

import msgspec
import numpy as np

from teleassist.model.inference import InferenceTables, softmax
from teleassist.model.intent import IntentModel
from teleassist.model.user_model import UserModel
from teleassist.model.vocabulary import ControlMapping
from teleassist.schemas import (
    AdaptationControl,
    AssistanceDecision,
    InferenceResult,
    MeasuredAction,
    RawSample,
    RobotState,
    UserModelAnnouncement,
)
from teleassist.services.freshness import max_age_ns, too_old
from teleassist.services.inference.adapting import OnlineAdaptation, adapt_options
from teleassist.services.inference.config import InferenceConfig
from teleassist.services.inference.intent import IntentStream

STATES_KEPT = 64
"""Lock-step: states kept by frame, for measured actions that arrive late."""
PENDING_MAX = 4096
"""Measured actions waiting for their frame's state or the model; the oldest is dropped beyond this."""


@dataclass
class _Waiting:
    measured: MeasuredAction
    seq: int


class InferenceCore:
    """The participant's model, the recent robot states, and the measured actions waiting for them."""

    def __init__(
        self,
        config: InferenceConfig,
        *,
        mappings: Mapping[tuple[str, str], ControlMapping] | None = None,
        intent: IntentModel | None = None,
    ) -> None:
        """``mappings``: the control mappings models may name (the served interface's), beside the well-known ones;
        ``intent``: the intent model of the interface form (required when ``config.forms`` has it)."""
        self.forms, self.beta, self.participant = list(config.forms), float(config.beta), config.participant
        self.task_forms = [f for f in self.forms if f != "interface"]
        if "interface" in self.forms and intent is None:
            raise ValueError("the interface form needs an intent model")
        self.max_age_ns = max_age_ns(config.max_input_age_s)
        self.mappings = mappings
        self.model: UserModel | None = None
        self.tables: InferenceTables | None = None
        self.latest: RobotState | None = None
        self._states: OrderedDict[int, RobotState] = OrderedDict()
        self._waiting: deque[_Waiting] = deque()
        self._messages: dict[tuple[str, str, str], InferenceResult] = {}
        """Known-goal results by (mode, a*, φm) for the model in use: a finite table, so each is built once and copied per message."""
        self.dropped: dict[str, int] = {}
        """Measured commands that got no result, by reason (exported as a counter)."""
        self.adapt, self.adapt_options = config.adaptation.enabled, config.adaptation
        self.name = config.name or config.interface
        self.adaptation: OnlineAdaptation | None = None
        """Online adaptation of the model in use (with ``[services.inference.adaptation] enabled``), from its first model on."""
        self.interface = config.interface
        self.intent = (
            IntentStream(intent, raw_wait_ns=round(config.raw_wait_s * 1e9), dropped=self.dropped)
            if "interface" in self.forms and intent is not None
            else None
        )

    # --- inputs -------------------------------------------------------------
    def set_model(self, model: UserModel) -> list[InferenceResult]:
        """Use ``model`` from now on (and answer what waited for one); adaptation restarts from it unless it is adaptation's own."""
        if self.model is None or model.ref != self.model.ref or model.digest != self.model.digest:
            self.model, self.tables = model, InferenceTables.from_model(model)
            self._messages.clear()
            if self.adapt:
                if self.adaptation is None:
                    self.adaptation = OnlineAdaptation(model, adapt_options(self.adapt_options))
                elif model.digest != self.adaptation.announced:
                    self.adaptation.restart(model)
        return self._release()

    # --- adaptation -------------------------------------------------------------
    def on_decision(self, decision: AssistanceDecision) -> UserModel | None:
        """The policy's decision on a measured command (adaptation's evidence); an adapted model to store and announce, or None."""
        if self.adaptation is None or decision.interface != self.name:
            return None
        return self._adapted(self.adaptation.on_decision(decision))

    def on_adaptation_control(self, control: AdaptationControl) -> UserModel | None:
        """Freeze or resume adaptation (the console's switch); freezing returns the final model when it moved since the last version."""
        if self.adaptation is None or control.participant != self.participant or control.interface != self.interface:
            return None
        return self._adapted(self.adaptation.freeze(control.frozen))

    def _adapted(self, model: UserModel | None) -> UserModel | None:
        if model is not None and self.adaptation is not None:
            self.adaptation.announced = model.digest
        return model

    def on_announcement(self, ann: UserModelAnnouncement, *, pinned: int | None = None) -> list[InferenceResult]:
        """A new model of our participant was stored: load it from the message (a model_json that fails validation raises ModelError)."""
        if ann.participant != self.participant or not ann.model_json or (pinned is not None and ann.version != str(pinned)):
            return []
        model = UserModel.from_json(
            ann.model_json, where=f"announcement of {ann.participant}/{ann.interface}/{ann.version}", mappings=self.mappings
        )
        return self.set_model(model.with_ref(f"{ann.participant}/{ann.interface}/{ann.version}"))

    def on_state(self, state: RobotState) -> list[InferenceResult]:
        self.latest = state
        if state.frame and state.frame not in self._states:  # the state that opened the frame, not a trial's final pose after it
            self._states[state.frame] = state
            while len(self._states) > STATES_KEPT:
                self._states.popitem(last=False)
        return self._release()

    def on_raw(self, sample: RawSample, *, now_ns: int = 0) -> list[InferenceResult]:
        """A raw sample of the served interface: the interface form's results that waited for it."""
        if self.intent is None:
            return []
        return self._intent_results(self.intent.on_raw(sample, now_ns=now_ns), now_ns)

    def tick(self, now_ns: int) -> list[InferenceResult]:
        """Wall clock: give up on measured actions whose raw sample did not come in time (no result)."""
        if self.intent is None:
            return []
        return self._intent_results(self.intent.drain(now_ns), now_ns)

    def on_measured(self, measured: MeasuredAction, seq: int, *, now_ns: int = 0) -> list[InferenceResult]:
        """Results for one measured action (none for one without a command, or a wall-clock one older than the limit at ``now_ns``)."""
        out = self._intent_results(self.intent.on_measured(measured, seq, now_ns=now_ns), now_ns) if self.intent is not None else []
        if not measured.action or not self.task_forms:
            return out
        return out + self._task_forms(measured, seq, now_ns)

    def _intent_results(self, answered: list[tuple[MeasuredAction, int, InferenceResult | None]], now_ns: int) -> list[InferenceResult]:
        out = []
        for m, _, result in answered:
            if result is None:
                continue
            if now_ns and too_old(m.origin_ns, m.frame, now_ns, self.max_age_ns):
                self._drop("stale")
                continue
            out.append(result)
        return out

    def _task_forms(self, measured: MeasuredAction, seq: int, now_ns: int) -> list[InferenceResult]:
        """The known-goal and full forms, from the user model and the robot state."""
        if now_ns and too_old(measured.origin_ns, measured.frame, now_ns, self.max_age_ns):
            return self._drop("stale")  # the policy stops the robot for it: no work on input it will not act on
        if measured.frame:
            self._waiting.append(_Waiting(measured, seq))
            if len(self._waiting) > PENDING_MAX:
                self._waiting.popleft()
                self._drop("overflow")
            return self._release()
        if self.tables is None:
            return self._drop("no_model")
        if self.latest is None:
            return self._drop("no_state")
        return self._infer(measured, seq, self.latest)

    # --- work -----------------------------------------------------------------
    def _release(self) -> list[InferenceResult]:
        out: list[InferenceResult] = []
        while self._waiting and self.tables is not None:
            w = self._waiting[0]
            state = self._states.get(w.measured.frame)
            if state is None:
                newest = next(reversed(self._states), 0)
                if w.measured.frame > newest - STATES_KEPT:
                    break  # its state is still to come
                self._drop("state_lost")
            else:
                out += self._infer(w.measured, w.seq, state)
            self._waiting.popleft()
        return out

    def _infer(self, m: MeasuredAction, seq: int, state: RobotState) -> list[InferenceResult]:
        tables, model = self.tables, self.model
        assert tables is not None and model is not None
        if m.action not in tables.measured_labels or state.mode not in tables.mapping.task.modes:
            return [self._nothing(m, seq, state, "known_goal")]
        out = []
        for form in self.task_forms:
            if form == "known_goal":
                if not state.optimal_action or state.optimal_action not in tables.mapping.task.actions:
                    out.append(self._nothing(m, seq, state, form))
                    continue
                key = (state.mode, state.optimal_action, m.action)
                template = self._messages.get(key)
                if template is None:
                    template = self._messages[key] = tables.known_goal(*key).to_message(interface=m.interface)
                out.append(
                    msgspec.structs.replace(template, interface=m.interface, event_id=m.event_id, measured_seq=seq, origin_ns=m.origin_ns)
                )
            else:
                inference = tables.full(state.mode, m.action, self._prior(state, tables))
                out.append(inference.to_message(interface=m.interface, event_id=m.event_id, measured_seq=seq, origin_ns=m.origin_ns))
        if self.adaptation is not None:
            for r in out:
                self.adaptation.on_result(r)
        return out

    def _prior(self, state: RobotState, tables: InferenceTables) -> np.ndarray:
        """p(a) = p(a|s) for the state the robot is in: a softmax over its action costs (uniform without them)."""
        n = len(tables.mapping.task.actions)
        costs = np.asarray(state.action_costs, dtype=np.float64)
        if costs.shape != (n,):
            return np.full(n, 1.0 / n)
        return softmax(-(costs - costs.min()), beta=self.beta)

    def _nothing(self, m: MeasuredAction, seq: int, state: RobotState, form: str) -> InferenceResult:
        """The result that says nothing can be inferred (or, with no a*, that the robot is at the goal)."""
        assert self.tables is not None and self.model is not None
        optimal = state.optimal_action if state.optimal_action in self.tables.mapping.task.actions else ""
        return InferenceResult(
            interface=m.interface,
            event_id=m.event_id,
            measured=m.action,
            inferred="",
            labels=list(self.tables.labels),
            posterior=[],
            entropy=1.0,
            mode=state.mode if state.mode in self.tables.mapping.task.modes else "",
            optimal_action=optimal,
            form=form,
            model=self.model.ref,
            measured_seq=seq,
            evidence=0.0,
            origin_ns=m.origin_ns,  # type: ignore[arg-type]
        )

    def _drop(self, reason: str) -> list[InferenceResult]:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1
        return []
