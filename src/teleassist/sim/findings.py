"""The paper's finding (§VI, Fig. 5), checked on a run's paired comparisons with a family-wise error bound.

The claim: with an accurate internal model (noise in p(φi|a) <= 0.3),
corrective needs fewer total steps than filter, and filter no more than none,
in every cell — strictly fewer once the input distortion is >= 0.3, a tie
within sampling error being acceptable below that — and the gaps between the
conditions shrink as the internal-model noise grows.

Each part is a one-sided z test on the paired differences of
:func:`~teleassist.sim.summary.compare`:

- "A < B": the mean difference A − B is below −z* standard errors;
- "A <= B": A − B is not above +z* standard errors;
- "gap shrinks": the steps a condition saves over none at the lowest
  internal-model noise exceed those at the highest by more than z* standard
  errors, and no step up in noise widens the gap by more than z* of them.

z* is Bonferroni's bound for all the tests of the check together at a
family-wise α (default 0.001), so a run that passes is not a lucky seed.
Standard errors of gaps from different noise cells add in quadrature (the
cells are independent).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import polars as pl

from teleassist.model.assistance import PAPER_CONDITIONS

ACCURATE = 0.3
"""Internal-model noise up to which the claim is made."""
STRICT_FROM = 0.3
"""Input distortion from which filter must be strictly better than none."""
_TOL = 1e-9


@dataclass(frozen=True)
class Check:
    """One test of the claim."""

    claim: str
    noise_ui_a: float | None
    noise_um_ui: float
    statistic: float
    """The test's z value (its sign is the claim's: negative supports "<")."""
    holds: bool

    def line(self) -> str:
        where = f"η_ui={self.noise_ui_a:g}, " if self.noise_ui_a is not None else ""
        return f"{'ok  ' if self.holds else 'FAIL'} {self.claim:<34} {where}η_um={self.noise_um_ui:g}  z={self.statistic:+.1f}"


@dataclass(frozen=True)
class Finding:
    checks: tuple[Check, ...]
    tests: int
    """One-sided tests behind the checks (a "never widens" check is the worst of several); Bonferroni divides α by it."""
    z_critical: float
    alpha: float

    @property
    def holds(self) -> bool:
        return bool(self.checks) and all(c.holds for c in self.checks)

    def summary(self) -> str:
        failed = sum(not c.holds for c in self.checks)
        verdict = "holds" if self.holds else f"does not hold ({failed} of {len(self.checks)} checks fail)"
        return f"paper finding {verdict}: {len(self.checks)} checks of {self.tests} one-sided paired tests, Bonferroni z* = {self.z_critical:.2f} (family-wise α = {self.alpha:g})"


def _row(comparisons: pl.DataFrame, ui: float, um: float, baseline: str, condition: str) -> dict:
    rows = comparisons.filter(
        (pl.col("noise_ui_a") == ui) & (pl.col("noise_um_ui") == um) & (pl.col("baseline") == baseline) & (pl.col("condition") == condition)
    ).to_dicts()
    if not rows:
        raise ValueError(f"no comparison {condition} vs {baseline} at noise ({ui:g}, {um:g})")
    return rows[0]


def _z(mean: float, sem: float | None) -> float:
    if sem is None or not math.isfinite(sem) or sem == 0.0:
        return 0.0 if mean == 0.0 else math.copysign(math.inf, mean)
    return mean / sem


def paper_finding(comparisons: pl.DataFrame, *, alpha: float = 0.001) -> Finding | None:
    """The claim tested on ``comparisons``; None when the run lacks one of none, filter and corrective."""
    from scipy.special import ndtri

    conditions = set(comparisons["baseline"].to_list()) | set(comparisons["condition"].to_list())
    if not set(PAPER_CONDITIONS) <= conditions:
        return None

    def diff(ui: float, um: float, a: str, b: str) -> tuple[float, float]:
        """Mean and SEM of b − a (pairs are stored baseline first in grid order, so flip when needed)."""
        try:
            r = _row(comparisons, ui, um, a, b)
            return r["mean_difference"], r["sem_difference"]
        except ValueError:
            r = _row(comparisons, ui, um, b, a)
            return -r["mean_difference"], r["sem_difference"]

    ui_levels = sorted(set(comparisons["noise_ui_a"].to_list()))
    um_levels = sorted(set(comparisons["noise_um_ui"].to_list()))
    accurate = [u for u in ui_levels if u <= ACCURATE + _TOL]
    tests: list[tuple[str, float | None, float, float, str]] = []  # (claim, ui, um, z, kind)
    count = 0  # tests behind the checks, for Bonferroni: a "never widens" check is the worst of several
    for ui in accurate:
        for um in um_levels:
            m, s = diff(ui, um, "filter", "corrective")
            tests.append(("corrective < filter", ui, um, _z(m, s), "<"))
            strict = um >= STRICT_FROM - _TOL
            m, s = diff(ui, um, "none", "filter")
            tests.append(("filter < none" if strict else "filter <= none", ui, um, _z(m, s), "<" if strict else "<="))
            count += 2
    if len(ui_levels) > 1:
        for um in um_levels:
            for condition in ("corrective", "filter"):
                if condition == "filter" and um < STRICT_FROM - _TOL:
                    continue  # filter ≈ none there: no gap to shrink
                gaps = [diff(ui, um, condition, "none") for ui in ui_levels]  # steps saved over none
                (g0, s0), (g1, s1) = gaps[0], gaps[-1]
                tests.append((f"{condition} gap shrinks", None, um, _z(g0 - g1, math.hypot(s0, s1)), "shrink"))
                widening = [_z(gb - ga, math.hypot(sa, sb)) for (ga, sa), (gb, sb) in itertools.pairwise(gaps)]
                tests.append((f"{condition} gap never widens", None, um, max(widening), "no-widen"))
                count += 1 + len(widening)
    z_critical = float(-ndtri(alpha / max(1, count)))
    holds = {
        "<": lambda z: z < -z_critical,
        "<=": lambda z: z < z_critical,
        "shrink": lambda z: z > z_critical,
        "no-widen": lambda z: z < z_critical,
    }
    return Finding(tuple(Check(claim, ui, um, z, holds[kind](z)) for claim, ui, um, z, kind in tests), count, z_critical, alpha)
