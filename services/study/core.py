"""One participant's study session as a state machine: the functional core of the study service.

The session turns experimenter and participant requests, bus messages
(measured actions, trial markers) and time into the messages to publish
(calibration prompts and responses, assistance and trial control,
questionnaire responses, session events, the user model announcement). It
never touches the bus or the network: the service publishes what it returns
and calls :meth:`Session.tick` at :meth:`Session.deadline`, as an interface
discretiser is driven. Every method either succeeds or raises
:class:`~teleassist.services.study.questionnaires.SubmissionError` before
changing anything, so a rejected request changes nothing.

Stages (paper section VII): ``created`` → ``phase1`` (internal-model test,
blocks of prompts) → ``phase1_done`` (proficiency check; repeat or go on) →
``phase2`` (prompted commands; unanswered prompts re-queued; with the
population prior: a few prompts per command, then the stopping rule) → ``review``
(fit, inspect, save to the model store) → ``evaluation`` (blocks of trials run
by the simulator) ⇄ ``tlx`` (after every block) → [``tlx_weights``] → ``post``
(ranking and Likert) → ``done``.
"""

from __future__ import annotations

import re
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import msgspec
import numpy as np

from teleassist.errors import TeleassistError
from teleassist.model.calibration_status import calibration_status
from teleassist.model.errors import FitError, ModelError
from teleassist.model.fitting import (
    DistortionTrial,
    FitOptions,
    FitResult,
    MappingTrial,
    fit_internal_model,
    fit_model,
    measured_labels,
    proficiency,
)
from teleassist.model.priors import PopulationPrior, estimate_prior
from teleassist.model.stopping import StopCheck, stopping_check
from teleassist.model.store import ModelStore
from teleassist.model.user_model import ModelMetadata, UserModel
from teleassist.model.vocabulary import ControlMapping
from teleassist.plugins import CalibrationRecipe
from teleassist.schemas import (
    AdaptationControl,
    AssistanceControl,
    CalibrationPrompt,
    CalibrationResponse,
    Header,
    MeasuredAction,
    SessionEvent,
    TrialControl,
    TrialEvent,
)
from teleassist.services.study import questionnaires, requests
from teleassist.services.study.config import StudyConfig
from teleassist.services.study.plan import block_order, plan_blocks
from teleassist.services.study.questionnaires import SubmissionError
from teleassist.services.study.state import FitChoice, JournalEntry, OpenPrompt, Prompt, SessionState, StateStore, TrialResult, TrialRun

NS = 1_000_000_000
MAX_NONCES = 512
PROTOCOL = "teleassist-study"


@dataclass(frozen=True)
class Environment:
    """What the sessions of one interface share: the protocol settings, the true mapping, the calibration recipe, the stores."""

    config: StudyConfig
    mapping: ControlMapping
    recipe: CalibrationRecipe
    store: StateStore
    models: ModelStore
    bus_session: str = ""
    bindings: tuple[tuple[str, str], ...] = ()
    """The interface's keyboard emulation: key → what it does (empty: no emulation)."""


def check_participant_id(participant: str, pattern: str) -> str:
    """The id if it is a pseudonymous code, else a SubmissionError that says what is allowed."""
    if not re.fullmatch(pattern, participant):
        raise SubmissionError(
            f"participant id {participant!r} is not allowed: use a pseudonymous code such as P07 "
            "(letters, digits, '.', '_' or '-', at least one digit, no spaces or '/'), never a name"
        )
    return participant


class Session:
    """One participant's session; ``state`` is what goes to disk after every call that returns messages."""

    def __init__(self, state: SessionState, env: Environment) -> None:
        self.state = state
        self.env = env
        self.review: FitResult | None = None
        self.review_error = ""
        self.notice = ""
        self.dirty = False
        self._phase2_samples: list[tuple[str, int, float]] = []
        self._priors: dict[tuple[str, ...], PopulationPrior] = {}

    # --- creation and resumption -----------------------------------------------------

    @classmethod
    def create(
        cls, env: Environment, request: requests.CreateParticipant, *, index: int, instance: str, now_ns: int
    ) -> tuple[Session, list[Header]]:
        cfg = env.config
        order_index = index if request.order is None else request.order
        if order_index < 0:
            raise SubmissionError(f"block order index must be >= 0, got {order_index}")
        order = block_order(cfg.conditions, order_index, blocks_per_condition=cfg.blocks_per_condition, design=cfg.design)
        try:
            blocks = plan_blocks(
                order,
                trials_per_block=cfg.trials_per_block,
                source=cfg.trials,
                seed=cfg.trial_seed,
                participant_index=index,
                turns=cfg.turns,
                time_limit_s=cfg.time_limit_s,
            )
        except TeleassistError as exc:
            raise SubmissionError(str(exc)) from None
        state = SessionState(
            participant=request.participant,
            interface=request.interface,
            instance=instance,
            index=index,
            keyboard=request.keyboard,
            notes=request.notes,
            created_ns=now_ns,
            block_order=order,
            blocks=blocks,
            cue=cfg.cue,
            nonces=[request.nonce],
        )
        session = cls(state, env)
        session.dirty = True
        return session, [session._session_event("start", now_ns)]

    def resume(self, now_ns: int) -> list[Header]:
        """Continue after a restart: an interrupted prompt is asked again, an interrupted trial is stopped and re-run; everything waits for the experimenter."""
        s = self.state
        out: list[Header] = []
        if s.open is not None:
            journaled = {e.prompt.prompt_id for e in self.env.store.journal(s.participant)}
            if s.open.prompt.prompt_id not in journaled:
                out.append(self._prompt_message(s.open.prompt, "end", now_ns))
                s.queue.insert(0, self._renumbered(s.open.prompt))
            s.open = None
        if s.running is not None:
            out.append(self._trial_stop(s.running, "the study service restarted", now_ns))
            s.running = None
        s.block_running = False
        s.paused = s.stage in ("phase1", "phase2")
        s.stalled = ""
        s.resumes += 1
        self.dirty = True
        if s.stage == "review":
            self.refit(s.fit)
        out.append(self._session_event("resume", now_ns))
        return out

    # --- requests -------------------------------------------------------------------

    def handle(self, request: requests.Request, now_ns: int) -> list[Header]:
        """Apply one validated request; raises SubmissionError (nothing changed) when it does not fit the session now."""
        nonce = getattr(request, "nonce", None)
        if nonce is not None and nonce in self.state.nonces:
            raise SubmissionError("this submission was already received (duplicate or replayed); nothing changed")
        if isinstance(request, requests.Answer):
            out = self._answer(request, now_ns)
        elif isinstance(request, requests.Submit):
            out = self._submit(request, now_ns)
        elif isinstance(request, requests.Advance):
            out = self._advance(request, now_ns)
        elif isinstance(request, requests.Fit):
            self._require("review", "fit the model")
            out = self.refit(FitChoice(counting=request.counting, deadband=request.deadband, smoothing=request.smoothing))
            if self.review is None:
                raise SubmissionError(self.review_error)
        elif isinstance(request, requests.SaveModel):
            out = self._save_model(request, now_ns)
        elif isinstance(request, requests.Settings):
            self.state.cue = request.cue
            out = []
        elif isinstance(request, requests.Adaptation):
            out = self._adaptation(request, now_ns)
        else:
            raise SubmissionError(f"{type(request).__name__} requests are not handled by a session")
        if nonce is not None:
            self.state.nonces = [*self.state.nonces[-(MAX_NONCES - 1) :], nonce]
        self.dirty = True
        return out

    def _require(self, stage: str, what: str) -> None:
        if self.state.stage != stage:
            raise SubmissionError(f"cannot {what} now: the session of {self.state.participant} is at {self.state.stage.replace('_', ' ')}")

    def _advance(self, request: requests.Advance, now_ns: int) -> list[Header]:
        s, step = self.state, request.step
        if step == "phase1":
            if s.stage not in ("created", "phase1_done"):
                raise SubmissionError(
                    f"phase 1 can begin from a new session or be repeated after its check, not at {s.stage.replace('_', ' ')}"
                )
            return self._begin_phase1(now_ns)
        if step == "phase2":
            self._require("phase1_done", "begin phase 2")
            if not self._phase1_passed() and not request.override:
                raise SubmissionError(f"phase 1 is not passed ({self._phase1_line()}); repeat it, or confirm to go on anyway")
            return self._begin_phase2(now_ns, prior=request.prior)
        if step == "stop_phase2":
            self._require("phase2", "end phase 2")
            if not s.prior:
                raise SubmissionError("phase 2 without the prior is the full calibration: it ends when every prompt was shown")
            s.queue, s.phase2_stopped = [], True
            return self._phase_finished(now_ns) if s.open is None else []
        if step == "evaluation":
            self._require("review", "begin the evaluation")
            if not s.model_ref:
                raise SubmissionError("save the personalised model to the model store before the evaluation")
            s.stage, s.block, s.slot, s.block_running = "evaluation", 0, 0, False
            return []
        if step == "block":
            self._require("evaluation", "start a block")
            if s.block_running:
                raise SubmissionError(f"block {s.block + 1} is already running")
            s.block_running, s.paused, s.wait_until_ns = True, False, now_ns
            return self.tick(now_ns)
        if step == "pause":
            if s.stage not in ("phase1", "phase2", "evaluation"):
                raise SubmissionError(f"nothing to pause at {s.stage.replace('_', ' ')}")
            s.paused = True
            return []
        if step == "continue":
            if not s.paused:
                raise SubmissionError("the session is not paused")
            s.paused, s.wait_until_ns = False, now_ns + int(self.env.config.pause_s * NS)
            return []
        if step in ("stop_trial", "rerun_trial"):
            if s.running is None or s.running.stop_sent:
                raise SubmissionError("no trial is running")
            s.running.stop_sent = True
            s.running.rerun = step == "rerun_trial"
            s.paused = True
            return [self._trial_stop(s.running, "stopped by the experimenter", now_ns)]
        if step == "retry_start":
            if not s.stalled or s.running is None:
                raise SubmissionError("no trial start is waiting for the simulator")
            old, s.running, s.stalled = s.running, None, ""
            return [self._trial_stop(old, "the simulator did not confirm the start", now_ns), *self._start_trial(now_ns)]
        if step == "review":
            self._require("review", "refit")
            return self.refit(s.fit)
        if step == "post":
            if s.stage not in ("tlx_weights",):
                raise SubmissionError(f"the post-session questionnaire follows the last block, not {s.stage.replace('_', ' ')}")
            s.stage = "post"
            return []
        raise SubmissionError(f"unknown step {step!r}")

    # --- calibration -------------------------------------------------------------------

    def _begin_phase1(self, now_ns: int) -> list[Header]:
        s = self.state
        s.phase1_attempt += 1
        s.stage, s.paused, s.wait_until_ns = "phase1", False, now_ns + int(self.env.config.pause_s * NS)
        s.phase1_max_l2, s.phase1_worst = None, ""
        prompts = self.env.recipe.prompts(phase=1, participant=s.participant, interface=s.instance, seed=self._seed(1))
        s.queue = [self._renumbered(self._queued(p)) for p in prompts]
        return []

    def _begin_phase2(self, now_ns: int, *, prior: bool = False) -> list[Header]:
        s = self.state
        prompts = [self._queued(p) for p in self._phase2_prompts()]
        if prior:
            self.prior(FitOptions(counting=s.fit.counting, deadband=s.fit.deadband, smoothing=s.fit.smoothing))  # type: ignore[arg-type]
            kept: list[Prompt] = []
            for p in prompts:  # the first k prompts of every command, in the recipe's order
                if sum(q.target == p.target for q in kept) < self.env.config.prior_prompts:
                    kept.append(p)
            prompts = kept
        s.queue = [self._renumbered(p) for p in prompts]
        s.prior, s.phase2_stopped = prior, False
        s.stage, s.paused, s.wait_until_ns = "phase2", False, now_ns + int(self.env.config.pause_s * NS)
        return []

    def _phase2_prompts(self) -> list[CalibrationPrompt]:
        s = self.state
        return self.env.recipe.prompts(phase=2, participant=s.participant, interface=s.instance, seed=self._seed(2))

    def prior(self, options: FitOptions) -> PopulationPrior:
        """The population prior of the other participants' models (the configured pool, this participant left out), per deadband rule."""
        cfg, s = self.env.config, self.state
        labels = measured_labels(self.env.mapping.interface, options)
        hit = self._priors.get(labels)
        if hit is not None:
            return hit
        if not cfg.prior:
            raise SubmissionError("no population prior is configured ([services.study] prior): phase 2 is the full calibration")
        from teleassist.model.prior_pool import guess_kind, read_pool

        location = str(self.env.models.root) if cfg.prior == "store" else cfg.prior
        try:
            kind = "store" if cfg.prior == "store" else guess_kind(location)
            members = read_pool(location, kind, self.env.mapping.interface.name, exclude={s.participant})
            hit = estimate_prior(members, self.env.mapping, labels, source=f"{kind}:{location}")
        except (TeleassistError, OSError) as exc:
            raise SubmissionError(f"the population prior could not be read from {location}: {exc}") from None
        if hit.empty:
            raise SubmissionError(
                f"the population prior in {location} has no model of another participant for {self.env.mapping.interface.name}"
            )
        self._priors[labels] = hit
        return hit

    def stopping(self) -> StopCheck | None:
        """Phase 2 with the prior: how much one more prompt of each command would still move its row (None without the prior)."""
        s = self.state
        if not s.prior:
            return None
        options = FitOptions(counting=s.fit.counting, deadband=s.fit.deadband, smoothing=s.fit.smoothing)  # type: ignore[arg-type]
        return stopping_check(
            self.distortion_trials(), self.env.mapping.interface, options, self.prior(options), self.env.config.stop_threshold
        )

    def _adaptation(self, request: requests.Adaptation, now_ns: int) -> list[Header]:
        s = self.state
        if s.stage not in ("evaluation", "tlx", "tlx_weights"):
            raise SubmissionError(f"online adaptation runs during the evaluation, not at {s.stage.replace('_', ' ')}")
        s.adaptation_frozen = request.frozen
        return [
            AdaptationControl(
                participant=s.participant,
                interface=s.interface,
                frozen=request.frozen,
                reason="frozen from the console" if request.frozen else "resumed from the console",
                origin_ns=now_ns,  # type: ignore[arg-type]
            )
        ]

    def _seed(self, phase: int) -> int:
        return self.env.config.trial_seed * 1000 + self.state.index * 10 + phase + 100 * self.state.phase1_attempt

    @staticmethod
    def _queued(p: CalibrationPrompt) -> Prompt:
        return Prompt(prompt_id=p.prompt_id, phase=p.phase, block=p.block, target=p.target, mode=p.mode, window_s=p.window_s)

    def _renumbered(self, p: Prompt) -> Prompt:
        """The prompt under a fresh id: a prompt shown again is a new prompt on the bus."""
        fresh = Prompt(
            prompt_id=self.state.next_prompt_id,
            phase=p.phase,
            block=p.block,
            target=p.target,
            mode=p.mode,
            window_s=p.window_s,
            requeues=p.requeues,
        )
        self.state.next_prompt_id += 1
        return fresh

    def _prompt_message(self, p: Prompt, kind: str, now_ns: int) -> CalibrationPrompt:
        return CalibrationPrompt(
            participant=self.state.participant,
            interface=self.state.instance,
            phase=p.phase,
            block=p.block,
            prompt_id=p.prompt_id,
            kind=kind,
            target=p.target,
            mode=p.mode,
            window_s=p.window_s,
            origin_ns=now_ns,  # type: ignore[arg-type]
        )

    def _show_next(self, now_ns: int) -> list[Header]:
        s = self.state
        p = s.queue.pop(0)
        s.open = OpenPrompt(prompt=p, shown_ns=now_ns, closes_ns=now_ns + int(p.window_s * NS))
        self._phase2_samples = []
        return [self._prompt_message(p, "show", now_ns)]

    def _answer(self, request: requests.Answer, now_ns: int) -> list[Header]:
        s = self.state
        if s.stage != "phase1":
            raise SubmissionError(f"no phase 1 prompt is on screen (the session is at {s.stage.replace('_', ' ')})")
        if s.open is None or s.open.prompt.prompt_id != request.prompt_id:
            raise SubmissionError(f"prompt {request.prompt_id} is not the one on screen; the answer was not counted")
        spec = self.env.mapping.interface
        if request.response not in spec.actions:
            raise SubmissionError(f"{request.response!r} is not an action of {spec.name}; answer with one of {', '.join(spec.actions)}")
        window = s.open.prompt.window_s
        if now_ns > s.open.closes_ns + int(self.env.config.grace_s * NS) or request.rt_s > window + self.env.config.grace_s:
            raise SubmissionError(f"the {window:g} s window of prompt {request.prompt_id} had closed; the answer was not counted")
        rt = min(request.rt_s, window)
        p = s.open.prompt
        out: list[Header] = [
            CalibrationResponse(
                participant=s.participant,
                interface=s.instance,
                phase=1,
                prompt_id=p.prompt_id,
                response=request.response,
                rt_s=rt,
                origin_ns=now_ns,
            )
        ]
        return out + self._close(now_ns, response=request.response, rt_s=rt)

    def on_measured(self, msg: MeasuredAction) -> list[Header]:
        """A measured action of the participant's interface: in a phase 2 window it is one labelled sample."""
        s = self.state
        if s.stage != "phase2" or s.open is None or msg.interface != s.instance:
            return []
        t = msg.origin_ns or msg.t_ns
        if not s.open.shown_ns <= t <= s.open.closes_ns:
            return []
        label = msg.label or msg.action
        self._phase2_samples.append((label, msg.event_id, msg.magnitude))
        p = s.open.prompt
        return [
            CalibrationResponse(
                participant=s.participant,
                interface=s.instance,
                phase=2,
                prompt_id=p.prompt_id,
                response=label,
                rt_s=(t - s.open.shown_ns) / NS,
                event_id=msg.event_id,
                origin_ns=t,
            )
        ]

    def _counted(self, labels: Sequence[str]) -> bool:
        spec = self.env.mapping.interface
        counted = set(spec.actions) | set(spec.deadband_labels)
        return any(label in counted for label in labels)

    def _close(self, now_ns: int, *, response: str | None = None, rt_s: float | None = None) -> list[Header]:
        """End the open prompt: journal it, re-queue it when it went unanswered (phase 2), and check the end of the phase."""
        s = self.state
        assert s.open is not None
        p = s.open.prompt
        samples = self._phase2_samples if p.phase == 2 else []
        entry = JournalEntry(
            prompt=p,
            attempt=s.phase1_attempt if p.phase == 1 else 0,
            shown_ns=s.open.shown_ns,
            closed_ns=now_ns,
            response=response,
            rt_s=rt_s,
            labels=[x[0] for x in samples],
            events=[x[1] for x in samples],
            magnitudes=[x[2] for x in samples],
        )
        self.env.store.append(s.participant, entry)
        out: list[Header] = [self._prompt_message(p, "end", now_ns)]
        s.open = None
        self._phase2_samples = []
        s.wait_until_ns = now_ns + int(self.env.config.pause_s * NS)
        if p.phase == 2 and self.env.recipe.requeue_unanswered and not self._counted(entry.labels) and not s.phase2_stopped:
            if p.requeues < self.env.config.phase2_max_requeues:
                again = self._renumbered(p)
                again.requeues = p.requeues + 1
                s.queue.append(again)
                self.notice = f"prompt {p.prompt_id} ({p.target}) had no usable sample: asked again later as prompt {again.prompt_id}"
            else:
                self.notice = f"prompt {p.prompt_id} ({p.target}) had no usable sample {p.requeues + 1} times: dropped"
        if not s.queue:
            out += self._phase_finished(now_ns)
        return out

    def _phase_finished(self, now_ns: int) -> list[Header]:
        s = self.state
        if s.stage == "phase1":
            internal = self.mapping_trials(attempt=s.phase1_attempt)
            missing = self._unanswered_rows(internal)
            if missing:  # a row without any answer cannot be fitted: ask those again
                for mode, action in missing:
                    s.queue.append(
                        self._renumbered(
                            Prompt(
                                prompt_id=0,
                                phase=1,
                                block=self.env.recipe.phase1_blocks,
                                target=action,
                                mode=mode,
                                window_s=self.env.recipe.phase1_window_s,
                            )
                        )
                    )
                self.notice = f"no answer yet for {', '.join(f'{m}/{a}' for m, a in missing)}: asking those again"
                return []
            check = self.phase1_check(internal)
            s.phase1_max_l2, s.phase1_worst = check.max_distance, "/".join(check.worst)
            s.stage = "phase1_done"
        elif s.stage == "phase2":
            check = None if s.phase2_stopped else self.stopping()
            if check is not None and not check.stop and check.prompts.get(check.next_command, 0) < self.env.config.phase2_repeats:
                template = next(self._queued(p) for p in self._phase2_prompts() if p.target == check.next_command)
                s.queue.append(self._renumbered(template))  # the stopping rule: one more prompt of the row that would move most
                return []
            s.stage = "review"
            self.refit(s.fit)
        return []

    def _unanswered_rows(self, internal: Sequence[MappingTrial]) -> list[tuple[str, str]]:
        answered = {(t.mode, t.action) for t in internal if t.response is not None}
        task = self.env.mapping.task
        return [(m, a) for m in task.modes for a in task.actions if (m, a) not in answered]

    def mapping_trials(self, *, attempt: int | None = None) -> list[MappingTrial]:
        """Phase 1 answers of one attempt (default: the latest) from the journal."""
        attempt = self.state.phase1_attempt if attempt is None else attempt
        return [
            MappingTrial(e.prompt.mode, e.prompt.target, e.response, e.prompt.block, e.rt_s)
            for e in self.env.store.journal(self.state.participant)
            if e.prompt.phase == 1 and e.attempt == attempt
        ]

    def distortion_trials(self) -> list[DistortionTrial]:
        return [
            DistortionTrial(e.prompt.target, tuple(e.labels), tuple(e.events), tuple(e.magnitudes))
            for e in self.env.store.journal(self.state.participant)
            if e.prompt.phase == 2
        ]

    def phase1_check(self, internal: Sequence[MappingTrial]) -> Any:
        """The proficiency check on one attempt's answers (distortion taken as perfect: it plays no part in the check)."""
        ui, _ = fit_internal_model(internal, self.env.mapping)
        n = len(self.env.mapping.interface.actions)
        draft = UserModel(self.state.participant, self.env.mapping, ui, np.eye(n), ModelMetadata(method="phase1-check"))
        return proficiency(draft, self.env.config.proficiency_l2)

    def _phase1_passed(self) -> bool:
        s = self.state
        return s.phase1_max_l2 is not None and s.phase1_max_l2 <= self.env.config.proficiency_l2

    def _phase1_line(self) -> str:
        s = self.state
        if s.phase1_max_l2 is None:
            return "not checked yet"
        return f"max L2 distance {s.phase1_max_l2:.3f} at {s.phase1_worst}, threshold {self.env.config.proficiency_l2:g}"

    # --- model review ------------------------------------------------------------------

    def refit(self, choice: FitChoice) -> list[Header]:
        """Fit both distributions from the journal with ``choice``; the result (or why it failed) is what the review page shows."""
        try:
            options = FitOptions(counting=choice.counting, deadband=choice.deadband, smoothing=choice.smoothing)  # type: ignore[arg-type]
            result = fit_model(
                self.state.participant,
                self.env.mapping,
                self.mapping_trials(),
                self.distortion_trials(),
                options,
                source={"study_state": str(self.env.store.state_path(self.state.participant)), "bus_session": self.env.bus_session},
                threshold=self.env.config.proficiency_l2,
                notes=self.state.notes,
                prior=self.prior(options) if self.state.prior else None,
            )
        except (FitError, ModelError, SubmissionError) as exc:
            self.review, self.review_error = None, str(exc)
            return []
        self.review, self.review_error = result, ""
        self.state.fit = choice
        self.dirty = True
        return []

    def _save_model(self, request: requests.SaveModel, now_ns: int) -> list[Header]:
        self._require("review", "save the model")
        if self.review is None:
            raise SubmissionError(f"there is no fitted model to save: {self.review_error or 'fit it first'}")
        model = self.review.model
        if request.notes:
            model = UserModel(
                model.participant,
                model.mapping,
                model.p_ui_given_a,
                model.p_um_given_ui,
                _with_notes(model.metadata, request.notes),
                measured_labels=model.measured_labels,
            )
        try:
            stored, _ = self.env.models.save(model)
        except TeleassistError as exc:
            raise SubmissionError(f"the model could not be saved: {exc}") from None
        self.state.model_ref = stored.ref
        return [stored.announcement(origin_ns=now_ns)]

    # --- evaluation --------------------------------------------------------------------

    def _start_trial(self, now_ns: int) -> list[Header]:
        s = self.state
        block = s.blocks[s.block]
        planned = block.trials[s.slot]
        s.trial_runs += 1
        trial_id = f"{s.participant}.b{s.block + 1}.t{s.slot + 1}.r{s.trial_runs}"
        s.running = TrialRun(trial_id=trial_id, block=s.block, slot=s.slot, sent_ns=now_ns)
        return [
            AssistanceControl(policy=block.condition, epsilon=self.env.config.epsilon, trial_id=trial_id, origin_ns=now_ns),
            TrialControl(
                action="start",
                trial_id=trial_id,
                participant=s.participant,
                condition=block.condition,
                block=s.block,
                trial=planned.index,
                config=planned.config,
                origin_ns=now_ns,
            ),
        ]

    def _trial_stop(self, run: TrialRun, reason: str, now_ns: int) -> TrialControl:
        s = self.state
        return TrialControl(
            action="stop",
            trial_id=run.trial_id,
            participant=s.participant,
            condition=s.blocks[run.block].condition,
            block=run.block,
            reason=reason,
            origin_ns=now_ns,
        )

    def on_trial_event(self, msg: TrialEvent, now_ns: int) -> list[Header]:
        """A marker from the simulator for the running trial: start confirms it, end records its outcome and moves on."""
        s = self.state
        run = s.running
        if run is None or msg.trial_id != run.trial_id:
            return []
        if msg.kind == "start":
            run.confirmed, s.stalled = True, ""
            self.dirty = True
            return []
        if msg.kind != "end":
            return []
        block = s.blocks[run.block]
        s.results.append(
            TrialResult(
                trial_id=run.trial_id,
                block=run.block,
                slot=run.slot,
                condition=block.condition,
                success=msg.success,
                time_s=msg.time_s,
                final_distance=msg.final_distance,
                mode_switches=msg.mode_switches,
                discarded=run.rerun,
            )
        )
        s.running = None
        self.dirty = True
        if run.rerun:
            return []
        s.slot += 1
        s.wait_until_ns = now_ns + int(self.env.config.inter_trial_s * NS)
        if s.slot >= len(block.trials):
            s.block_running = False
            s.stage = "tlx"
        return []

    # --- questionnaires ----------------------------------------------------------------

    def _submit(self, request: requests.Submit, now_ns: int) -> list[Header]:
        s, conditions = self.state, self.env.config.conditions
        inst = request.instrument
        if inst == "nasa_tlx":
            self._require("tlx", "take a NASA-TLX")
            if request.block != s.block:
                raise SubmissionError(f"this NASA-TLX is for block {s.block + 1}, not block {request.block + 1}")
            key = f"nasa_tlx:{s.block}"
            msg = questionnaires.tlx(s.participant, s.block, s.blocks[s.block].condition, request.values)
        elif inst == "nasa_tlx_weights":
            self._require("tlx_weights", "take the NASA-TLX comparisons")
            key = "nasa_tlx_weights"
            msg = questionnaires.tlx_weights(s.participant, request.answers)
        elif inst == "ranking":
            self._require("post", "rank the conditions")
            key = "ranking"
            msg = questionnaires.ranking(s.participant, conditions, request.orders)
        else:
            self._require("post", "answer the post-session questionnaire")
            key = "likert"
            ints = [None if v is None else (int(v) if float(v).is_integer() else v) for v in request.values]
            msg = questionnaires.likert(s.participant, conditions, ints)  # type: ignore[arg-type]
        if key in s.submitted:
            raise SubmissionError(f"{inst.replace('_', ' ')} was already submitted; nothing changed")
        s.submitted.append(key)
        msg.origin_ns = now_ns
        out: list[Header] = [msg]
        if inst == "nasa_tlx":
            if s.block + 1 < len(s.blocks):
                s.block, s.slot, s.stage = s.block + 1, 0, "evaluation"
            else:
                s.stage = "tlx_weights" if self.env.config.tlx_weights else "post"
        elif inst == "nasa_tlx_weights":
            s.stage = "post"
        elif {"ranking", "likert"} <= set(s.submitted):
            s.stage = "done"
            out.append(self._session_event("end", now_ns))
        return out

    # --- time ------------------------------------------------------------------------

    def deadline(self) -> int | None:
        """When :meth:`tick` has something to do next (ns), or None."""
        s = self.state
        if s.paused:
            return None
        if s.open is not None:
            grace = int(self.env.config.grace_s * NS)
            return s.open.closes_ns + grace
        if s.stage in ("phase1", "phase2") and s.queue:
            return s.wait_until_ns
        if s.stage == "evaluation" and s.block_running:
            if s.running is None:
                return s.wait_until_ns
            if not s.running.confirmed and not s.stalled:
                return s.running.sent_ns + int(self.env.config.start_timeout_s * NS)
        return None

    def tick(self, now_ns: int) -> list[Header]:
        s = self.state
        due = self.deadline()
        if due is None or now_ns < due:
            return []
        self.dirty = True
        if s.open is not None:
            return self._close(now_ns)
        if s.stage in ("phase1", "phase2"):
            return self._show_next(now_ns)
        if s.running is None:
            return self._start_trial(now_ns)
        s.stalled = (
            f"the simulator has not confirmed trial {s.running.trial_id} after {self.env.config.start_timeout_s:g} s: is it running?"
        )
        return []

    # --- messages ---------------------------------------------------------------------

    def _session_event(self, kind: str, now_ns: int) -> SessionEvent:
        s = self.state
        notes = f"feedback cue: {s.cue}; trials: {self.env.config.trials}; keyboard: {'page' if s.keyboard else 'device'}"
        return SessionEvent(
            kind=kind,
            participant=s.participant,
            interface=s.interface,
            protocol=PROTOCOL,  # type: ignore[arg-type]
            block_order=list(s.block_order),
            notes=notes,
            origin_ns=now_ns,
        )

    # --- views ------------------------------------------------------------------------

    def view(self, now_ns: int | None = None) -> dict[str, Any]:
        """What the pages show, as plain JSON data (the participant page uses a subset)."""
        s = self.state
        now_ns = time.time_ns() if now_ns is None else now_ns
        prompt = None
        if s.open is not None:
            p = s.open.prompt
            prompt = {
                "prompt_id": p.prompt_id,
                "phase": p.phase,
                "block": p.block,
                "target": p.target,
                "mode": p.mode,
                "window_s": p.window_s,
                "remaining_s": max(0.0, (s.open.closes_ns - now_ns) / NS),
            }
        recipe = self.env.recipe
        phase_total = {"phase1": recipe.phase1_blocks * len(recipe.phase1), "phase2": recipe.phase2_repeats * len(recipe.phase2_targets)}
        condition = s.blocks[s.block].condition if s.blocks and s.block < len(s.blocks) else ""
        return {
            "participant": s.participant,
            "interface": s.interface,
            "instance": s.instance,
            "keyboard": s.keyboard,
            "stage": s.stage,
            "paused": s.paused,
            "prompt": prompt,
            "queue": len(s.queue),
            "phase_total": phase_total.get(s.stage, 0),
            "phase1_attempt": s.phase1_attempt,
            "phase1_max_attempts": self.env.config.phase1_max_attempts,
            "phase1_check": None
            if s.phase1_max_l2 is None
            else {
                "max_l2": s.phase1_max_l2,
                "worst": s.phase1_worst,
                "threshold": self.env.config.proficiency_l2,
                "passed": self._phase1_passed(),
            },
            "keys": dict(self.env.recipe.keys),
            "bindings": [list(b) for b in self.env.bindings],
            "block": s.block,
            "blocks": len(s.blocks),
            "block_order": s.block_order,
            "condition": condition,
            "slot": s.slot,
            "trials_per_block": len(s.blocks[s.block].trials) if s.blocks and s.block < len(s.blocks) else 0,
            "block_running": s.block_running,
            "running": s.running.trial_id if s.running else "",
            "stalled": s.stalled,
            "results": [
                {
                    "trial_id": r.trial_id,
                    "block": r.block,
                    "condition": r.condition,
                    "success": r.success,
                    "time_s": r.time_s,
                    "discarded": r.discarded,
                }
                for r in s.results
            ],
            "model_ref": s.model_ref,
            "submitted": s.submitted,
            "cue": s.cue,
            "notice": self.notice,
            "resumes": s.resumes,
            "questionnaire": self._questionnaire_view(),
            "prior_offered": bool(self.env.config.prior),
            "prior": s.prior,
            "stopping": self._stopping_view() if s.stage in ("phase2", "review") else None,
            "adaptation_frozen": s.adaptation_frozen,
        }

    def _stopping_view(self) -> dict[str, Any] | None:
        """The stopping rule as the console shows it: the expected change of one more prompt per command, and the verdict."""
        try:
            check = self.stopping()
        except SubmissionError as exc:
            return {"error": str(exc)}
        if check is None:
            return None
        return {
            "expected": {k: (None if v == float("inf") else v) for k, v in check.expected.items()},
            "prompts": check.prompts,
            "threshold": check.threshold,
            "stop": check.stop,
            "next": check.next_command,
            "line": check.line(),
        }

    def _questionnaire_view(self) -> dict[str, Any] | None:
        s, conditions = self.state, self.env.config.conditions
        titles = [{"id": c, "title": questionnaires.CONDITION_TITLES.get(c, c)} for c in conditions]
        if s.stage == "tlx":
            return {"instrument": "nasa_tlx", "block": s.block, "items": [_item(i) for i in questionnaires.TLX_ITEMS]}
        if s.stage == "tlx_weights":
            titles_by_id = {i.id: i.title for i in questionnaires.TLX_ITEMS}
            return {
                "instrument": "nasa_tlx_weights",
                "pairs": [[{"id": a, "title": titles_by_id[a]}, {"id": b, "title": titles_by_id[b]}] for a, b in questionnaires.TLX_PAIRS],
            }
        if s.stage == "post":
            return {
                "instrument": "post",
                "conditions": titles,
                "ranking": [_item(i) for i in questionnaires.RANKING_ITEMS],
                "likert": [_item(i) for i in questionnaires.LIKERT_STATEMENTS],
                "likert_items": questionnaires.likert_items(conditions),
                "points": questionnaires.LIKERT_POINTS,
                "done": [k for k in ("ranking", "likert") if k in s.submitted],
            }
        return None

    def review_view(self) -> dict[str, Any]:
        """The model review page: both matrices, the proficiency check and the data-quality report."""
        if self.review is None:
            return {"ok": False, "error": self.review_error or "no fit yet", "fit": msgspec.to_builtins(self.state.fit)}
        r = self.review
        m, task, spec = r.model, self.env.mapping.task, self.env.mapping.interface
        return {
            "ok": True,
            "fit": msgspec.to_builtins(self.state.fit),
            "modes": list(task.modes),
            "actions": list(task.actions),
            "phi": list(spec.actions),
            "measured": list(m.measured_labels),
            "p_ui_given_a": np.round(m.p_ui_given_a, 4).tolist(),
            "p_um_given_ui": np.round(m.p_um_given_ui, 4).tolist(),
            "truth": {mode: {a: self.env.mapping.phi(mode, a) for a in task.actions} for mode in task.modes},
            "proficiency": {
                "max_l2": r.proficiency.max_distance,
                "worst": "/".join(r.proficiency.worst),
                "threshold": r.proficiency.threshold,
                "passed": r.proficiency.passed,
                "line": r.proficiency.line(),
            },
            "quality": {
                "internal": [vars_of(q) for q in r.quality.internal],
                "distortion": [vars_of(q) for q in r.quality.distortion],
                "warnings": list(r.quality.warnings),
                "unanswered": r.quality.unanswered,
            },
            "model_ref": self.state.model_ref,
            "digest": m.digest,
            "calibration": {"kind": calibration_status(m).kind, "line": calibration_status(m).line()},
        }


def _item(i: questionnaires.Item) -> dict[str, str]:
    return {"id": i.id, "title": i.title, "prompt": i.prompt, "low": i.low, "high": i.high}


def vars_of(obj: Any) -> dict[str, Any]:
    return {k: getattr(obj, k) for k in obj.__dataclass_fields__}


def _with_notes(metadata: ModelMetadata, notes: str) -> ModelMetadata:
    return msgspec.structs.replace(metadata, notes=(metadata.notes + "\n" + notes).strip())
