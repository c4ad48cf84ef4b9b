"""The task-agnostic interface form, run counterfactually over the 2020 study's assisted trials, against the decisions the study logged.

The trial logs do not contain the prompted intention, so what can be
measured is agreement: each participant's ``filter`` and ``corrective``
trials, as the importer reconstructs them (raw pressures, measured actions
with their blow ids, the logged decisions: see
:mod:`~teleassist.studies.argallab2020.importer`), go through the inference
service's own interface-form join (:class:`~teleassist.services.inference.intent.IntentStream`,
causal: a decision sees only the samples up to its own), and the trial's
policy decides on each result at the study's ε with the same gate as the
known-goal form. That decision is compared with the one the study logged
from the known-goal form.

The intent model of a participant never saw them: it is trained on the
phase-2 blows of the other participants with a calibration recording (002
and 003 have one; 004 gets the model pooled from both).

Reported per participant and policy: events compared, agreement (outcome and
output both equal), how many of the study's interventions the interface form
also made (and with the same output), how many of the study's passes it also
passed, and the events it gave no result for (a sample whose blow the
tracker had seen no raw sample of: no command, never a guess).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from teleassist.model.assistance import DEFAULT_EPSILON, Decider
from teleassist.model.intent import IntentModel
from teleassist.model.intent.model import Kind
from teleassist.model.intent.training import train
from teleassist.model.vocabulary import SNP_POINT_ROBOT
from teleassist.plugins.assistance import load_policy
from teleassist.schemas import AssistanceDecision, InferenceResult, MeasuredAction, SipPuffSample, Stream
from teleassist.services.inference.intent import IntentStream
from teleassist.services.policy.core import inference_of
from teleassist.studies.argallab2020.importer import subject_job, subject_messages
from teleassist.studies.argallab2020.phase2 import calibration_blows

POLICIES = ("filter", "corrective")


@dataclass(frozen=True)
class AgreementRow:
    """One line of ``interface_agreement.csv``: one participant under one policy."""

    participant: str
    policy: str
    trained_on: str
    """The participants whose phase-2 blows trained the intent model."""
    events: int
    """Logged decisions on a measured command."""
    agree: int
    """Same outcome and same output."""
    logged_interventions: int
    also_intervened: int
    """Of the study's interventions, the ones the interface form also made (filtered, or corrected to the same command)."""
    logged_passes: int
    also_passed: int
    no_result: int
    """Events the interface form gave no result for."""

    @property
    def agreement(self) -> float:
        return self.agree / self.events if self.events else 0.0


def intent_models(calibration: Path, participants: Sequence[str], *, kind: Kind = "logistic", seed: int = 0) -> dict[str, IntentModel]:
    """For every participant, a model trained on the phase-2 blows of the other participants with a recording."""
    blows, files = calibration_blows(calibration)
    out = {}
    for p in participants:
        others = sorted(q for q in blows if q != p)
        data = [b for q in others for b in blows[q]]
        out[p] = train(kind, data, mode="pooled", seed=seed, sources=files)
    return out


def agreement(src: Path, participant: str, model: IntentModel, *, epsilon: float = DEFAULT_EPSILON) -> list[AgreementRow]:
    """One participant's assisted trials through the interface form; see the module docstring."""
    _, messages = subject_messages(subject_job(src, participant))
    timeline = sorted(
        (
            (t_ns, rank, order, msg)
            for rank, stream in enumerate((Stream.RAW, Stream.MEASURED, Stream.DECISION))
            for order, (_, t_ns, msg) in enumerate(messages.get(stream, []))
        ),
        key=lambda x: x[:3],
    )
    stream = IntentStream(model, raw_wait_ns=0)
    deciders = {p: Decider(load_policy(p), mapping=SNP_POINT_ROBOT, epsilon=epsilon) for p in POLICIES}
    results: dict[tuple[int, int, str], InferenceResult] = {}
    tally = {p: [0] * 7 for p in POLICIES}
    for *_, msg in timeline:
        if isinstance(msg, AssistanceDecision):
            if msg.policy in POLICIES and msg.measured:
                _count(tally[msg.policy], msg, results.pop((msg.origin_ns, msg.event_id, msg.measured), None), deciders[msg.policy])
            continue
        answered = (
            stream.on_raw(msg)
            if isinstance(msg, SipPuffSample)
            else stream.on_measured(msg, msg.seq)
            if isinstance(msg, MeasuredAction)
            else []
        )
        for m, _, r in answered:
            if r is not None:
                results[(m.origin_ns, m.event_id, m.action)] = r
    trained = ",".join(model.training.participants)
    return [AgreementRow(participant, p, trained, *tally[p]) for p in POLICIES]


def _count(t: list[int], logged: AssistanceDecision, result: InferenceResult | None, decider: Decider) -> None:
    """Tally: events, agree, logged interventions, also intervened, logged passes, also passed, no result."""
    t[0] += 1
    intervened = logged.outcome != "passed"
    t[2 if intervened else 4] += 1
    inference = None if result is None else inference_of(result, SNP_POINT_ROBOT)
    if inference is None:
        t[6] += 1
        return
    ours = decider.judge(inference)
    same = (ours.outcome, ours.output) == (logged.outcome, logged.output)
    t[1] += same
    if intervened:
        t[3] += same
    else:
        t[5] += ours.outcome == "passed"


def evaluate_agreement(src: Path, participants: Sequence[str], *, kind: Kind = "logistic", seed: int = 0) -> list[AgreementRow]:
    models = intent_models(src / "calibration", participants, kind=kind, seed=seed)
    return [row for p in participants for row in agreement(src, p, models[p])]


def summary_lines(rows: Sequence[AgreementRow]) -> list[str]:
    lines = [
        f"{'participant':<11} {'policy':<10} {'trained on':<10} {'events':>6} {'agree':>7} {'study int.':>10} {'also':>6} "
        f"{'study pass':>10} {'also':>6} {'no result':>9}"
    ]
    for r in rows:
        lines.append(
            f"{r.participant:<11} {r.policy:<10} {r.trained_on:<10} {r.events:>6} {100 * r.agreement:>6.1f}% {r.logged_interventions:>10} "
            f"{r.also_intervened:>6} {r.logged_passes:>10} {r.also_passed:>6} {r.no_result:>9}"
        )
    return lines
