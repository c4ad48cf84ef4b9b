"""Statistics of the study: Kruskal-Wallis with Conover-Holm post-hoc on pooled trials, and the repeated-measures option.

The paper (as the 2020 study's analysis did) pools the trials of all
participants per condition and runs a Kruskal-Wallis test followed by
Conover's pairwise test with Holm's correction (``scikit_posthocs.posthoc_conover``).
Pooling treats the trials of one participant as independent, which they are
not; the repeated-measures option first aggregates each participant's trials
per condition (mean, or the success rate) and runs Friedman's test with the
Conover post-hoc for a blocked design (``posthoc_conover_friedman``, Holm),
on the participants who have a value in every condition. With two conditions
(the interventions, which only assisted conditions have) the repeated-measures
test is Wilcoxon's signed-rank test.

Significance marks: ``*`` p < .05, ``**`` p < .01, ``***`` p < .001.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import polars as pl

from teleassist.analysis.metrics import CONDITIONS

P_ADJUST = "holm"

POOLED = "kruskal-conover"
REPEATED = "friedman-conover"
PAIRED = "wilcoxon"


def stars(p: float | None) -> str:
    """``***`` p < .001, ``**`` p < .01, ``*`` p < .05, else ``""`` (also for a missing p)."""
    if p is None or not math.isfinite(p):
        return ""
    return "***" if p < 0.001 else "**" if p < 0.01 else "*" if p < 0.05 else ""


@dataclass(frozen=True)
class TestResult:
    """One omnibus test and its pairwise comparisons."""

    __test__ = False  # not a pytest test class

    metric: str
    test: str
    """kruskal-conover (trials pooled), friedman-conover or wilcoxon (per participant)."""
    unit: str
    """What one observation is: ``trials`` or ``participants``."""
    groups: tuple[str, ...]
    n: dict[str, int]
    statistic: float
    p: float
    pairwise: dict[tuple[str, str], float] = field(default_factory=dict)
    """Holm-adjusted p of each pair of groups, keyed in group order."""
    subset: str = "all trials"
    note: str = ""
    """Why a test could not be run, or what was dropped."""

    def pair(self, a: str, b: str) -> float | None:
        return self.pairwise.get((a, b), self.pairwise.get((b, a)))


def _nan(metric: str, test: str, unit: str, groups: tuple[str, ...], n: dict[str, int], subset: str, note: str) -> TestResult:
    return TestResult(metric, test, unit, groups, n, math.nan, math.nan, {}, subset, note)


def kruskal_conover(
    values: Mapping[str, Sequence[float]], *, metric: str = "", subset: str = "all trials", p_adjust: str = P_ADJUST
) -> TestResult:
    """Kruskal-Wallis over the groups of ``values`` (group -> observations), then Conover's pairwise test with ``p_adjust``."""
    import pandas as pd
    import scikit_posthocs as sp
    from scipy import stats

    groups = tuple(g for g, v in values.items() if len(v))
    n = {g: len(values[g]) for g in values}
    if len(groups) < 2:
        return _nan(metric, POOLED, "trials", groups, n, subset, "fewer than two groups have observations")
    data = [np.asarray(values[g], dtype=float) for g in groups]
    if np.unique(np.concatenate(data)).size == 1:
        return _nan(metric, POOLED, "trials", groups, n, subset, "every observation is identical")
    h, p = stats.kruskal(*data)
    frame = pd.DataFrame({"value": np.concatenate(data), "group": np.repeat(groups, [len(d) for d in data])})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        matrix = sp.posthoc_conover(frame, val_col="value", group_col="group", p_adjust=p_adjust, sort=False)
    pairwise = {(a, b): float(matrix.loc[a, b]) for a, b in itertools.combinations(groups, 2)}
    return TestResult(metric, POOLED, "trials", groups, n, float(h), float(p), pairwise, subset)


def friedman_conover(table: pl.DataFrame, *, metric: str = "", subset: str = "all trials", p_adjust: str = P_ADJUST) -> TestResult:
    """Friedman over participants (blocks) × conditions, then Conover's blocked pairwise test; two conditions: Wilcoxon signed-rank.

    ``table`` has columns ``participant``, ``condition`` and ``value`` (one
    aggregated value per participant and condition). Participants without a
    value in every condition are dropped (the note says how many).
    """
    import pandas as pd
    import scikit_posthocs as sp
    from scipy import stats

    table = table.drop_nulls("value")
    groups = tuple(c for c in (*CONDITIONS, *sorted(set(table["condition"]) - set(CONDITIONS))) if c in set(table["condition"]))
    wide = table.pivot(on="condition", index="participant", values="value", aggregate_function="first")
    complete = wide.drop_nulls([g for g in groups if g in wide.columns])
    dropped = wide.height - complete.height
    note = f"{dropped} participant(s) without a value in every condition dropped" if dropped else ""
    n = {g: complete.height for g in groups}
    test = PAIRED if len(groups) == 2 else REPEATED
    if len(groups) < 2:
        return _nan(metric, test, "participants", groups, n, subset, "fewer than two conditions have values")
    if complete.height < 2:
        return _nan(
            metric,
            test,
            "participants",
            groups,
            n,
            subset,
            (note + "; " if note else "") + "fewer than two participants with every condition",
        )
    data = complete.select(groups).to_numpy().astype(float)
    if np.unique(data).size == 1:
        return _nan(metric, test, "participants", groups, n, subset, "every value is identical")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        warnings.simplefilter("ignore", UserWarning)
        if len(groups) == 2:
            diff = data[:, 0] - data[:, 1]
            if not np.any(diff):
                return _nan(metric, test, "participants", groups, n, subset, "the two conditions are identical for every participant")
            w, p = stats.wilcoxon(data[:, 0], data[:, 1])
            return TestResult(metric, test, "participants", groups, n, float(w), float(p), {(groups[0], groups[1]): float(p)}, subset, note)
        chi2, p = stats.friedmanchisquare(*data.T)
        ranks = stats.rankdata(data, axis=1)
        if (ranks == ranks[0]).all():
            # Conover's blocked statistic divides by the spread of the within-block ranks, which is 0 here
            note = (
                note + "; " if note else ""
            ) + "every participant ranks the conditions the same way: the blocked pairwise test is degenerate, no pairwise p"
            return TestResult(metric, test, "participants", groups, n, float(chi2), float(p), {}, subset, note)
        matrix = sp.posthoc_conover_friedman(pd.DataFrame(data, columns=list(groups)), p_adjust=p_adjust)
    pairwise = {(a, b): float(matrix.loc[a, b]) for a, b in itertools.combinations(groups, 2)}
    return TestResult(metric, test, "participants", groups, n, float(chi2), float(p), pairwise, subset, note)


@dataclass(frozen=True)
class MetricSpec:
    """A metric of the analysis: its column, the trials it is defined on, and the conditions compared."""

    name: str
    column: str
    subset: str = "all trials"
    successful_only: bool = False
    conditions: tuple[str, ...] = CONDITIONS
    label: str = ""
    """Axis label for plots."""


METRICS: tuple[MetricSpec, ...] = (
    MetricSpec("time_s", "time_s", label="Trial time (s)"),
    MetricSpec("final_distance", "final_distance", label="Distance to goal at the end"),
    MetricSpec("success", "success", label="Successful trials (%)"),
    MetricSpec("mode_switches", "mode_switches", "successful trials", successful_only=True, label="Mode switches"),
    MetricSpec(
        "interventions_samples",
        "interventions_samples",
        "assisted trials",
        conditions=("filter", "corrective"),
        label="Interventions (samples)",
    ),
    MetricSpec(
        "interventions_events",
        "interventions_events",
        "assisted trials",
        conditions=("filter", "corrective"),
        label="Interventions (events)",
    ),
)
"""The paper's objective metrics (Figure 6) and the interventions."""


def _selected(trials: pl.DataFrame, spec: MetricSpec) -> pl.DataFrame:
    rows = trials.filter(pl.col("condition").is_in(list(spec.conditions)))
    if spec.successful_only:
        rows = rows.filter(pl.col("success"))
    return rows.drop_nulls(spec.column).with_columns(pl.col(spec.column).cast(pl.Float64).alias("value"))


def pooled_test(trials: pl.DataFrame, spec: MetricSpec) -> TestResult:
    rows = _selected(trials, spec)
    values = {c: rows.filter(pl.col("condition") == c)["value"].to_list() for c in spec.conditions}
    return kruskal_conover(values, metric=spec.name, subset=spec.subset)


def repeated_test(trials: pl.DataFrame, spec: MetricSpec) -> TestResult:
    """Per participant and condition: the mean of the metric (for success, the success rate)."""
    rows = _selected(trials, spec)
    table = rows.group_by("participant", "condition").agg(pl.col("value").mean())
    return friedman_conover(table, metric=spec.name, subset=spec.subset + ", per-participant means")


def metric_tests(
    trials: pl.DataFrame, *, pooled: bool = True, repeated: bool = True, specs: Sequence[MetricSpec] = METRICS
) -> list[TestResult]:
    """Every metric's tests, in :data:`METRICS` order (pooled first)."""
    out = []
    for spec in specs:
        if pooled:
            out.append(pooled_test(trials, spec))
        if repeated:
            out.append(repeated_test(trials, spec))
    return out


PAIRS: tuple[tuple[str, str], ...] = tuple(itertools.combinations(CONDITIONS, 2))


def results_frame(results: Sequence[TestResult]) -> pl.DataFrame:
    """The ``stats.csv`` table: one row per metric and test, with the pairwise p of every pair of conditions."""
    rows = []
    for r in results:
        row: dict[str, object] = {
            "metric": r.metric,
            "test": r.test,
            "unit": r.unit,
            "subset": r.subset,
            "groups": ";".join(r.groups),
            "n": ";".join(f"{g}={r.n.get(g, 0)}" for g in r.groups),
            "statistic": r.statistic,
            "p": r.p,
            "significance": stars(r.p),
            "p_adjust": P_ADJUST if r.test != PAIRED else "none",
        }
        for a, b in PAIRS:
            row[f"p_{a}_{b}"] = r.pair(a, b)
        for a, b in PAIRS:
            row[f"sig_{a}_{b}"] = stars(r.pair(a, b))
        row["note"] = r.note
        rows.append(row)
    schema = {
        "metric": pl.String,
        "test": pl.String,
        "unit": pl.String,
        "subset": pl.String,
        "groups": pl.String,
        "n": pl.String,
        "statistic": pl.Float64,
        "p": pl.Float64,
        "significance": pl.String,
        "p_adjust": pl.String,
        **{f"p_{a}_{b}": pl.Float64 for a, b in PAIRS},
        **{f"sig_{a}_{b}": pl.String for a, b in PAIRS},
        "note": pl.String,
    }
    return pl.DataFrame(rows, schema=schema)
