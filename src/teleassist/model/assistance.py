"""Assistance (paper Algorithm 2): the policy contract, the safety options and precomputed decisions.

A policy (a plugin under the entry-point group ``teleassist.assistance``; the
built-ins ``none``, ``filter`` and ``corrective`` live in
:mod:`teleassist.plugins.assistance`) turns one :class:`~teleassist.model.inference.Inference`
into a :class:`Verdict`: pass φm, block it, or replace it, with a reason. A
policy must be a pure function of the inference and ε, because the host
tabulates it: when a model is bound, :class:`DecisionTable` evaluates the policy
for every (model, mode, a*, φm) once, applies the safety options, and from
then on a decision is a lookup. A policy may also offer ``decide_arrays``, the
same decision over numpy arrays; the host then builds tables for thousands of
stacked models at numpy speed, and checks at bind time that both methods
agree.

Safety options (:class:`SafetyOptions`) are off by default so the 2020 study is
reproduced exactly. They never add an intervention: a correction that crosses
the interface's channels (sip/puff polarity) or turns a motion command into a
mode switch is blocked instead, and after K interventions in one blow or press
the rest of it passes as measured.

One rule is always on: a correction never creates a command from a reading
that carries none. A measured label outside Φ (a deadband class of a model
fitted with ``--deadband class``) is output as "no command" whatever the
policy says; a policy's correction of it passes as no command instead.

When the task has no optimal action (the robot is at the goal) a policy that
uses inference outputs no command, as the 2020 study's service did (its logs
show no inference event and a "Zero Band" output for every sample after the
goal was reached).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol, runtime_checkable

import numpy as np

from teleassist.errors import ConfigError, PluginError
from teleassist.model.inference import Inference, InferenceTables
from teleassist.model.user_model import UserModel
from teleassist.model.vocabulary import NO_COMMAND, ControlMapping
from teleassist.schemas import AssistanceDecision, Outcome

PAPER_CONDITIONS: tuple[str, ...] = ("none", "filter", "corrective")
"""The paper's three assistance conditions, by assistance-plugin name, in its order (schedules, tables, plots and
statistics follow it; the built-in plugins of these names are in :mod:`teleassist.plugins.assistance`)."""

OUTCOMES: tuple[Outcome, ...] = ("passed", "filtered", "corrected")
"""Outcome codes of the array API are indices into this tuple."""
PASSED, FILTERED, CORRECTED = 0, 1, 2
# NO_COMMAND (imported from the vocabulary, re-exported here): output index meaning "no command" (the study's Zero Band).
NO_ACTION = -1
"""Optimal-action index meaning "the task has no optimal action" (at the goal)."""
DEFAULT_EPSILON = 0.9
"""The 2020 study's entropy threshold ε (domain notes). Its logs only bracket it: every logged event whose
inferred action differed from the measured one was intervened on, up to H = 0.8071, and the study's three
fitted models never give a larger H, so any ε in (0.8071, 1] reproduces them, with < or <=. We use <=."""

_SAFETY_NOTES = {
    1: "; the correction would cross from the {measured} channel to the {target} channel, so it was blocked instead (safety: same channel)",
    2: "; the correction would turn a motion command into a mode switch, so it was blocked instead (safety: no motion to switch)",
    3: "; but the reading carries no command and a correction never creates one, so it passed as no command (safety: always on)",
}
SAME_CHANNEL, NO_MOTION_TO_SWITCH, NO_COMMAND_STAYS = 1, 2, 3
"""Codes of :attr:`DecisionTable.rule`: which safety rule changed an entry (0 none)."""


@dataclass(frozen=True, slots=True)
class Verdict:
    """What a policy does with one measured action."""

    outcome: Outcome
    output: str
    """The interface action passed on; "" means no command."""
    reason: str
    """A sentence that explains the outcome."""


@runtime_checkable
class AssistancePolicy(Protocol):
    """The contract of an assistance plugin."""

    name: str
    """The entry-point name, e.g. ``corrective``."""
    summary: str
    """One line for ``teleassist plugins list``."""
    uses_inference: bool
    """False when the policy never looks at the inference; the host may then skip inference entirely."""

    def decide(self, inference: Inference, *, epsilon: float) -> Verdict:
        """Pure: the same inference and ε always give the same verdict."""
        ...


@runtime_checkable
class ArrayPolicy(AssistancePolicy, Protocol):
    """A policy that can also decide over arrays of indices (an optional capability)."""

    def decide_arrays(
        self, measured: np.ndarray, inferred: np.ndarray, entropy: np.ndarray, evidence: np.ndarray, *, epsilon: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Outcome codes (indices into :data:`OUTCOMES`) and output indices (measured-label space, -1 = no command)."""
        ...


def gate(inference: Inference, epsilon: float) -> tuple[bool, str]:
    """Algorithm 2's condition: intervene when φ_inferred ≠ φm and H <= ε; returns it with its explanation."""
    i, m, h = inference.inferred, inference.measured, inference.entropy
    if inference.evidence <= 0.0:
        return False, f"the model gives measured {m} zero probability, so nothing can be inferred from it"
    if i == m:
        return False, f"inferred {i} equals measured {m}"
    if h > epsilon:
        return False, f"inferred {i} differs from measured {m} but H={h:.3f} > ε={epsilon:g}, too uncertain to intervene"
    return True, f"inferred {i} differs from measured {m} and H={h:.3f} <= ε={epsilon:g}"


def gate_arrays(
    measured: np.ndarray, inferred: np.ndarray, entropy: np.ndarray, evidence: np.ndarray, epsilon: np.ndarray | float
) -> np.ndarray:
    """:func:`gate` over arrays."""
    return (evidence > 0.0) & (inferred != measured) & (entropy <= epsilon)


@dataclass(frozen=True)
class SafetyOptions:
    """Limits on what assistance may do to a person's commands; all off by default (the study had none)."""

    same_channel: bool = False
    """Never correct across the interface's channels (sip-and-puff: puff vs sip polarity); block instead."""
    no_motion_to_switch: bool = False
    """Never turn a motion command into a mode switch; block instead."""
    max_per_event: int | None = None
    """At most this many interventions per blow or press; the rest of it passes as measured (never the "no command" at the goal)."""

    def __post_init__(self) -> None:
        if self.max_per_event is not None and self.max_per_event < 0:
            raise ValueError("max_per_event must be >= 0")


@dataclass(frozen=True, slots=True)
class Decision:
    """A decision with its explanation; maps onto :class:`~teleassist.schemas.AssistanceDecision`."""

    policy: str
    epsilon: float
    measured: str
    outcome: Outcome
    output: str
    reason: str
    inference: Inference | None = None

    @property
    def inferred(self) -> str:
        return self.inference.inferred if self.inference else ""

    @property
    def entropy(self) -> float:
        return self.inference.entropy if self.inference else 1.0

    def to_message(self, *, interface: str, event_id: int = 0, **header: object) -> AssistanceDecision:
        """The bus message; ``header`` sets :class:`~teleassist.schemas.Header` fields."""
        return AssistanceDecision(
            **header,  # type: ignore[arg-type]
            interface=interface,
            event_id=event_id,
            policy=self.policy,
            epsilon=self.epsilon,
            measured=self.measured,
            inferred=self.inferred,
            entropy=min(1.0, max(0.0, self.entropy)),
            outcome=self.outcome,
            output=self.output,
            reason=self.reason,
        )


class DecisionBatch(NamedTuple):
    """Decisions for n lanes: outcome codes and output indices (-1 = no command)."""

    outcome: np.ndarray
    output: np.ndarray


class CapState:
    """Per-lane state of the "at most K interventions per event" option for :meth:`DecisionTable.lookup`."""

    def __init__(self, lanes: int) -> None:
        self.event = np.full(lanes, -1, dtype=np.int64)
        self.count = np.zeros(lanes, dtype=np.int64)


class DecisionTable:
    """One policy's decisions for K stacked models: ``outcome`` and ``output`` per (model, mode, a* slot, φm).

    The a* axis has A + 1 slots; the last one (index :data:`NO_ACTION`) is
    "no optimal action". ``rule`` records which safety rule changed an
    entry (0 none, 1 same channel, 2 no motion to switch, 3 a correction of a
    reading that carries no command). Outputs are an index into Φ or
    :data:`NO_COMMAND`, never a deadband label.
    """

    def __init__(
        self,
        tables: InferenceTables,
        policy: AssistancePolicy,
        *,
        epsilon: float | np.ndarray = DEFAULT_EPSILON,
        safety: SafetyOptions = SafetyOptions(),
    ) -> None:
        K, M, A, J = tables.shape
        eps = np.broadcast_to(np.asarray(epsilon, dtype=np.float64), (K,))
        if not np.all((eps >= 0) & (eps <= 1)):
            raise ValueError("epsilon must be in [0, 1]")
        self.tables, self.policy, self.safety = tables, policy, safety
        self.epsilon = float(eps[0]) if K == 1 else eps
        measured = np.broadcast_to(np.arange(J, dtype=np.int8), (K, M, A, J))
        if callable(getattr(policy, "decide_arrays", None)):
            outcome, output = policy.decide_arrays(  # type: ignore[attr-defined]
                measured.reshape(-1),
                tables.inferred.reshape(-1),
                tables.entropy.reshape(-1),
                tables.likelihood.reshape(-1),
                epsilon=np.repeat(eps, M * A * J),
            )
        else:
            outcome, output = self._tabulate(tables, policy, eps)
        outcome = np.asarray(outcome, dtype=np.int8).reshape(K, M, A, J)
        output = np.asarray(output, dtype=np.int8).reshape(K, M, A, J)
        self.rules = SafetyRules(tables.mapping, tables.measured_labels, safety)
        outcome, output, rule = self.rules.apply(outcome, output, np.arange(M)[None, :, None, None], measured)
        goal_outcome = FILTERED if policy.uses_inference else PASSED
        as_measured = self.rules.as_measured
        self.outcome = np.concatenate([outcome, np.full((K, M, 1, J), goal_outcome, np.int8)], axis=2)
        self.output = np.concatenate(
            [output, np.full((K, M, 1, J), NO_COMMAND, np.int8) if policy.uses_inference else as_measured[measured[:, :, :1]]], axis=2
        )
        self.rule = np.concatenate([rule, np.zeros((K, M, 1, J), np.int8)], axis=2)
        for a in (self.outcome, self.output, self.rule):
            a.setflags(write=False)
        self._outcome_flat, self._output_flat = self.outcome.reshape(-1), self.output.reshape(-1)

    @staticmethod
    def _tabulate(tables: InferenceTables, policy: AssistancePolicy, eps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        K, M, A, J = tables.shape
        outcome = np.empty((K, M, A, J), np.int8)
        output = np.empty((K, M, A, J), np.int8)
        for k in range(K):
            for m in range(M):
                for a in range(A):
                    for j in range(J):
                        verdict = policy.decide(tables.known_goal_at(m, a, j, k), epsilon=float(eps[k]))
                        outcome[k, m, a, j], output[k, m, a, j] = verdict_codes(tables.measured_labels, policy, verdict)
        return outcome, output

    def lookup(
        self,
        mode: np.ndarray,
        optimal_action: np.ndarray,
        measured: np.ndarray,
        model: np.ndarray | None = None,
        *,
        event: np.ndarray | None = None,
        cap: CapState | None = None,
    ) -> DecisionBatch:
        """Decisions for n lanes of indices; ``optimal_action`` may be :data:`NO_ACTION`.

        With ``safety.max_per_event`` set, pass the lanes' ``event`` ids and a
        :class:`CapState` kept across calls.
        """
        A = self.outcome.shape[2]
        a = np.asarray(optimal_action, dtype=np.intp)
        a = np.where(a == NO_ACTION, A - 1, a)  # any other negative index is out of range, and flat_index says so
        flat = self.tables.flat_index(mode, a, measured, model, actions=A)
        outcome, output = self._outcome_flat[flat], self._output_flat[flat]
        if self.safety.max_per_event is not None:
            if event is None or cap is None:
                raise ValueError("a table with max_per_event needs the lanes' event ids and a CapState")
            event = np.asarray(event, dtype=np.int64)
            fresh = event != cap.event
            cap.count[fresh] = 0
            cap.event[:] = event
            intervening = (outcome != PASSED) & (a != A - 1)  # "no command at the goal" is task logic, not an intervention
            over = intervening & (cap.count >= self.safety.max_per_event)
            cap.count += intervening & ~over
            if over.any():
                outcome = np.where(over, PASSED, outcome).astype(np.int8)
                output = np.where(over, self.rules.as_measured[np.asarray(measured, dtype=np.intp)], output).astype(np.int8)
        return DecisionBatch(outcome, output)


def verdict_codes(measured_labels: Sequence[str], policy: AssistancePolicy, verdict: Verdict) -> tuple[int, int]:
    """A verdict as (outcome code, output index); rejects outputs outside the measured labels, naming the policy."""
    try:
        outcome = OUTCOMES.index(verdict.outcome)
    except ValueError:
        raise PluginError(
            f"assistance policy {policy.name!r} returned outcome {verdict.outcome!r}; expected one of {', '.join(OUTCOMES)}"
        ) from None
    if verdict.output == "":
        return outcome, NO_COMMAND
    try:
        return outcome, list(measured_labels).index(verdict.output)
    except ValueError:
        raise PluginError(
            f"assistance policy {policy.name!r} returned output {verdict.output!r}, which is not an action of the interface"
        ) from None


class SafetyRules:
    """The safety options compiled for one mapping and set of measured labels: per-label channels and action kinds.

    An option that cannot apply (``same_channel`` on an interface that declares
    no channels, ``no_motion_to_switch`` on a task without mode switches) is a
    :class:`~teleassist.errors.ConfigError`, never silently ignored: a person
    who asked for a limit must get it or be told.
    """

    def __init__(self, mapping: ControlMapping, labels: Sequence[str], options: SafetyOptions) -> None:
        self.options = options
        if options.same_channel and not mapping.interface.channels:
            raise ConfigError(
                f"the safety option same_channel cannot apply to interface {mapping.interface.name!r}: its InterfaceSpec declares no channels "
                "(declare InterfaceSpec(..., channels=(...)) or turn the option off)"
            )
        if options.no_motion_to_switch and not mapping.task.mode_switches:
            raise ConfigError(
                f"the safety option no_motion_to_switch cannot apply to task {mapping.task.name!r}: its TaskSpec declares no mode switches "
                "(declare TaskSpec(..., mode_switches=(...)) or turn the option off)"
            )
        self.channel = np.array([mapping.interface.channel(label) for label in labels]) if options.same_channel else None
        self.carries = np.arange(len(labels)) < len(mapping.interface.actions)
        """Per measured label: True when it is an action of Φ (a deadband class carries no command)."""
        self.as_measured = np.where(self.carries, np.arange(len(labels)), NO_COMMAND).astype(np.int8)
        """The output of passing each measured label as measured: itself, or no command for a deadband class."""
        self.is_switch = self.is_motion = None
        if options.no_motion_to_switch:
            switch = np.array([a in mapping.task.mode_switches for a in mapping.task.actions] + [False])
            action = np.full((len(mapping.task.modes), len(labels)), -1, np.intp)
            action[:, : len(mapping.interface.actions)] = mapping.action_of
            self.is_switch = switch[action]  # -1 (no action) reads the trailing False
            self.is_motion = (action >= 0) & ~self.is_switch
        self.active = self.channel is not None or self.is_switch is not None or not self.carries.all()

    def needed(self, outcome: int, measured: int) -> bool:
        """Whether :meth:`apply` can change this one entry (a fast path for scalar decisions)."""
        return self.active and (outcome == CORRECTED or not self.carries[measured])

    def apply(
        self, outcome: np.ndarray, output: np.ndarray, mode: np.ndarray, measured: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Turn the corrections the rules forbid into blocks (or, for a reading without a command, into no command); returns (outcome, output, rule)."""
        outcome, output, mode, measured = np.broadcast_arrays(outcome, output, mode, measured)
        rule = np.zeros(outcome.shape, np.int8)
        if not self.active:
            return outcome.astype(np.int8), output.astype(np.int8), rule
        silent = ~self.carries[measured]
        corrected = outcome == CORRECTED
        target = np.where(corrected, output, 0)
        rule[corrected & silent] = NO_COMMAND_STAYS
        if self.channel is not None:
            rule[(rule == 0) & corrected & (self.channel[target] != self.channel[measured])] = SAME_CHANNEL
        if self.is_switch is not None and self.is_motion is not None:
            rule[(rule == 0) & corrected & self.is_motion[mode, measured] & self.is_switch[mode, target]] = NO_MOTION_TO_SWITCH
        blocked = (rule == SAME_CHANNEL) | (rule == NO_MOTION_TO_SWITCH)
        outcome = np.where(blocked, FILTERED, np.where(rule == NO_COMMAND_STAYS, PASSED, outcome))
        return outcome.astype(np.int8), np.where(blocked | silent, NO_COMMAND, output).astype(np.int8), rule


class Decider:
    """A policy bound to ε and the safety options for one interface: one explained decision per inference.

    The per-message core shared by :class:`Assistant` (which tabulates every
    known-goal decision up front) and the live policy service (which decides
    on the inference results it receives over the bus). It holds the state of
    the per-event cap, so use one per stream of measured actions.
    """

    def __init__(
        self,
        policy: AssistancePolicy,
        *,
        mapping: ControlMapping,
        measured_labels: Sequence[str] = (),
        epsilon: float = DEFAULT_EPSILON,
        safety: SafetyOptions = SafetyOptions(),
    ) -> None:
        if not 0.0 <= epsilon <= 1.0:
            raise ValueError("epsilon must be in [0, 1]")
        self.policy, self.mapping, self.epsilon, self.safety = policy, mapping, float(epsilon), safety
        self.measured_labels = tuple(measured_labels) or mapping.interface.actions
        self.rules = SafetyRules(mapping, self.measured_labels, safety)
        self._event = -1
        self._count = 0

    def judge(self, inference: Inference) -> Decision:
        """The policy's verdict on one inference, after the safety options, as an explained decision (no per-event cap)."""
        verdict = self.policy.decide(inference, epsilon=self.epsilon)
        outcome, output = verdict_codes(self.measured_labels, self.policy, verdict)
        j = self.measured_labels.index(inference.measured)
        rule = 0
        if self.rules.needed(outcome, j):
            modes = self.mapping.task.modes
            # no mode (the interface form on a robot that publishes none): the rules in every mode, the strictest outcome wins
            m = np.array([modes.index(inference.mode)]) if inference.mode in modes else np.arange(len(modes))
            outcomes, outputs, rules = self.rules.apply(np.array([outcome]), np.array([output]), m, np.array([j]))
            k = int(np.argmax(rules > 0)) if (rules > 0).any() else 0
            outcome, output, rule = int(outcomes[k]), int(outputs[k]), int(rules[k])
        reason = verdict.reason
        if rule:
            spec = self.mapping.interface
            reason += _SAFETY_NOTES[rule].format(measured=spec.channel(inference.measured), target=spec.channel(verdict.output))
        label = "" if output == NO_COMMAND else self.measured_labels[output]
        return Decision(self.policy.name, self.epsilon, inference.measured, OUTCOMES[outcome], label, reason, inference)

    def decide(self, inference: Inference, *, event_id: int = 0) -> Decision:
        """:meth:`judge`, then the per-event cap when ``safety.max_per_event`` is set."""
        decision = self.judge(inference)
        return decision if self.safety.max_per_event is None else self.cap(decision, event_id)

    def no_optimal_action(self, measured: str) -> Decision:
        """The decision when the task has no optimal action (the robot is at the goal): no command for a policy that uses inference."""
        if self.policy.uses_inference:
            return Decision(
                self.policy.name,
                self.epsilon,
                measured,
                "filtered",
                "",
                "the task has no optimal action (the robot is at the goal): no command",
            )
        return self.passed(measured)

    def passed(self, measured: str) -> Decision:
        """What a policy that never looks at the inference does: pass the measured action (a deadband class passes as no command)."""
        return Decision(
            self.policy.name, self.epsilon, measured, "passed", self._as_measured(measured), f"{self.policy.name}: passed as measured"
        )

    def _as_measured(self, measured: str) -> str:
        return measured if measured in self.mapping.interface.actions else ""

    def blocked(self, measured: str, reason: str) -> Decision:
        """No command, for a reason outside the policy (a missing inference, an unknown label): safety first."""
        return Decision(self.policy.name, self.epsilon, measured, "filtered", "", reason)

    def cap(self, decision: Decision, event_id: int, capped: dict[object, Decision] | None = None, key: object = None) -> Decision:
        """At most ``max_per_event`` interventions per event; later ones pass as measured (``capped`` caches those decisions by ``key``)."""
        if event_id != self._event:
            self._event, self._count = event_id, 0
        if decision.outcome == "passed":
            return decision
        limit = self.safety.max_per_event
        assert limit is not None
        if self._count < limit:
            self._count += 1
            return decision
        hit = capped.get(key) if capped is not None and key is not None else None
        if hit is None:
            hit = Decision(
                decision.policy,
                decision.epsilon,
                decision.measured,
                "passed",
                self._as_measured(decision.measured),
                f"{decision.reason}; but this event already had {limit} intervention(s), so it passed as measured (safety: max per event)",
                decision.inference,
            )
            if capped is not None and key is not None:
                capped[key] = hit
        return hit


class Assistant:
    """One participant's assistance: a policy bound to a model, ε and safety options, deciding one measured action at a time.

    Every known-goal decision is built when the assistant is made, so
    :meth:`decide` is a dictionary lookup (plus the per-event cap when that
    option is on). The assistant is stateful only through that cap: use one
    per stream of measured actions.
    """

    def __init__(
        self,
        model: UserModel | InferenceTables,
        policy: AssistancePolicy,
        *,
        epsilon: float = DEFAULT_EPSILON,
        safety: SafetyOptions = SafetyOptions(),
    ) -> None:
        tables = model if isinstance(model, InferenceTables) else InferenceTables.from_model(model)
        if tables.shape[0] != 1:
            raise ValueError("an Assistant decides for one model; use DecisionTable for stacks")
        self.tables, self.policy, self.epsilon, self.safety = tables, policy, float(epsilon), safety
        self.table = DecisionTable(tables, policy, epsilon=epsilon, safety=safety)
        self.decider = Decider(policy, mapping=tables.mapping, measured_labels=tables.measured_labels, epsilon=epsilon, safety=safety)
        task = tables.mapping.task
        self._decisions: dict[tuple[str, str | None, str], Decision] = {}
        for m, mode in enumerate(task.modes):
            for a, action in enumerate((*task.actions, None)):
                for j, measured in enumerate(tables.measured_labels):
                    self._decisions[(mode, action, measured)] = self._build(m, a if action else NO_ACTION, j)
        self._capped: dict[object, Decision] = {}

    def _build(self, m: int, a: int, j: int) -> Decision:
        measured = self.tables.measured_labels[j]
        if a == NO_ACTION:
            return self.decider.no_optimal_action(measured)
        inference = self.tables.known_goal_at(m, a, j)
        decision = self.decider.judge(inference)
        expected = (OUTCOMES[int(self.table.outcome[0, m, a, j])], int(self.table.output[0, m, a, j]))
        if (decision.outcome, self._output_index(decision.output)) != expected:
            raise PluginError(
                f"assistance policy {self.policy.name!r}: decide_arrays disagrees with decide for mode {inference.mode}, "
                f"a* {inference.optimal_action}, measured {measured} ({expected[0]} vs {decision.outcome})"
            )
        return decision

    def _output_index(self, label: str) -> int:
        return NO_COMMAND if label == "" else self.tables.measured_labels.index(label)

    def decide(self, mode: str, optimal_action: str | None, measured: str, *, event_id: int = 0) -> Decision:
        """The decision for φm = ``measured`` in ``mode`` with a* = ``optimal_action`` (None, or "" as messages carry it: at the goal).

        ``measured == ""`` (no command) passes as no command. An unknown label
        raises :class:`~teleassist.model.vocabulary.UnknownLabel`.
        """
        optimal_action = optimal_action or None
        key = (mode, optimal_action, measured)
        decision = self._decisions.get(key)
        if decision is None:
            return self._unknown(key)
        if self.safety.max_per_event is None or optimal_action is None:  # "no command at the goal" is never capped
            return decision
        return self.decider.cap(decision, event_id, self._capped, key)

    def decide_full(self, mode: str, measured: str, prior: Sequence[float] | np.ndarray, *, event_id: int = 0) -> Decision:
        """The decision for φm with the full form of the inference (paper eq. 6); not tabulated, since the prior is continuous."""
        self.tables.measured_index(measured)
        return self.decider.decide(self.tables.full(mode, measured, prior), event_id=event_id)

    def _unknown(self, key: tuple[str, str | None, str]) -> Decision:
        mode, action, measured = key
        self.tables.mode_index(mode)
        if action is not None:
            self.tables.action_index(action)
        if measured == "":
            return Decision(self.policy.name, self.epsilon, "", "passed", "", "no command was measured")
        self.tables.measured_index(measured)
        raise AssertionError(f"no decision for {key}")  # unreachable: every valid key is tabulated
