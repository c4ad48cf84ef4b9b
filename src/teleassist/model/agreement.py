"""How often decisions under one model are those under another, over a set of measured actions.

A known-goal decision depends only on (policy, mode, a*, φm) and the model,
so a replay of any number of logged measured actions is a histogram of
those cells (:class:`EventCounts`), and the agreement of K candidate models
with a reference model is the histogram's weight of the cells where both
give the same outcome and the same output, one table lookup per cell
(:func:`decision_agreement`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from teleassist.model.assistance import DEFAULT_EPSILON, AssistancePolicy, DecisionTable
from teleassist.model.inference import InferenceTables


@dataclass(frozen=True, eq=False)
class EventCounts:
    """Measured actions per policy as counts over (mode, a*, φm) cells: ``counts[policy]`` is (M, A, J)."""

    counts: Mapping[str, np.ndarray]

    @classmethod
    def from_events(
        cls,
        policy: np.ndarray,
        mode: np.ndarray,
        action: np.ndarray,
        measured: np.ndarray,
        names: tuple[str, ...],
        shape: tuple[int, int, int],
    ) -> EventCounts:
        """Histogram of events given as index arrays (``policy`` indexes ``names``)."""
        out = {}
        for p, name in enumerate(names):
            here = policy == p
            flat = np.ravel_multi_index((mode[here], action[here], measured[here]), shape)
            out[name] = np.bincount(flat, minlength=int(np.prod(shape))).reshape(shape)
        return cls(out)

    @property
    def total(self) -> int:
        return int(sum(c.sum() for c in self.counts.values()))


def decision_agreement(
    candidates: InferenceTables,
    reference: InferenceTables,
    events: EventCounts,
    policies: Mapping[str, AssistancePolicy],
    *,
    epsilon: float = DEFAULT_EPSILON,
) -> np.ndarray:
    """(K,) fraction of ``events`` whose decision (outcome and output) under candidate k equals the one under ``reference``."""
    K, M, A, J = candidates.shape
    if reference.shape[1:] != (M, A, J) or reference.shape[0] != 1:
        raise ValueError(f"reference tables of shape {reference.shape} do not fit candidates of shape {candidates.shape}")
    agree = np.zeros(K)
    for name, counts in events.counts.items():
        ours = DecisionTable(candidates, policies[name], epsilon=epsilon)
        ref = DecisionTable(reference, policies[name], epsilon=epsilon)
        same = (ours.outcome[:, :, :A] == ref.outcome[:, :, :A]) & (ours.output[:, :, :A] == ref.output[:, :, :A])
        agree += (same * counts[None]).reshape(K, -1).sum(axis=1)
    total = events.total
    return agree / total if total else np.ones(K)
