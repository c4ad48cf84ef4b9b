"""How well each method recovers the prompted command from a blow's raw signal, without any goal.

Every method is causal: at each sample of a blow it gives its answer from
the samples so far (or none). A blow's answer is the one at its last
sample; ``sample_accuracy`` is the share of samples whose answer was right
(what assistance acting live would see), averaged over blows.

Methods, for each participant:

* ``discretiser``: the discretiser's command held longest in the blow so
  far (time-weighted majority: a sample's command lasts until the next
  sample; ties go to the more frequent label, then to Φ order), which is
  what the 2020 study counted; what no assistance acts on.
* ``distortion_posterior``: p(φi | φm) ∝ p(φm | φi) with a flat prior, from
  the participant's fitted model, applied to that label (argmax φi).
* ``logistic_pooled``, ``gru_pooled``: trained on the other participants
  (leave one participant out).
* ``gru_pooled_finetuned_k``: ``gru_pooled`` fine-tuned on the participant's
  first k labelled blows in time (what a short calibration gives), with the
  pooled blows rehearsed alongside (see :func:`~teleassist.model.intent.training.train`),
  tested on the rest.
* ``logistic_personal_cv``, ``gru_personal_cv``: cross-validation over the
  participant's own prompts (each fold's blows predicted by a model that
  saw none of that fold's prompts).

``blows`` is how many of the participant's own blows the method trained on
(0 for pooled; the mean over folds for cross-validation).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from teleassist.model.intent.blows import Blow, BlowCounts, count
from teleassist.model.intent.model import IntentModel
from teleassist.model.intent.training import GruHyper, LogisticHyper, train
from teleassist.plugins import sample_time

NONE = -1
"""A method's "no answer" (no command measured yet)."""

DEFAULT_KS = (1, 2, 3, 5, 8)
DEFAULT_FOLDS = 5


@dataclass(frozen=True)
class Score:
    """One (participant, method) row of the evaluation."""

    participant: str
    method: str
    blows: int
    accuracy: float
    accuracy_hard: float
    accuracy_soft: float
    macro_f1: float
    test_blows: int
    sample_accuracy: float


@dataclass
class Evaluation:
    labels: tuple[str, ...]
    scores: list[Score] = field(default_factory=list)
    confusion: dict[str, np.ndarray] = field(default_factory=dict)
    """Per method, summed over participants: rows = prompted φi, columns = answer (last column: none)."""
    counts: list[BlowCounts] = field(default_factory=list)

    def mean_accuracy(self) -> dict[str, float]:
        """Per method (in first-seen order), the accuracy averaged over participants."""
        out: dict[str, list[float]] = {}
        for s in self.scores:
            out.setdefault(s.method, []).append(s.accuracy)
        return {m: float(np.mean(v)) for m, v in out.items()}


Answers = np.ndarray
"""Per sample of one blow: the index of the method's answer in Φ, or :data:`NONE`."""


def discretiser_answers(blow: Blow, labels: Sequence[str]) -> Answers:
    """The time-weighted majority of the discretiser's commands so far, at every sample."""
    index = {c: i for i, c in enumerate(labels)}
    held = np.zeros(len(labels))
    seen = np.zeros(len(labels))
    out = np.full(len(blow), NONE)
    times = [sample_time(s) for s in blow.samples]
    last: int | None = None
    for t, acts in enumerate(blow.actions):
        if last is not None and t > 0:
            held[last] += (times[t] - times[t - 1]) * 1e-9
        last = None
        for a in acts:
            if a.action in index:
                last = index[a.action]
        if last is not None:
            seen[last] += 1
        if seen.any():
            key = held + 1e-12 * seen  # time first, then count
            out[t] = int(np.argmax(np.where(seen > 0, key, -1.0)))
    return out


def distortion_answers(blow: Blow, labels: Sequence[str], p_um_given_ui: np.ndarray) -> Answers:
    """argmax φi of p(φm | φi) (flat prior) for the discretiser's answer φm so far, at every sample."""
    measured = discretiser_answers(blow, labels)
    best = np.argmax(p_um_given_ui[:, : len(labels)], axis=0)  # φm -> argmax φi (ties: first in Φ)
    return np.where(measured == NONE, NONE, best[np.maximum(measured, 0)])


def model_answers(model: IntentModel, blow: Blow) -> Answers:
    """The tracker's argmax after each sample (the live path)."""
    return np.argmax(model.posteriors(blow.samples), axis=1)


def score(
    participant: str, method: str, trained_on: int, blows: Sequence[Blow], answers: Sequence[Answers], labels: Sequence[str]
) -> Score:
    truth = np.array([labels.index(b.label) for b in blows])  # type: ignore[arg-type]
    final = np.array([a[-1] for a in answers])
    hard = np.array([b.label.startswith("Hard") for b in blows])  # type: ignore[union-attr]
    soft = np.array([b.label.startswith("Soft") for b in blows])  # type: ignore[union-attr]
    right = final == truth

    def share(mask: np.ndarray) -> float:
        return float(right[mask].mean()) if mask.any() else math.nan

    return Score(
        participant=participant,
        method=method,
        blows=trained_on,
        accuracy=share(np.ones(len(blows), dtype=bool)),
        accuracy_hard=share(hard),
        accuracy_soft=share(soft),
        macro_f1=macro_f1(truth, final, len(labels)),
        test_blows=len(blows),
        sample_accuracy=float(np.mean([np.mean(a == c) for a, c in zip(answers, truth)])),
    )


def macro_f1(truth: np.ndarray, predicted: np.ndarray, n_classes: int) -> float:
    """Mean F1 over the classes that occur as truth or answer ("no answer" counts as wrong for every class)."""
    f1 = []
    for c in range(n_classes):
        tp = int(np.sum((predicted == c) & (truth == c)))
        fp = int(np.sum((predicted == c) & (truth != c)))
        fn = int(np.sum((predicted != c) & (truth == c)))
        if tp + fp + fn:
            f1.append(2 * tp / (2 * tp + fp + fn))
    return float(np.mean(f1)) if f1 else math.nan


def confusion(blows: Sequence[Blow], answers: Sequence[Answers], labels: Sequence[str]) -> np.ndarray:
    m = np.zeros((len(labels), len(labels) + 1), dtype=int)
    for b, a in zip(blows, answers):
        m[labels.index(b.label), a[-1] if a[-1] != NONE else len(labels)] += 1  # type: ignore[arg-type]
    return m


def prompt_folds(blows: Sequence[Blow], folds: int, rng: np.random.Generator) -> list[set[int]]:
    """The participant's prompts shuffled and split into ``folds`` groups (fewer when there are fewer prompts)."""
    prompts = np.array(sorted({b.prompt for b in blows if b.prompt is not None}))
    rng.shuffle(prompts)
    return [set(map(int, part)) for part in np.array_split(prompts, min(folds, len(prompts))) if len(part)]


def evaluate(
    data: Mapping[str, Sequence[Blow]],
    labels: Sequence[str],
    *,
    distortion: Mapping[str, np.ndarray] | None = None,
    seed: int = 0,
    ks: Sequence[int] = DEFAULT_KS,
    folds: int = DEFAULT_FOLDS,
    kinds: Sequence[str] = ("logistic", "gru"),
    gru: GruHyper | None = None,
    logistic: LogisticHyper | None = None,
    progress: Callable[[str], None] | None = None,
) -> Evaluation:
    """Leave-one-participant-out and per-participant cross-validation by prompt over labelled blows.

    ``data`` maps participant -> blows (unlabelled ones are ignored);
    ``distortion`` maps participant -> p(φm | φi) rows over Φ (participants
    without one get no ``distortion_posterior`` row). Needs at least two
    participants for the pooled methods.
    """
    say = progress or (lambda _: None)
    labels = tuple(labels)
    result = Evaluation(labels)
    blows = {p: [b for b in bs if b.label is not None] for p, bs in data.items()}
    result.counts = [count(p, bs) for p, bs in data.items()]
    rng = np.random.default_rng(seed)

    def add(participant: str, method: str, trained_on: int, test: Sequence[Blow], answers: Sequence[Answers]) -> None:
        result.scores.append(score(participant, method, trained_on, test, answers, labels))
        m = confusion(test, answers, labels)
        result.confusion[method] = result.confusion.get(method, 0) + m

    def fit(kind: str, train_blows: Sequence[Blow], **kw: object) -> IntentModel:
        return train(kind, train_blows, seed=seed, gru=gru, logistic=logistic, **kw)  # type: ignore[arg-type]

    for held, test in blows.items():
        if not test:
            continue
        add(held, "discretiser", 0, test, [discretiser_answers(b, labels) for b in test])
        if distortion and held in distortion:
            add(held, "distortion_posterior", 0, test, [distortion_answers(b, labels, distortion[held]) for b in test])
        others = [b for p, bs in blows.items() if p != held for b in bs]
        if others:
            for kind in kinds:
                say(f"{held}: {kind}_pooled on {len(others)} blows of the other participants")
                pooled = fit(kind, others, mode="pooled")
                add(held, f"{kind}_pooled", 0, test, [model_answers(pooled, b) for b in test])
                if kind != "gru":
                    continue
                for k in ks:
                    if k >= len(test):
                        continue
                    say(f"{held}: gru_pooled_finetuned_{k}")
                    tuned = fit(kind, test[:k], mode="finetune", base=pooled, rehearsal=others)
                    rest = test[k:]
                    add(held, f"gru_pooled_finetuned_{k}", k, rest, [model_answers(tuned, b) for b in rest])
        groups = prompt_folds(test, folds, rng)
        if len(groups) < 2:
            continue
        for kind in kinds:
            answers: dict[int, Answers] = {}
            sizes = []
            for n, group in enumerate(groups):
                train_part = [b for b in test if b.prompt not in group]
                held_out = [(i, b) for i, b in enumerate(test) if b.prompt in group]
                if not train_part or not held_out:
                    continue
                say(f"{held}: {kind}_personal_cv fold {n + 1}/{len(groups)}")
                model = fit(kind, train_part, mode="personal")
                sizes.append(len(train_part))
                for i, b in held_out:
                    answers[i] = model_answers(model, b)
            order = sorted(answers)
            add(held, f"{kind}_personal_cv", round(float(np.mean(sizes))), [test[i] for i in order], [answers[i] for i in order])
    return result
