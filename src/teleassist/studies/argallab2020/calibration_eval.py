"""Leave-one-participant-out evaluation of short calibrations on the 2020 study's data.

For each participant P and each calibration length k (prompts per command):

1. p(φm | φi) is fitted from k phase 2 prompts per command: the first k of
   the recording (one repeat) or k drawn without replacement (every further
   repeat); for a participant with no recording, k blows per command drawn
   from their full model. Nearly every prompt of the recordings holds one
   blow, so k prompts are about k blows. Counting is the study's
   (time-weighted, deadbands merged into Hard), like the full model's, so
   the only difference from the full calibration is k.
2. ``none``: the study's smoothing alone (0.01 on probabilities); ``prior``:
   with the population prior of the OTHER participants' full models only
   (:func:`~teleassist.model.priors.estimate_prior`), P never in its own pool.
3. p(φi | a, mode) is P's full model's: phase 1 is the internal model, which
   the 2020 protocol repeats until proficient; this evaluates the length of
   phase 2 alone.
4. Every measured action of P's logged filter and corrective trials is
   decided under the k-model and under the full model (known-goal form,
   ε 0.9, the trial's policy); the agreement is the fraction of events with
   the same outcome and the same output.

Nothing is tuned on P: the prior's mean and strength come from the others,
and its estimator was fixed before this evaluation was run.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from teleassist.model.agreement import decision_agreement
from teleassist.model.assistance import DEFAULT_EPSILON
from teleassist.model.errors import DataError
from teleassist.model.fitting import DistortionTrial, FitOptions, distortion_counts, fit_model, smooth
from teleassist.model.inference import InferenceTables
from teleassist.model.priors import PoolMember, PopulationPrior, estimate_prior
from teleassist.model.stopping import expected_changes
from teleassist.model.user_model import UserModel
from teleassist.model.vocabulary import SNP_POINT_ROBOT
from teleassist.plugins.assistance import load_policy
from teleassist.studies.argallab2020.replay_events import POLICIES, ReplayEvents, read_replay_events

DEFAULT_BLOWS = (1, 2, 3, 5, 8, 15)
METHODS = ("none", "prior")
GOAL = 0.99
"""Mean decision agreement a calibration length must reach (issue 20: at 3 prompts per command or fewer, with the prior)."""
FIT_OPTIONS = FitOptions()
"""The study's fitting: time-weighted, deadbands merged into Hard, 0.01 on probabilities."""


@dataclass(frozen=True, eq=False)
class Participant:
    """What the evaluation needs of one participant."""

    sid: str
    model: UserModel
    """The full calibration."""
    model_ref: str
    """Where the full model came from."""
    distortion: list[DistortionTrial] | None
    """The phase 2 recording; None when blows are drawn from the full model."""
    events: ReplayEvents


@dataclass(frozen=True)
class Row:
    """One line of ``calibration.csv``."""

    participant: str
    method: str
    blows_per_command: int
    repeats: int
    agreement_mean: float
    agreement_min: float
    expected_change: float
    """Mean over repeats of the largest expected L1 change of a row from one more prompt (the stopping rule's figure)."""
    row_tv: float
    """Mean total-variation distance of the fitted p(φm | φi) rows from the full model's (over rows and repeats)."""
    entropy_error: float
    """Mean |ΔH| of the known-goal posterior's normalised entropy against the full model's, over the events (and repeats)."""
    source: str
    """``recording`` or ``model`` (blows drawn from the full model)."""
    events: int


def load_participants(calibration: Path | None, trials: Path, models: Path | None) -> list[Participant]:
    """Participants with trial logs and a full model (``models/<sid>.json``, else fitted from ``calibration/<sid>/``)."""
    from teleassist.studies.argallab2020.calibration import read_calibration
    from teleassist.studies.argallab2020.models import read_any_model
    from teleassist.studies.argallab2020.trials import find_trials

    found = find_trials(trials)
    out = []
    for sid, files in found.items():
        recording = read_calibration(calibration / sid) if calibration is not None and (calibration / sid).is_dir() else None
        model_path = models / f"{sid}.json" if models is not None else None
        if model_path is not None and model_path.is_file():
            model, ref = read_any_model(model_path, participant=sid), str(model_path)
        elif recording is not None:
            model = fit_model(sid, SNP_POINT_ROBOT, recording.internal, recording.distortion, FIT_OPTIONS).model
            ref = f"fitted from {recording.folder}"
        else:
            continue
        events = read_replay_events(sid, files, model.mapping, model.measured_labels)
        out.append(Participant(sid, model, ref, recording.distortion if recording else None, events))
    if len(out) < 2:
        raise DataError(f"{trials}: a leave-one-out evaluation needs at least 2 participants with trials and a model (found {len(out)})")
    return out


def _chosen(trials: Sequence[DistortionTrial], k: int, rng: np.random.Generator | None) -> list[DistortionTrial]:
    """k prompts of every command: the first k in recording order, or k drawn without replacement."""
    by_command: dict[str, list[DistortionTrial]] = {}
    for t in trials:
        by_command.setdefault(t.intended, []).append(t)
    out = []
    for group in by_command.values():
        if rng is None or k >= len(group):
            out += group[:k]
        else:
            out += [group[i] for i in sorted(rng.choice(len(group), size=k, replace=False))]
    return out


def short_counts(p: Participant, k: int, repeats: int, rng: np.random.Generator) -> np.ndarray:
    """(repeats, I, J) counts of k prompts per command: repeat 0 the first k (recording), every other one a random draw."""
    out = np.empty((repeats, *p.model.p_um_given_ui.shape))
    for r in range(repeats):
        if p.distortion is not None:
            out[r] = distortion_counts(
                _chosen(p.distortion, k, None if r == 0 else rng), p.model.mapping.interface, FIT_OPTIONS, every_row=False
            )[0]
        else:
            out[r] = np.stack([rng.multinomial(k, row / row.sum()) for row in p.model.p_um_given_ui])
    return out


def short_model(counts: np.ndarray, prior: PopulationPrior | None) -> np.ndarray:
    """p(φm | φi) from counts (..., I, J) as :func:`~teleassist.model.fitting.fit_model` makes it; a row with nothing in it is uniform."""
    total = counts + (0.0 if prior is None else prior.distortion.pseudo_counts)
    return smooth(np.where(total.sum(axis=-1, keepdims=True) > 0, total, 1.0), FIT_OPTIONS)


def prior_for(p: Participant, everyone: Sequence[Participant]) -> PopulationPrior:
    """The prior of the other participants' full models."""
    members = [PoolMember(o.model_ref, o.model.digest, o.model) for o in everyone if o.sid != p.sid]
    return estimate_prior(members, p.model.mapping, p.model.measured_labels, source="leave-one-out")


def evaluate_calibration(
    participants: Sequence[Participant],
    *,
    blows: Sequence[int] = DEFAULT_BLOWS,
    repeats: int = 1,
    seed: int = 0,
    epsilon: float = DEFAULT_EPSILON,
) -> list[Row]:
    """Every (participant, method, k) row; see the module docstring."""
    if repeats < 1:
        raise ValueError("repeats must be >= 1")
    if not blows or min(blows) < 1:
        raise ValueError("calibration lengths must be >= 1 prompt per command")
    policies = {name: load_policy(name) for name in POLICIES}
    rows = []
    for n, p in enumerate(participants):
        reference = InferenceTables.from_model(p.model)
        events = p.events.counts(p.model.mapping, p.model.measured_labels)
        priors = {"none": None, "prior": prior_for(p, participants)}
        for k in blows:
            rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(n, k)))
            counts = short_counts(p, k, repeats, rng)
            for method, prior in priors.items():
                um = short_model(counts, prior)
                tables = InferenceTables(
                    p.model.mapping,
                    np.broadcast_to(p.model.p_ui_given_a, (repeats, *p.model.p_ui_given_a.shape)),
                    um,
                    p.model.measured_labels,
                )
                agree = decision_agreement(tables, reference, events, policies, epsilon=epsilon)
                weights = sum(events.counts.values())
                dh = np.abs(tables.entropy - reference.entropy)
                entropy_error = float((dh * weights[None]).sum() / (repeats * max(1, weights.sum())))
                row_tv = float(0.5 * np.abs(um - p.model.p_um_given_ui[None]).sum(axis=-1).mean())
                change = expected_changes(counts, FIT_OPTIONS, None if prior is None else prior.distortion.pseudo_counts).max(axis=-1)
                rows.append(
                    Row(
                        p.sid,
                        method,
                        k,
                        repeats,
                        float(agree.mean()),
                        float(agree.min()),
                        float(np.mean(change)),
                        row_tv,
                        entropy_error,
                        "recording" if p.distortion is not None else "model",
                        events.total,
                    )
                )
    return rows


def sensitivity(p: Participant, participants: Sequence[Participant], *, epsilon: float = DEFAULT_EPSILON) -> dict[str, float]:
    """Agreement of reference points that need no calibration at all: the prior alone, and a uniform p(φm | φi).

    Where a uniform distortion already gives every decision of the full
    model, the decisions do not depend on p(φm | φi) (a proficient internal
    model decides them), and agreement cannot tell calibrations apart.
    """
    policies = {name: load_policy(name) for name in POLICIES}
    reference = InferenceTables.from_model(p.model)
    events = p.events.counts(p.model.mapping, p.model.measured_labels)
    shape = p.model.p_um_given_ui.shape
    candidates = {"prior alone": short_model(np.zeros(shape), prior_for(p, participants)), "uniform": np.full(shape, 1.0 / shape[-1])}
    return {
        name: float(
            decision_agreement(
                InferenceTables(p.model.mapping, p.model.p_ui_given_a, um, p.model.measured_labels),
                reference,
                events,
                policies,
                epsilon=epsilon,
            )[0]
        )
        for name, um in candidates.items()
    }


def smallest_length(rows: Sequence[Row], method: str, goal: float = GOAL) -> tuple[int | None, dict[str, int | None]]:
    """The smallest k whose agreement, averaged over participants, reaches ``goal``; and the smallest k per participant."""
    mine = [r for r in rows if r.method == method]
    per: dict[str, int | None] = {}
    for r in sorted(mine, key=lambda r: r.blows_per_command):
        if r.participant not in per:
            per[r.participant] = None
        if per[r.participant] is None and r.agreement_mean >= goal:
            per[r.participant] = r.blows_per_command
    ks = sorted({r.blows_per_command for r in mine})
    overall = next((k for k in ks if np.mean([r.agreement_mean for r in mine if r.blows_per_command == k]) >= goal), None)
    return overall, per


def write_csv(rows: Sequence[Row], path: Path) -> Path:
    """``calibration.csv``: one line per (participant, method, k)."""
    import polars as pl

    from teleassist.lake.layout import write_atomic

    frame = pl.DataFrame([r.__dict__ for r in rows]).with_columns(pl.col(pl.Float64).round(6))
    return write_atomic(path, lambda tmp: frame.write_csv(tmp))


def plot(rows: Sequence[Row], path: Path, goal: float = GOAL) -> Path:
    """Agreement against calibration length, one line per participant and method (matplotlib Agg)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from teleassist.lake.layout import write_atomic

    fig, ax = plt.subplots(figsize=(6.4, 4.2), dpi=120)
    styles = {"none": "--", "prior": "-"}
    for sid in dict.fromkeys(r.participant for r in rows):
        for method in METHODS:
            mine = sorted((r for r in rows if r.participant == sid and r.method == method), key=lambda r: r.blows_per_command)
            if mine:
                ax.plot(
                    [r.blows_per_command for r in mine],
                    [100 * r.agreement_mean for r in mine],
                    styles[method],
                    marker="o",
                    label=f"{sid} {method}",
                )
    ax.axhline(100 * goal, color="grey", linewidth=0.8)
    ax.set_xscale("log")
    ks = sorted({r.blows_per_command for r in rows})
    ax.set_xticks(ks, [str(k) for k in ks])
    ax.set_xlabel("calibration prompts per command (phase 2)")
    ax.set_ylabel("decisions as under the full calibration (%)")
    ax.set_title("Short calibration, leave one participant out (2020 study)")
    ax.legend(fontsize=8, ncol=2)
    ax.grid(alpha=0.3)
    fig.tight_layout()

    def save(tmp: Path) -> None:
        fig.savefig(tmp, format="png")

    write_atomic(path, save)
    plt.close(fig)
    return path


def summary_lines(rows: Sequence[Row], goal: float = GOAL) -> list[str]:
    """The table and the smallest length that reaches the goal, per method."""
    lines = [
        f"{'participant':<11} {'method':<6} {'k':>3} {'repeats':>7} {'agree mean':>10} {'agree min':>9} {'row TV':>7} {'|ΔH|':>6} {'exp. change':>11}"
    ]
    for r in rows:
        lines.append(
            f"{r.participant:<11} {r.method:<6} {r.blows_per_command:>3} {r.repeats:>7} {100 * r.agreement_mean:>9.2f}% {100 * r.agreement_min:>8.2f}%"
            f" {r.row_tv:>7.3f} {r.entropy_error:>6.3f} {r.expected_change:>11.3f}"
        )
    for method in METHODS:
        overall, per = smallest_length(rows, method, goal)
        each = ", ".join(f"{sid} {k if k is not None else 'never'}" for sid, k in per.items())
        lines.append(
            f"{method}: smallest prompts per command reaching {100 * goal:g}% mean agreement: "
            + (str(overall) if overall is not None else "not reached")
            + f" (per participant: {each})"
        )
    return lines


def goal_holds(rows: Sequence[Row], goal: float = GOAL, within: int = 3) -> bool:
    """Issue 20's goal: with the prior, mean agreement >= ``goal`` at ``within`` prompts per command or fewer."""
    overall, _ = smallest_length(rows, "prior", goal)
    return overall is not None and overall <= within
