"""The policy service's core: every measured action becomes exactly one robot command, in order.

A measured action without a command (zero band, deadband, end of a blow)
passes at once as no command. A measured command under a policy that uses
inference waits for the inference result that answers it (joined on the
measured action's ``seq``) and is decided on it by the assistance plugin,
with ε and the safety options (:class:`teleassist.model.assistance.Decider`).
The ``none`` policy never waits. Commands leave in the order the measured
actions came, so one late inference holds back the ones behind it.

Safety first: an inference that does not come within ``inference_timeout_s``
(wall clock; a result that answers another measurement does not count), an
unknown label or an uninstalled policy all give no command, with the reason
in the decision.

Overload: a wall-clock measured action older than ``max_input_age_s``
(since its raw sample) when it arrives is never decided. The first of a run
of such stale input becomes no command, which reaches the simulator as a
stale command and stops the robot; the rest of the run are shed (counted in
``shed``, no command at all), so a service that fell behind catches up at
once instead of working through seconds of backlog. A fresh measured action
ends the run.

In lock-step the condition in force is the one the simulator set for the
trial of the measured action's frame (the AssistanceControl whose trial_id
is that frame's trial), so a trial's first commands are decided under its
own condition whichever message arrives first. Between trials no policy is
in force: a measured command becomes no command, and no decision is
recorded.
"""

from __future__ import annotations

from collections import OrderedDict, deque
from collections.abc import Iterator
from dataclasses import dataclass

from teleassist.errors import PluginError
from teleassist.model.assistance import Decider, Decision, SafetyOptions
from teleassist.model.inference import Inference
from teleassist.model.vocabulary import ControlMapping
from teleassist.plugins.assistance import load_policy
from teleassist.schemas import AssistanceControl, AssistanceDecision, InferenceResult, MeasuredAction, RobotCommand, RobotState
from teleassist.services.freshness import max_age_ns, too_old
from teleassist.services.policy.config import PolicyConfig


class Output:
    """A command and the decision behind it (None for a measured action without a command), for the service to publish.

    Unpacks as ``(decision, command)``. A decision message that needs building
    is built when first asked for: the service publishes the command first,
    so building it is not on the way to the robot.
    """

    __slots__ = ("_decision", "_measured", "_verdict", "command")

    def __init__(
        self,
        command: RobotCommand,
        decision: AssistanceDecision | None = None,
        *,
        verdict: Decision | None = None,
        measured: MeasuredAction | None = None,
    ) -> None:
        """``verdict`` (with the ``measured`` action it answers) is the decision still to be built."""
        self.command, self._decision, self._verdict, self._measured = command, decision, verdict, measured

    @property
    def decision(self) -> AssistanceDecision | None:
        if self._verdict is not None:
            m = self._measured
            assert m is not None
            self._decision, self._verdict = (
                self._verdict.to_message(interface=m.interface, event_id=m.event_id, origin_ns=m.origin_ns),
                None,
            )
        return self._decision

    def __iter__(self) -> Iterator[AssistanceDecision | RobotCommand | None]:
        return iter((self.decision, self.command))


KEPT = 4096
"""Bound on the inference results, frames and trial settings remembered."""
_NS = 1_000_000_000
_UNSEEN = object()
"""Not in the verdict cache (whose values include None)."""


@dataclass
class _Pending:
    measured: MeasuredAction
    seq: int
    boot_ns: int
    arrived_ns: int
    stale: bool = False
    """Older than the input age limit on arrival: no command, whatever the policy (it stops the robot)."""


class PolicyCore:
    """The assistance in force, the measured actions in flight, and the inferences that answer them."""

    def __init__(self, config: PolicyConfig, *, mapping: ControlMapping) -> None:
        """``mapping``: the served interface's control mapping (its Φ is what a measured action may name)."""
        self.mapping, self.form = mapping, config.form
        self.safety = SafetyOptions(
            same_channel=config.same_channel, no_motion_to_switch=config.no_motion_to_switch, max_per_event=config.max_per_event
        )
        self.measured_labels = mapping.interface.actions
        self._labels = list(mapping.interface.actions)
        """The labels a result must list (as decoded: a list), in the mapping's order."""
        self.inference_timeout_ns = round(config.inference_timeout_s * _NS)
        self.lockstep_timeout_ns = round(config.lockstep_timeout_s * _NS)
        self.max_age_ns = max_age_ns(config.max_input_age_s)
        self.control = AssistanceControl(policy=config.policy, epsilon=config.epsilon)
        self._deciders: dict[tuple[str, float], Decider | str] = {}
        self._last: tuple[AssistanceControl | None, Decider | str] = (None, "")
        self._by_trial: OrderedDict[str, AssistanceControl] = OrderedDict()
        self._trial_of_frame: OrderedDict[int, str] = OrderedDict()
        self._queue: deque[_Pending] = deque()
        self._results: OrderedDict[int, InferenceResult] = OrderedDict()
        self._judged: OrderedDict[tuple[object, ...], Decision | None] = OrderedDict()
        self._boot = 0
        self.mismatched = 0
        """Inference results that named a seq but answered another measured action (ignored)."""
        self.blocked: dict[str, int] = {}
        """Measured commands that became no command for a reason outside the policy, by reason (a counter)."""
        self.shed = 0
        """Stale measured actions dropped without a command (a counter): the run's first one stopped the robot already."""
        self._stale_run = False
        self._optimal_known = True
        """False while the robot says it cannot tell a* (a real robot without a state input): assistance that needs it gives no command."""
        self.decider_for(self.control)  # an uninstalled default policy fails at start, not at the first command

    # --- inputs -----------------------------------------------------------------
    def on_control(self, control: AssistanceControl, *, now_ns: int) -> list[Output]:
        self.control = control
        if control.trial_id:
            _remember(self._by_trial, control.trial_id, control)
        return self.drain(now_ns)

    def on_state(self, state: RobotState, *, now_ns: int) -> list[Output]:
        self._optimal_known = state.optimal_known
        if state.frame:
            _remember(self._trial_of_frame, state.frame, state.trial_id)
        return self.drain(now_ns)

    def on_measured(self, measured: MeasuredAction, *, seq: int, boot_ns: int, now_ns: int) -> list[Output]:
        out: list[Output] = []
        stale = too_old(measured.origin_ns, measured.frame, now_ns, self.max_age_ns)
        if stale and self._stale_run:
            self.shed += 1
            return out
        self._stale_run = stale
        if boot_ns != self._boot:
            # the adapter restarted: its seq counts again from 0, so what waits from the old one cannot be answered
            while self._queue and self._queue[0].boot_ns != boot_ns:
                out.append(self._no_command(self._queue.popleft(), "the adapter restarted before this was answered", "adapter_restart"))
            self._boot = boot_ns
        self._queue.append(_Pending(measured, seq, boot_ns, now_ns, stale))
        return out + self.drain(now_ns)

    def on_inference(self, result: InferenceResult, *, now_ns: int) -> list[Output]:
        if result.form == self.form:
            _remember(self._results, result.measured_seq, result)
        return self.drain(now_ns)

    def drain(self, now_ns: int) -> list[Output]:
        """Decide what can be decided, oldest first; a measured command still waiting stops the rest (order is kept)."""
        out: list[Output] = []
        while self._queue:
            done = self._try(self._queue[0], now_ns)
            if done is None:
                break
            self._queue.popleft()
            out.append(done)
        return out

    # --- deciding -----------------------------------------------------------------
    def decider_for(self, control: AssistanceControl) -> Decider | str:
        """The decider of a setting, or why there is none (an uninstalled policy): cached per (policy, ε), and the last one asked for by identity."""
        if control is self._last[0]:
            return self._last[1]
        key = (control.policy, control.epsilon)
        hit = self._deciders.get(key)
        if hit is None:
            try:
                hit = Decider(
                    load_policy(control.policy),
                    mapping=self.mapping,
                    measured_labels=self.measured_labels,
                    epsilon=control.epsilon,
                    safety=self.safety,
                )
            except (PluginError, ValueError) as exc:
                if not self._deciders:
                    raise
                hit = str(exc)
            self._deciders[key] = hit
        self._last = (control, hit)
        return hit

    def _try(self, p: _Pending, now_ns: int) -> Output | None:
        m = p.measured
        if p.stale:
            return self._no_command(
                p, f"input {(now_ns - m.origin_ns) / 1e6:.0f} ms old, over the {self.max_age_ns / 1e6:g} ms limit", "stale"
            )
        timeout = self.lockstep_timeout_ns if m.frame else self.inference_timeout_ns
        late = now_ns - p.arrived_ns >= timeout
        control = self.control
        if m.frame:
            trial = self._trial_of_frame.get(m.frame)
            if trial is None:
                return self._no_command(p, f"no robot state of frame {m.frame} within {timeout / _NS:g} s", "no_state") if late else None
            if not trial:  # no trial, no policy in force: no decision to record, and no command
                if m.action:
                    self.blocked["no_trial"] = self.blocked.get("no_trial", 0) + 1
                return Output(_command(m, "", "filtered" if m.action else "passed"))
            found = self._by_trial.get(trial)
            if found is None:
                return (
                    self._no_command(p, f"no assistance setting for trial {trial} within {timeout / _NS:g} s", "no_control")
                    if late
                    else None
                )
            control = found
        decider = self.decider_for(control)
        if isinstance(decider, str):
            return self._no_command(p, decider, "unknown_policy")
        if not m.action:
            return Output(_command(m, "", "passed"))
        if m.action not in self.measured_labels:
            return self._no_command(p, f"{m.action!r} is not an action of {self.mapping.interface.name}", "unknown_action", decider)
        if not decider.policy.uses_inference:
            return self._out(m, decider.passed(m.action))
        if not self._optimal_known:
            return self._no_command(p, "the robot cannot tell where it is on the task, so a* is unknown", "no_optimal_action", decider)
        result = self._results.pop(p.seq, None)
        if result is not None and (result.measured, result.event_id, result.interface, result.origin_ns) != (
            m.action,
            m.event_id,
            m.interface,
            m.origin_ns,
        ):
            self.mismatched += 1  # a result for another measured action with this seq (from before an adapter restart): not ours
            result = None
        if result is None:
            return self._no_command(p, f"no inference within {timeout / 1e6:g} ms", "no_inference", decider) if late else None
        if result.form == "known_goal" and not result.optimal_action:
            return self._out(m, decider.no_optimal_action(m.action))
        judged = self._judge(decider, result)
        if judged is None:
            return self._no_command(p, "nothing could be inferred from this measured action", "no_inference", decider)
        return self._out(m, judged if self.safety.max_per_event is None else decider.cap(judged, m.event_id))

    def _judge(self, decider: Decider, r: InferenceResult) -> Decision | None:
        """The policy's verdict on a result (None: the result describes no inference); cached, since results repeat (a finite table per model).

        Labels other than the mapping's, in its order, describe no inference: checked first, so the key need not hold them.
        """
        if r.labels != self._labels:
            return None
        key = (id(decider), r.form, r.mode, r.measured, r.inferred, r.entropy, r.evidence, r.optimal_action, tuple(r.posterior), r.model)
        hit = self._judged.get(key, _UNSEEN)
        if hit is not _UNSEEN:
            return hit  # type: ignore[return-value]
        inference = inference_of(r, self.mapping)
        judged = None if inference is None else decider.judge(inference)
        _remember(self._judged, key, judged)
        return judged

    def _out(self, m: MeasuredAction, decision: Decision) -> Output:
        return Output(_command(m, decision.output, decision.outcome), verdict=decision, measured=m)

    def _no_command(self, p: _Pending, reason: str, key: str, decider: Decider | None = None) -> Output:
        """Safety first: no command, with the reason in the decision."""
        m = p.measured
        if not m.action:
            return Output(_command(m, "", "passed"))
        self.blocked[key] = self.blocked.get(key, 0) + 1
        d = decider if decider is not None else self.decider_for(self.control)
        if isinstance(d, str):
            message = AssistanceDecision(
                interface=m.interface,
                event_id=m.event_id,
                policy=self.control.policy,
                epsilon=self.control.epsilon,
                measured=m.action,
                outcome="filtered",
                output="",
                reason=f"{reason}: no command (safety)",
                origin_ns=m.origin_ns,
            )
            return Output(_command(m, "", "filtered"), message)
        return self._out(m, d.blocked(m.action, f"{reason}: no command (safety)"))


def _command(m: MeasuredAction, action: str, outcome: str) -> RobotCommand:
    return RobotCommand(
        interface=m.interface,
        event_id=m.event_id,
        action=action,
        magnitude=m.magnitude if action else 0.0,
        end=m.end,
        outcome=outcome,
        origin_ns=m.origin_ns,
        frame=m.frame,  # type: ignore[arg-type]
    )


def inference_of(r: InferenceResult, mapping: ControlMapping) -> Inference | None:
    """The inference a result message describes, or None when it describes none (its labels were checked by the caller)."""
    labels = mapping.interface.actions
    if not r.inferred or r.inferred not in labels or (r.mode not in mapping.task.modes and not (r.form == "interface" and not r.mode)):
        return None  # the interface form needs no mode (a robot that publishes none); the others always name one
    return Inference(
        form=r.form,
        mode=r.mode,
        measured=r.measured,
        inferred=r.inferred,
        entropy=r.entropy,
        labels=labels,
        posterior=tuple(r.posterior),
        evidence=r.evidence,
        optimal_action=r.optimal_action or None,
        model=r.model,
    )


def _remember(store: OrderedDict, key: object, value: object) -> None:  # type: ignore[type-arg]
    store[key] = value
    store.move_to_end(key)
    while len(store) > KEPT:
        store.popitem(last=False)
