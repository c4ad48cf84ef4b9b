"""Calibration fitting (paper section VII-B): personalised p(φi | a) and p(φm | φi) from prompted sessions.

Phase 1 (the internal model): the participant is shown a task action in a
mode and answers with an interface action; every answered prompt is one count
for p(φi | a, mode). Phase 2 (input distortion): the participant is asked for
an interface action and issues it; the discretiser's labels of the samples in
the response window are the evidence for p(φm | φi = asked).

Phase 2 counting, by name:

- ``time-weighted`` (the 2020 study): each prompt contributes the fraction of
  its labelled samples in each class, and the fractions are averaged over the
  prompts. Samples arrive at a fixed rate while blowing, so this weighs each
  class by the time spent in it, and each prompt equally. (Checked on the
  study's own recordings: this reproduces its fitted models to within 3e-4.)
- ``pooled``: every labelled sample counts once, whatever its prompt.
- ``per-blow``: every blow counts once, labelled by its strongest sample
  (largest magnitude; the most frequent label when no magnitudes were
  recorded). One blow is one attempt, so this is the better-founded choice
  for a distortion model.

Deadband samples are merged into the action the interface declares (the
study: into Hard), kept as measured classes of their own, or dropped.
Smoothing adds a constant to every entry of a row, either after normalising
the row (the study: 0.01 on probabilities) or to the raw counts.
"""

from __future__ import annotations

import datetime as _dt
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

from teleassist import __version__
from teleassist.model.errors import FitError
from teleassist.model.user_model import ModelMetadata, UserModel
from teleassist.model.vocabulary import ControlMapping, InterfaceSpec
from teleassist.schemas import CalibrationPrompt, CalibrationResponse

if TYPE_CHECKING:
    from teleassist.model.priors import PopulationPrior

Counting = Literal["time-weighted", "pooled", "per-blow"]
DeadbandRule = Literal["merge", "class", "drop"]
SmoothOn = Literal["probabilities", "counts"]
COUNTINGS: tuple[Counting, ...] = ("time-weighted", "pooled", "per-blow")
DEADBAND_RULES: tuple[DeadbandRule, ...] = ("merge", "class", "drop")
SMOOTH_ON: tuple[SmoothOn, ...] = ("probabilities", "counts")
PROFICIENCY_THRESHOLD = 0.22
"""The 2020 study's proficiency criterion: max L2 distance of any p(φi|a) row to the true one-hot."""


@dataclass(frozen=True)
class MappingTrial:
    """One Phase 1 prompt: a task action shown in a mode, and the interface action answered (None: no answer in time)."""

    mode: str
    action: str
    response: str | None
    block: int = 0
    rt_s: float | None = None
    t_s: float | None = None
    """When the prompt appeared, seconds on the recording's clock (None when not recorded); importers need it, fitting does not."""
    end_s: float | None = None
    """When its response window closed, on the same clock."""


@dataclass(frozen=True)
class DistortionTrial:
    """One Phase 2 prompt: the interface action asked for, and the discretiser's label of every sample in its window.

    ``labels`` may contain labels that carry no command (zero band, end of
    blow); they are ignored. ``events`` (blow ids) and ``magnitudes`` (|pressure|
    or deflection) are per sample and optional; per-blow counting needs events.
    """

    intended: str
    labels: tuple[str, ...]
    events: tuple[int, ...] = ()
    magnitudes: tuple[float, ...] = ()
    times: tuple[float, ...] = ()
    """Per-sample receive times, seconds on the recording's clock (optional, like ``t_s`` and ``end_s``)."""
    t_s: float | None = None
    end_s: float | None = None


@dataclass(frozen=True)
class FitOptions:
    counting: Counting = "time-weighted"
    deadband: DeadbandRule = "merge"
    smoothing: float = 0.01
    smooth_on: SmoothOn = "probabilities"

    def __post_init__(self) -> None:
        for value, allowed, what in (
            (self.counting, COUNTINGS, "counting"),
            (self.deadband, DEADBAND_RULES, "deadband rule"),
            (self.smooth_on, SMOOTH_ON, "smoothing target"),
        ):
            if value not in allowed:
                raise FitError(f"unknown {what} {value!r}; expected one of {', '.join(allowed)}")
        if not (self.smoothing >= 0 and np.isfinite(self.smoothing)):
            raise FitError(f"smoothing must be a finite number >= 0, not {self.smoothing!r}")


@dataclass(frozen=True)
class RowQuality:
    """What one fitted row rests on."""

    row: str
    """``x/move_p`` for p(φi | a, mode), ``Soft Puff`` for p(φm | φi)."""
    prompts: int
    answered: int
    """Prompts with a response (Phase 2: with at least one sample that counts)."""
    samples: int = 0
    """Phase 2: samples that count."""
    blows: int = 0
    """Phase 2: blows with at least one sample that counts."""
    deadband_samples: int = 0
    no_command_samples: int = 0


@dataclass(frozen=True)
class QualityReport:
    """The data-quality report of a calibration: per-row support and what to look at."""

    internal: tuple[RowQuality, ...]
    distortion: tuple[RowQuality, ...]
    warnings: tuple[str, ...] = ()

    @property
    def unanswered(self) -> int:
        """Prompts without a response, both phases."""
        return sum(r.prompts - r.answered for r in self.internal + self.distortion)

    def lines(self) -> list[str]:
        out = ["phase 1 (internal model): row, prompts, answered"]
        out += [f"  {r.row:<14} {r.prompts:>4} {r.answered:>4}" for r in self.internal]
        out.append("phase 2 (input distortion): row, prompts, answered, samples, blows, deadband samples, no-command samples")
        out += [
            f"  {r.row:<14} {r.prompts:>4} {r.answered:>4} {r.samples:>7} {r.blows:>5} {r.deadband_samples:>7} {r.no_command_samples:>7}"
            for r in self.distortion
        ]
        out += [f"warning: {w}" for w in self.warnings]
        return out


@dataclass(frozen=True)
class Proficiency:
    """The proficiency check of an internal model: L2 distance of every p(φi | a, mode) row to the true one-hot."""

    threshold: float
    distances: Mapping[tuple[str, str], float]
    worst: tuple[str, str]
    max_distance: float

    @property
    def passed(self) -> bool:
        return self.max_distance <= self.threshold

    def line(self) -> str:
        verdict = "proficient" if self.passed else "NOT proficient: repeat Phase 1"
        return f"proficiency: max L2 distance {self.max_distance:.3f} at {self.worst[0]}/{self.worst[1]} (threshold {self.threshold:g}): {verdict}"


@dataclass(frozen=True)
class FitResult:
    model: UserModel
    quality: QualityReport
    proficiency: Proficiency


def proficiency(model: UserModel, threshold: float = PROFICIENCY_THRESHOLD) -> Proficiency:
    """Max L2 distance of any row of p(φi | a, mode) to the one-hot of f(mode, a)."""
    mapping = model.mapping
    truth = np.eye(len(mapping.interface.actions))[mapping.phi_of]
    d = np.linalg.norm(model.p_ui_given_a - truth, axis=-1)
    task = mapping.task
    distances = {(mode, action): float(d[m, a]) for m, mode in enumerate(task.modes) for a, action in enumerate(task.actions)}
    m, a = np.unravel_index(int(np.argmax(d)), d.shape)
    return Proficiency(threshold, distances, (task.modes[m], task.actions[a]), float(d.max()))


def smooth(weights: np.ndarray, options: FitOptions) -> np.ndarray:
    """Rows of (pseudo-)counts made distributions with the options' additive smoothing (the study's: 0.01 on probabilities)."""
    if options.smooth_on == "probabilities":
        weights = weights / weights.sum(axis=-1, keepdims=True)
    smoothed = weights + options.smoothing
    return smoothed / smoothed.sum(axis=-1, keepdims=True)


def fit_internal_model(
    trials: Sequence[MappingTrial], mapping: ControlMapping, options: FitOptions = FitOptions()
) -> tuple[np.ndarray, tuple[RowQuality, ...]]:
    """p(φi | a, mode) as (M, A, I) from Phase 1 answers, with the per-row report."""
    counts, rows = internal_counts(trials, mapping)
    return smooth(counts, options), rows


def internal_counts(
    trials: Sequence[MappingTrial], mapping: ControlMapping, *, every_row: bool = True
) -> tuple[np.ndarray, tuple[RowQuality, ...]]:
    """Phase 1 answers counted per (mode, action) as (M, A, I), with the per-row report; ``every_row`` refuses a row without an answer."""
    task, interface = mapping.task, mapping.interface
    counts = np.zeros((len(task.modes), len(task.actions), len(interface.actions)))
    prompts = np.zeros(counts.shape[:2], dtype=int)
    for n, t in enumerate(trials):
        where = f"phase 1 prompt {n + 1} ({t.mode}/{t.action})"
        try:
            m, a = task.mode_index(t.mode), task.action_index(t.action)
            prompts[m, a] += 1
            if t.response is not None:
                counts[m, a, interface.index(t.response)] += 1
        except ValueError as exc:
            raise FitError(f"{where}: {exc}") from None
    answered = counts.sum(axis=-1)
    rows = tuple(
        RowQuality(f"{mode}/{action}", int(prompts[m, a]), int(answered[m, a]))
        for m, mode in enumerate(task.modes)
        for a, action in enumerate(task.actions)
    )
    empty = [r.row for r in rows if r.answered == 0]
    if empty and every_row:
        raise FitError(f"phase 1 has no answered prompt for {', '.join(empty)}: cannot fit p(φi|a) there; run those prompts again")
    return counts, rows


def measured_labels(interface: InterfaceSpec, options: FitOptions) -> tuple[str, ...]:
    """The columns of a fitted p(φm | φi): Φ, plus every deadband label when deadbands are kept as classes."""
    return interface.actions + (interface.deadband_labels if options.deadband == "class" else ())


def fit_distortion(
    trials: Sequence[DistortionTrial], interface: InterfaceSpec, options: FitOptions = FitOptions()
) -> tuple[np.ndarray, tuple[str, ...], tuple[RowQuality, ...]]:
    """p(φm | φi) as (I, J) from Phase 2 samples, with its measured labels and the per-row report."""
    weights, labels, rows = distortion_counts(trials, interface, options)
    return smooth(weights, options), labels, rows


def distortion_counts(
    trials: Sequence[DistortionTrial], interface: InterfaceSpec, options: FitOptions = FitOptions(), *, every_row: bool = True
) -> tuple[np.ndarray, tuple[str, ...], tuple[RowQuality, ...]]:
    """Phase 2 evidence counted per intended action as (I, J) in the options' counting, with the measured labels and the per-row report.

    The counts are per-prompt fractions summed (``time-weighted``), samples
    (``pooled``) or blows (``per-blow``); ``every_row`` refuses a row without a usable sample.
    """
    labels = measured_labels(interface, options)
    column = {label: j for j, label in enumerate(labels)}
    deadbands = set(interface.deadband_labels)
    if options.deadband == "merge":
        column.update({d: interface.index(interface.merged_action(d)) for d in deadbands})
    J = len(labels)
    weights = {label: [0.0] * J for label in interface.actions}
    stats: dict[str, Counter[str]] = {label: Counter() for label in interface.actions}
    for n, t in enumerate(trials):
        if t.intended not in stats:
            raise FitError(
                f"phase 2 prompt {n + 1}: unknown interface action {t.intended!r}; expected one of {', '.join(interface.actions)}"
            )
        s, row = stats[t.intended], weights[t.intended]
        counted = [column.get(label, -1) for label in t.labels]
        tally = Counter(counted)
        dead = sum(label in deadbands for label in t.labels)
        s["prompts"] += 1
        s["deadband"] += dead
        s["no_command"] += tally[-1] - (dead if options.deadband == "drop" else 0)
        valid = len(counted) - tally[-1]
        s["samples"] += valid
        blows = _blow_labels(t, counted, n) if (options.counting == "per-blow" or t.events) else []
        s["blows"] += len(blows)
        if options.counting == "per-blow":
            s["answered"] += bool(blows)
            for c in blows:
                row[c] += 1.0
        elif valid:
            s["answered"] += 1
            scale = 1.0 / valid if options.counting == "time-weighted" else 1.0
            for c, k in tally.items():
                if c >= 0:
                    row[c] += k * scale
    rows = tuple(
        RowQuality(label, s["prompts"], s["answered"], s["samples"], s["blows"], s["deadband"], s["no_command"])
        for label, s in stats.items()
    )
    empty = [r.row for r in rows if r.answered == 0]
    if empty and every_row:
        raise FitError(f"phase 2 has no usable sample for {', '.join(empty)}: cannot fit p(φm|φi) there; run those prompts again")
    return np.array([weights[label] for label in interface.actions]), labels, rows


def _blow_labels(t: DistortionTrial, counted: list[int], n: int) -> list[int]:
    """One column per blow of a prompt: its strongest counted sample (or its most frequent one)."""
    if len(t.events) != len(t.labels) or (t.magnitudes and len(t.magnitudes) != len(t.labels)):
        raise FitError(f"phase 2 prompt {n + 1} ({t.intended}): per-blow counting needs one blow id (and magnitude, if any) per sample")
    by_blow: dict[int, list[int]] = {}
    for k, (event, c) in enumerate(zip(t.events, counted)):
        if c >= 0:
            by_blow.setdefault(event, []).append(k)
    out = []
    for samples in by_blow.values():
        if t.magnitudes:
            out.append(counted[max(samples, key=lambda k: t.magnitudes[k])])
        else:
            tally = Counter(counted[k] for k in samples)
            out.append(min(tally, key=lambda c: (-tally[c], c)))
    return out


def fit_model(
    participant: str,
    mapping: ControlMapping,
    internal: Sequence[MappingTrial],
    distortion: Sequence[DistortionTrial],
    options: FitOptions = FitOptions(),
    *,
    source: Mapping[str, str] | None = None,
    threshold: float = PROFICIENCY_THRESHOLD,
    notes: str = "",
    prior: PopulationPrior | None = None,
) -> FitResult:
    """Fit both distributions, check proficiency and report data quality; the model's metadata records how.

    With a ``prior`` of one or more members (:mod:`teleassist.model.priors`),
    every row is the posterior mean of its Dirichlet prior and its counts, a
    row without data rests on the prior alone, and the model is marked a
    partial calibration (method ``<counting>+prior``). A prior of no members
    changes nothing.
    """
    with_prior = prior is not None and not prior.empty
    if with_prior and options.counting == "pooled":
        raise FitError("a prior needs per-blow or time-weighted counting: the samples of one blow are not independent draws")
    ui_counts, internal_rows = internal_counts(internal, mapping, every_row=not with_prior)
    um_counts, labels, distortion_rows = distortion_counts(distortion, mapping.interface, options, every_row=not with_prior)
    if with_prior:
        assert prior is not None
        if prior.mapping != mapping or prior.measured_labels != labels:
            raise FitError(
                f"the prior is for {prior.mapping.interface.name}/{prior.mapping.task.name} with measured labels {', '.join(prior.measured_labels)}, "
                f"the fit for {mapping.interface.name}/{mapping.task.name} with {', '.join(labels)}"
            )
        ui_counts = ui_counts + prior.internal.pseudo_counts
        um_counts = um_counts + prior.distortion.pseudo_counts
    ui, um = smooth(ui_counts, options), smooth(um_counts, options)
    warnings = [
        f"{r.prompts - r.answered} of {r.prompts} phase 1 prompts for {r.row} have no answer"
        for r in internal_rows
        if r.answered < r.prompts
    ]
    warnings += [
        f"{r.prompts - r.answered} of {r.prompts} phase 2 prompts for {r.row} have no usable sample"
        for r in distortion_rows
        if r.answered < r.prompts
    ]
    warnings += [f"{r.row} has no data: it rests on the prior alone" for r in internal_rows + distortion_rows if r.answered == 0]
    draft = UserModel(participant, mapping, ui, um, ModelMetadata(method=options.counting), measured_labels=labels)
    check = proficiency(draft, threshold)
    if not check.passed:
        warnings.append(check.line())
    metadata = ModelMetadata(
        method=f"{options.counting}+prior" if with_prior else options.counting,
        smoothing=options.smoothing,
        fitted_at=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        software=f"teleassist {__version__}",
        source=dict(source or {}),
        options={k: str(v) for k, v in asdict(options).items()},
        quality={
            "proficiency_max_l2": check.max_distance,
            "proficiency_threshold": threshold,
            "unanswered_prompts": float(sum(r.prompts - r.answered for r in internal_rows + distortion_rows)),
        },
        notes=notes,
        calibration="partial" if with_prior else "full",
        prompts={r.row: r.answered for r in internal_rows + distortion_rows},
        prior=prior.record() if with_prior and prior is not None else None,
    )
    model = UserModel(participant, mapping, ui, um, metadata, measured_labels=labels)
    return FitResult(model, QualityReport(internal_rows, distortion_rows, tuple(warnings)), check)


def trials_from_messages(messages: Iterable[CalibrationPrompt | CalibrationResponse]) -> tuple[list[MappingTrial], list[DistortionTrial]]:
    """Phase 1 and Phase 2 trials from the calibration stream's messages (prompts and responses, any order)."""
    prompts: dict[int, CalibrationPrompt] = {}
    responses: dict[int, list[CalibrationResponse]] = {}
    for msg in messages:
        if isinstance(msg, CalibrationPrompt):
            if msg.kind == "show":
                prompts[msg.prompt_id] = msg
        else:
            responses.setdefault(msg.prompt_id, []).append(msg)
    internal, distortion = [], []
    for pid, p in sorted(prompts.items(), key=lambda kv: (kv[1].t_ns, kv[1].seq, kv[0])):
        answers = sorted((r for r in responses.get(pid, []) if r.phase == p.phase), key=lambda r: (r.t_ns, r.seq))
        if p.phase == 1:
            first = next((r for r in answers if r.response), None)
            internal.append(MappingTrial(p.mode, p.target, first.response if first else None, p.block, first.rt_s if first else None))
        else:
            distortion.append(DistortionTrial(p.target, tuple(r.response for r in answers), tuple(r.event_id for r in answers)))
    return internal, distortion
