"""Counterfactual replay of the 2020 study's assisted trials through an adaptive model.

Each participant's filter and corrective events run in session order
(:mod:`~teleassist.studies.argallab2020.replay_events`) through an
:class:`~teleassist.model.adaptation.Adapter` that starts from

- ``full``: the participant's full calibration, or
- ``prior``: the population prior of the OTHER participants alone (its mean
  with the study's smoothing for p(φm | φi), strength α as the rows'
  effective prompts; p(φi | a) is the participant's full model's, as in the
  calibration evaluation).

At every event the known-goal inference of the current model decides with
the trial's policy (ε 0.9); that decision is compared with the one the study
logged, and the event (grouped by blow) is evidence for the adapter unless
the decision corrected it or the evidence gate refuses it
(:func:`~teleassist.model.adaptation.usable_evidence`, the service's rule). The report: agreement with the logged decisions
(adaptive, and the start model kept static), and how far the rows end from
the full calibration (total-variation distance per row), with the number of
versions the announcement rule would have published.

The replay is counterfactual: the person's later blows reacted to the study's
decisions, not to the adaptive model's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from teleassist.model.adaptation import Adapter, AdaptOptions
from teleassist.model.assistance import DEFAULT_EPSILON, OUTCOMES, DecisionTable
from teleassist.model.inference import Inference, InferenceTables, normalized_entropy
from teleassist.model.user_model import ModelMetadata, UserModel
from teleassist.plugins.assistance import load_policy
from teleassist.studies.argallab2020.calibration_eval import Participant, prior_for, short_model
from teleassist.studies.argallab2020.replay_events import POLICIES

STARTS = ("full", "prior")


@dataclass(frozen=True)
class AdaptationRow:
    """One line of ``adaptation.csv``."""

    participant: str
    start: str
    events: int
    blows: int
    agreement_adaptive: float
    """Fraction of events decided as the study logged them, with the adaptive model."""
    agreement_static: float
    """The same with the start model kept as it is."""
    tv_start: float
    """Mean total-variation distance of the start rows of p(φm | φi) from the full calibration's."""
    tv_end: float
    """The same for the adapted rows at the end of the session."""
    tv_end_max: float
    updates: int
    refused: int
    versions: int
    """New model versions the announcement rule would have published."""


def start_model(p: Participant, everyone: Sequence[Participant], start: str) -> UserModel:
    """The model adaptation starts from: the full calibration, or the others' prior alone (a partial calibration of 0 prompts)."""
    if start == "full":
        return p.model
    prior = prior_for(p, everyone)
    um = short_model(np.zeros(p.model.p_um_given_ui.shape), prior)
    metadata = ModelMetadata(
        method="time-weighted+prior",
        smoothing=p.model.metadata.smoothing,
        calibration="partial",
        prompts=dict.fromkeys(p.model.mapping.interface.actions, 0),
        prior=prior.record(),
    )
    return UserModel(p.sid, p.model.mapping, p.model.p_ui_given_a, um, metadata, p.model.measured_labels, ref=f"{p.sid}/prior-alone")


def replay(p: Participant, base: UserModel, options: AdaptOptions, *, epsilon: float = DEFAULT_EPSILON) -> AdaptationRow:
    """Every event of ``p`` through an adapter started at ``base``; see the module docstring.

    The adapter applies a blow's evidence when the next blow starts, so the
    model is constant within a blow and each blow's events are decided by one
    table lookup; the events are then fed to the adapter one by one.
    """
    policies = [load_policy(name) for name in POLICIES]
    task = base.mapping.task
    adapter = Adapter(base, options)
    e = p.events
    static = [DecisionTable(InferenceTables.from_model(base), policy, epsilon=epsilon) for policy in policies]
    agree = agree_static = versions = 0
    bounds = np.flatnonzero(np.diff(e.blow)) + 1
    for lo, hi in zip(np.r_[0, bounds], np.r_[bounds, len(e)]):
        k = int(e.policy[lo])  # a blow lies within one trial, so one policy
        m, a, j = e.mode[lo:hi], e.action[lo:hi], e.measured[lo:hi]
        tables = InferenceTables(base.mapping, base.p_ui_given_a, adapter.p_um_given_ui, base.measured_labels)
        ours = DecisionTable(tables, policies[k], epsilon=epsilon).lookup(m, a, j)
        theirs = static[k].lookup(m, a, j)
        logged_outcome, logged_output = e.outcome[lo:hi], e.output[lo:hi]
        agree += int(((ours.outcome == logged_outcome) & (ours.output == logged_output)).sum())
        agree_static += int(((theirs.outcome == logged_outcome) & (theirs.output == logged_output)).sum())
        joint = base.p_ui_given_a[m, a] * tables.p_um_given_ui[0][:, j].T
        total = joint.sum(axis=-1, keepdims=True)
        posterior = np.where(total > 0, joint / np.where(total > 0, total, 1.0), 1.0 / joint.shape[1])
        entropy = normalized_entropy(posterior)
        for n in range(hi - lo):
            evidence = Inference(
                form="known_goal",
                mode=task.modes[int(m[n])],
                measured=base.measured_labels[int(j[n])],
                inferred="",
                entropy=float(entropy[n]),
                labels=base.mapping.interface.actions,
                posterior=tuple(posterior[n].tolist()),
                evidence=float(total[n, 0]),
                optimal_action=task.actions[int(a[n])],
            )
            adapter.observe_inference(evidence, OUTCOMES[int(ours.outcome[n])], event_id=int(e.blow[lo]))
        if adapter.should_announce():
            adapter.announce(fitted_at="")
            versions += 1
    adapter.flush()
    full = p.model.p_um_given_ui
    tv = lambda um: 0.5 * np.abs(um - full).sum(axis=-1)  # noqa: E731
    n = max(1, len(e))
    return AdaptationRow(
        p.sid,
        "full" if base is p.model else "prior",
        len(e),
        len(np.unique(e.blow)),
        agree / n,
        agree_static / n,
        float(tv(base.p_um_given_ui).mean()),
        float(tv(adapter.p_um_given_ui).mean()),
        float(tv(adapter.p_um_given_ui).max()),
        adapter.updates,
        adapter.refused,
        versions,
    )


def evaluate_adaptation(participants: Sequence[Participant], options: AdaptOptions | None = None) -> list[AdaptationRow]:
    """Every participant from every start (:data:`STARTS`)."""
    options = options or AdaptOptions()
    return [replay(p, start_model(p, participants, start), options) for p in participants for start in STARTS]


def summary_lines(rows: Sequence[AdaptationRow]) -> list[str]:
    lines = [
        f"{'participant':<11} {'start':<5} {'events':>6} {'blows':>5} {'agree adapt':>11} {'agree static':>12} "
        f"{'TV start':>8} {'TV end':>7} {'TV end max':>10} {'updates':>7} {'refused':>7} {'versions':>8}"
    ]
    for r in rows:
        lines.append(
            f"{r.participant:<11} {r.start:<5} {r.events:>6} {r.blows:>5} {100 * r.agreement_adaptive:>10.2f}% {100 * r.agreement_static:>11.2f}% "
            f"{r.tv_start:>8.3f} {r.tv_end:>7.3f} {r.tv_end_max:>10.3f} {r.updates:>7} {r.refused:>7} {r.versions:>8}"
        )
    return lines
