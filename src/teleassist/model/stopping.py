"""The stopping rule of a short calibration: how much one more prompt would still move the model.

After each phase 2 prompt the study console asks :func:`stopping_check`. For
every command it gives the *expected* L1 change of that command's row of
p(φm | φi) if the command were prompted once more: with the row's current
posterior p (prior pseudo-counts, counts so far and the fit's smoothing),
one more prompt lands in class j with probability p_j and moves the row to
p⁺ʲ, so the expected change is Σ_j p_j · |p⁺ʲ - p|₁ (about
2 (1 - Σ p²) / (α + n + 1) for a row with α pseudo-prompts and n prompts).
The expected change falls like 1/(α + n) whatever the next blow happens to
be, so it is a rule the experimenter can plan with, unlike the change the
last blow actually made, which is small by luck whenever a blow lands in
the row's largest class (:func:`row_change` gives that one too, for the
console).

The rule: stop when every command's expected change is below the
threshold; until then, prompt the command whose row would move most.
:data:`DEFAULT_STOP_THRESHOLD` is the threshold the calibration evaluation
supports (``teleassist evaluate calibration`` reports the expected change at
each calibration length next to the decision agreement).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from teleassist.model.fitting import DistortionTrial, FitOptions, distortion_counts, smooth
from teleassist.model.priors import PopulationPrior
from teleassist.model.vocabulary import InterfaceSpec

DEFAULT_STOP_THRESHOLD = 0.1
"""Expected L1 change of a row below which one more prompt of that command is not worth it (see the module docstring)."""
STUDY_OPTIONS = FitOptions()


@dataclass(frozen=True)
class StopCheck:
    """The stopping rule's verdict after the prompts so far."""

    expected: dict[str, float]
    """Command -> expected L1 change of its row from one more prompt (inf: the row has no data and no prior yet)."""
    prompts: dict[str, int]
    """Command -> prompts with a usable sample so far."""
    threshold: float

    @property
    def stop(self) -> bool:
        return all(v < self.threshold for v in self.expected.values())

    @property
    def next_command(self) -> str:
        """The command whose row one more prompt would move most."""
        return max(self.expected, key=lambda k: self.expected[k])

    def line(self) -> str:
        changes = ", ".join(f"{k} {v:.3f} ({self.prompts[k]})" for k, v in self.expected.items())
        verdict = "stop" if self.stop else f"go on: prompt {self.next_command}"
        return f"expected change of one more prompt (prompts so far): {changes}; threshold {self.threshold:g}: {verdict}"


def expected_changes(counts: np.ndarray, options: FitOptions, pseudo_counts: np.ndarray | None = None) -> np.ndarray:
    """Per row of ``counts`` (..., J): Σ_j p_j |p⁺ʲ - p|₁ for one more one-class prompt; inf for a row with nothing in it."""
    base = np.asarray(counts, dtype=np.float64) + (0.0 if pseudo_counts is None else pseudo_counts)
    total = base.sum(axis=-1)
    safe = np.where(total[..., None] > 0, base, 1.0)
    current = smooth(safe, options)
    J = base.shape[-1]
    after = smooth(safe[..., None, :] + np.eye(J), options)  # (..., j, J): the row after one more prompt landing in j
    moved = np.abs(after - current[..., None, :]).sum(axis=-1)
    return np.where(total > 0, (current * moved).sum(axis=-1), math.inf)


def stopping_check(
    trials: Sequence[DistortionTrial],
    interface: InterfaceSpec,
    options: FitOptions = STUDY_OPTIONS,
    prior: PopulationPrior | None = None,
    threshold: float = DEFAULT_STOP_THRESHOLD,
) -> StopCheck:
    """The rule after the phase 2 prompts ``trials`` so far (any commands not prompted yet count as rows without data)."""
    counts, _, rows = distortion_counts(trials, interface, options, every_row=False)
    pseudo = None if prior is None or prior.empty else prior.distortion.pseudo_counts
    expected = expected_changes(counts, options, pseudo)
    return StopCheck(
        {label: float(e) for label, e in zip(interface.actions, expected)},
        {r.row: r.answered for r in rows},
        threshold,
    )


def row_change(before: np.ndarray, after: np.ndarray) -> np.ndarray:
    """The L1 change of every row between two versions of a table (..., J)."""
    return np.abs(np.asarray(after, dtype=np.float64) - np.asarray(before, dtype=np.float64)).sum(axis=-1)
