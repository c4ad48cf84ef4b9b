"""Population priors for a personal model: empirical Bayes from the models of other participants of the same interface.

Every row of p(φm | φi) and of p(φi | a, mode) gets a Dirichlet prior
Dir(α·m): the mean m is the average of that row over the pool's models, and
the strength α (in pseudo-prompts) is estimated from how much the pool's
rows differ. A new participant's few calibration prompts then give the
posterior mean (α·m + counts) / (α + n) for every row, which the fit's own
additive smoothing turns into the model exactly as it does for a plain fit
(:func:`~teleassist.model.fitting.smooth`), so a prior of zero members is the
study's smoothing, bit for bit.

**The strength estimator: pooled moment matching, one α per table.** Under
Dir(α·m) every entry has variance m(1 - m)/(α + 1). With the pool's sample
mean m and unbiased sample variance s² of each entry over the N members,

    α + 1 = Σ m(1 - m) / Σ s²

summed over every entry of every row of the table. Why this estimator:

- With 2 or 3 members a per-row estimate rests on (N - 1)(J - 1) = 3 degrees
  of freedom and swings by orders of magnitude (two nearly equal rows give
  α → ∞). Sharing one α across the table's rows is full shrinkage of the
  per-row strengths to a common one; the pooled sums rest on R(N - 1)(J - 1)
  degrees of freedom (12 for p(φm | φi) with two members) and stay finite
  unless every row of every member is identical.
- Minka's fixed-point maximum likelihood needs log p of every entry, which
  for fitted models is dominated by the smoothing floor (0.0096 for the
  study's 0.01) rather than by the spread that α is about; moments weigh
  the large entries, where the participants actually differ.
- Each member's rows are themselves estimates from n prompts, whose noise
  adds about m(1 - m)/n to s², so the estimate is biased towards a weaker
  prior (the safe direction), and it cannot resolve an α beyond about n.
  The strength is therefore bounded to [:data:`MIN_STRENGTH`, n] with n the
  members' fewest prompts per row (from their metadata, else the 2020
  protocol's: :data:`PROTOCOL_PROMPTS`): a prior never counts for more than
  one member's own calibration.
- One member gives no spread at all: its prior gets :data:`MIN_STRENGTH`,
  the weakest one; zero members give α = 0, which is no prior.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from teleassist.model.errors import ModelError
from teleassist.model.user_model import PriorRecord, UserModel
from teleassist.model.vocabulary import ControlMapping

ESTIMATOR = "pooled moment matching, one strength per table, bounded to [1, the members' fewest prompts per row]"
MIN_STRENGTH = 1.0
"""The weakest prior a non-empty pool gives: one pseudo-prompt."""
PROTOCOL_PROMPTS = {"distortion": 15, "internal": 6}
"""Prompts per row of the 2020 protocol (phase 2: 15 per command; phase 1: 6 blocks of every action), for members that do not record their own."""


@dataclass(frozen=True)
class PoolMember:
    """One model of the pool, with where it came from."""

    ref: str
    """Store id, file path or lake session of the model."""
    digest: str
    """sha256 of the model file it was read from."""
    model: UserModel


@dataclass(frozen=True, eq=False)
class TablePrior:
    """Dir(α·m) for every row of one table: ``mean`` (..., J) and the shared strength α."""

    mean: np.ndarray
    strength: float
    estimate: float
    """The moment estimate before the bounds (nan with fewer than 2 members, inf when the pool shows no spread)."""
    bound: float
    """The upper bound applied (the members' fewest prompts per row)."""

    @property
    def pseudo_counts(self) -> np.ndarray:
        """α·m: what the prior adds to a row's counts."""
        return self.strength * self.mean


@dataclass(frozen=True, eq=False)
class PopulationPrior:
    """Priors for both tables of a model of one interface and task, from ``members``."""

    mapping: ControlMapping
    measured_labels: tuple[str, ...]
    distortion: TablePrior
    """On p(φm | φi), (I, J)."""
    internal: TablePrior
    """On p(φi | a, mode), (M, A, I)."""
    members: tuple[PoolMember, ...]
    source: str = ""
    """``store:DIR``, ``folder:DIR`` or ``lake:DIR``."""

    @property
    def empty(self) -> bool:
        """No members: the prior adds nothing and a fit with it is the plain fit."""
        return not self.members

    def record(self) -> PriorRecord:
        """The prior as stored in the metadata of a model fitted with it."""
        labels, task = self.mapping.interface.actions, self.mapping.task
        return PriorRecord(
            source=self.source,
            members={m.ref: m.digest for m in self.members},
            estimator=ESTIMATOR,
            strength_um=self.distortion.strength,
            strength_ui=self.internal.strength,
            p_um_given_ui={
                intended: dict(zip(self.measured_labels, self.distortion.mean[i].tolist())) for i, intended in enumerate(labels)
            },
            p_ui_given_a={
                mode: {action: dict(zip(labels, self.internal.mean[m, a].tolist())) for a, action in enumerate(task.actions)}
                for m, mode in enumerate(task.modes)
            },
        )

    def line(self) -> str:
        """One line for a console: members and strengths."""
        if self.empty:
            return "prior: none (no pool members): the study's smoothing alone"
        return (
            f"prior: {len(self.members)} model(s) from {self.source or 'a pool'} ({', '.join(m.ref for m in self.members)}); "
            f"strength α {self.distortion.strength:.3g} on p(φm|φi), {self.internal.strength:.3g} on p(φi|a)"
        )


def moment_strength(rows: np.ndarray) -> float:
    """α of Dir(α·m) from N members' rows (N, ..., J) by pooled moment matching; nan for N < 2, inf when the rows do not differ."""
    rows = np.asarray(rows, dtype=np.float64)
    if rows.shape[0] < 2:
        return math.nan
    mean = rows.mean(axis=0)
    spread = float(rows.var(axis=0, ddof=1).sum())
    scale = float((mean * (1.0 - mean)).sum())
    if spread <= 0.0:
        return math.inf
    return max(0.0, scale / spread - 1.0)


def table_prior(rows: np.ndarray, bound: float) -> TablePrior:
    """The prior of one table from its members' rows (N, ..., J): mean, moment strength, bounds."""
    rows = np.asarray(rows, dtype=np.float64)
    n = rows.shape[0]
    if n == 0:
        return TablePrior(np.full(rows.shape[1:], 1.0 / rows.shape[-1]), 0.0, math.nan, bound)
    estimate = moment_strength(rows)
    strength = MIN_STRENGTH if math.isnan(estimate) else min(max(estimate, MIN_STRENGTH), max(bound, MIN_STRENGTH))
    mean = rows.mean(axis=0)
    return TablePrior(mean / mean.sum(axis=-1, keepdims=True), float(strength), estimate, bound)


def _fewest_prompts(members: Sequence[PoolMember], rows: Sequence[str], table: str) -> float:
    """The fewest answered prompts behind any row of ``table`` over the members (the protocol's count where a member records none)."""
    fewest = math.inf
    for member in members:
        recorded = member.model.metadata.prompts
        counts = [recorded[r] for r in rows if r in recorded]
        fewest = min(fewest, min(counts) if len(counts) == len(rows) else PROTOCOL_PROMPTS[table])
    return float(fewest)


def estimate_prior(
    members: Sequence[PoolMember], mapping: ControlMapping, measured_labels: tuple[str, ...] = (), *, source: str = ""
) -> PopulationPrior:
    """The population prior of ``members`` for models of ``mapping`` with ``measured_labels`` (default Φ).

    Every member must share the interface, the task and the measured labels:
    a prior from another interface would be a different person's body
    through another device.
    """
    measured = tuple(measured_labels) or mapping.interface.actions
    for m in members:
        model = m.model
        if (model.interface, model.task) != (mapping.interface.name, mapping.task.name):
            raise ModelError(
                f"prior pool member {m.ref} is a {model.interface}/{model.task} model, not {mapping.interface.name}/{mapping.task.name}"
            )
        if model.measured_labels != measured:
            raise ModelError(
                f"prior pool member {m.ref} has measured labels {', '.join(model.measured_labels)}, the fit {', '.join(measured)} "
                "(fit with the deadband rule of the pool)"
            )
    task = mapping.task
    um_rows = list(mapping.interface.actions)
    ui_rows = [f"{mode}/{action}" for mode in task.modes for action in task.actions]
    um = np.stack([m.model.p_um_given_ui for m in members]) if members else np.zeros((0, len(mapping.interface.actions), len(measured)))
    ui = (
        np.stack([m.model.p_ui_given_a for m in members])
        if members
        else np.zeros((0, len(task.modes), len(task.actions), len(mapping.interface.actions)))
    )
    return PopulationPrior(
        mapping,
        measured,
        table_prior(um, _fewest_prompts(members, um_rows, "distortion")),
        table_prior(ui, _fewest_prompts(members, ui_rows, "internal")),
        tuple(members),
        source,
    )
