"""The decision checker: recompute every logged inference event of the study's assisted trials and compare.

For each subject folder under the trials root with a model ``<subject>.json``
in the models folder (a teleassist model or a 2020-study one), every inference
event of its ``filter`` and ``corrective`` trials is recomputed with the
known-goal inference and the trial's own policy (through the batch API, one
table lookup per event), and compared with what the study logged:

- ``u_intended`` with φ_inferred,
- ``normalized_h`` with the normalised entropy, within a tolerance,
- ``is_corrected_or_filtered`` with "the outcome is not passed",
- ``u_corrected`` with the output (the study's ``Zero Band`` is no command).

An event matches when all four agree. An event that cannot be paired with a
measured label counts as a mismatch of its own kind.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from teleassist.model.assistance import NO_COMMAND, PASSED, Assistant
from teleassist.model.errors import DataError
from teleassist.model.inference import encode
from teleassist.model.user_model import UserModel
from teleassist.plugins.assistance import load_policy
from teleassist.studies.argallab2020.models import read_any_model
from teleassist.studies.argallab2020.trials import (
    DEFAULT_PAIR_WINDOW,
    LoggedInferences,
    find_trials,
    iter_logged_inferences,
)
from teleassist.studies.argallab2020.trials import NO_COMMAND as STUDY_NO_COMMAND

FIELDS = ("pairing", "u_intended", "normalized_h", "is_corrected_or_filtered", "u_corrected")
"""Mismatch kinds, in report order."""


@dataclass(frozen=True)
class Mismatch:
    """One recomputed event that differs from the log."""

    file: str
    time: float
    mode: str
    optimal_action: str
    measured: str
    fields: tuple[str, ...]
    logged: str
    recomputed: str


@dataclass
class SubjectReport:
    subject: str
    model: str = ""
    """The model file used; "" when the subject was skipped."""
    skipped: str = ""
    """Why the subject was skipped."""
    trials: int = 0
    """Assisted trials checked."""
    decisions: int = 0
    matched: int = 0
    mismatches: Counter[str] = field(default_factory=Counter)
    examples: list[Mismatch] = field(default_factory=list)
    unanswered: Counter[str] = field(default_factory=Counter)
    """Measured commands with no inference event, by waypoint and whether the end marker cut them off."""


@dataclass
class VerifyReport:
    subjects: list[SubjectReport]

    @property
    def decisions(self) -> int:
        return sum(s.decisions for s in self.subjects)

    @property
    def matched(self) -> int:
        return sum(s.matched for s in self.subjects)

    def summary(self) -> str:
        """``matched N of M decisions (P%)``; P is never rounded up to 100."""
        n, m = self.matched, self.decisions
        pct = ("100" if m else "0") if m == 0 or n == m else f"{np.floor(10000 * n / m) / 100:.2f}"
        return f"matched {n} of {m} decisions ({pct}%)"


def _model_for(models_dir: Path, subject: str) -> Path | None:
    path = models_dir / f"{subject}.json"
    return path if path.is_file() else None


def check_trial(log: LoggedInferences, assistant: Assistant, *, tolerance: float, keep: int, report: SubjectReport) -> None:
    """Recompute one trial's events with the batch API and add the comparison to ``report``."""
    tables, table = assistant.tables, assistant.table
    n = len(log)
    if n == 0:
        return
    paired = np.array([m != "" for m in log.measured])
    where = f"{log.trial.path}"
    try:
        mode = encode(log.mode, tables.mapping.task.modes, "mode")
        action = encode(log.optimal_action, tables.mapping.task.actions, "optimal_a")
        measured = encode([m or tables.labels[0] for m in log.measured], tables.measured_labels, "measured label")
    except ValueError as exc:
        raise DataError(f"{where}: {exc}") from None
    inference = tables.known_goal_batch(mode, action, measured)
    decision = table.lookup(mode, action, measured)
    labels = np.array((*tables.measured_labels, STUDY_NO_COMMAND))
    inferred = labels[inference.inferred]
    output = labels[np.where(decision.output == NO_COMMAND, len(labels) - 1, decision.output)]
    bad = {
        "pairing": ~paired,
        "u_intended": paired & (inferred != np.array(log.u_intended)),
        "normalized_h": paired & ~(np.abs(inference.entropy - log.normalized_h) <= tolerance),
        "is_corrected_or_filtered": paired & ((decision.outcome != PASSED) != log.corrected_or_filtered),
        "u_corrected": paired & (output != np.array(log.u_corrected)),
    }
    any_bad = np.zeros(n, dtype=bool)
    for name in FIELDS:
        report.mismatches[name] += int(bad[name].sum())
        any_bad |= bad[name]
    report.decisions += n
    report.matched += int(n - any_bad.sum())
    for k in np.flatnonzero(any_bad)[: max(0, keep - len(report.examples))]:
        fields = tuple(f for f in FIELDS if bad[f][k])
        logged = f"u_intended={log.u_intended[k]} h={log.normalized_h[k]:.6f} flag={log.corrected_or_filtered[k]} u_corrected={log.u_corrected[k]}"
        ours = (
            "no measured label to pair with"
            if not paired[k]
            else (
                f"u_intended={inferred[k]} h={inference.entropy[k]:.6f} flag={bool(decision.outcome[k] != PASSED)} u_corrected={output[k]}"
            )
        )
        report.examples.append(
            Mismatch(log.trial.path.name, float(log.time[k]), log.mode[k], log.optimal_action[k], log.measured[k], fields, logged, ours)
        )
    for u in log.unanswered:
        report.unanswered[f"at {u.location or '?'}" + (", cut off by the end marker" if u.cut_off else "")] += 1


def verify_decisions(
    trials_dir: str | Path,
    models_dir: str | Path,
    *,
    epsilon: float = 0.9,
    tolerance: float = 1e-3,
    pair_window: float = DEFAULT_PAIR_WINDOW,
    keep: int = 20,
) -> VerifyReport:
    """Check every subject under ``trials_dir`` against its model in ``models_dir``; ``keep`` mismatches are kept per subject as examples."""
    trials_dir, models_dir = Path(trials_dir), Path(models_dir)
    if not models_dir.is_dir():
        raise DataError(f"{models_dir}: not a folder of models")
    found = find_trials(trials_dir)
    if not found:
        raise DataError(f"{trials_dir}: no trial logs named <subject>/<subject>_<condition>_assistance_<block>_<trial>.csv[.gz]")
    policies = {name: load_policy(name) for name in ("filter", "corrective")}
    reports = []
    for subject, trials in found.items():
        report = SubjectReport(subject)
        reports.append(report)
        path = _model_for(models_dir, subject)
        if path is None:
            report.skipped = f"no model {models_dir / (subject + '.json')}"
            continue
        model: UserModel = read_any_model(path, participant=subject)
        report.model = str(path)
        assistants = {name: Assistant(model, policy, epsilon=epsilon) for name, policy in policies.items()}
        for log in iter_logged_inferences(trials, pair_window=pair_window):
            report.trials += 1
            check_trial(log, assistants[log.trial.policy], tolerance=tolerance, keep=keep, report=report)
    return VerifyReport(reports)
