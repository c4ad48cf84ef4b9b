"""Statistics of a run: per-cell summaries and paired comparisons, computed from exact integer sums.

Means, SDs and SEMs come from the integer sums of total steps and of their
squares, which are exact in any order, so the tables are the same byte for
byte across runs and ``--jobs`` values.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import polars as pl

from teleassist.lake.layout import write_atomic

CELL = ("assistance", "noise_ui_a", "noise_um_ui")


def _t95(n: pl.Series) -> pl.Series:
    """Two-sided 95% Student-t quantile per row (n - 1 degrees of freedom; null below 2 episodes)."""
    from scipy.special import stdtrit  # scipy.special, not scipy.stats: a tenth of the import time

    df = n.to_numpy().astype(np.float64) - 1
    return pl.Series(np.where(df > 0, stdtrit(np.maximum(df, 1), 0.975), np.nan))


def _moments(n: pl.Expr, total: pl.Expr, squares: pl.Expr, prefix: str, suffix: str) -> list[pl.Expr]:
    """Mean, SD, SEM and the 95% CI half-width from exact integer sums (deterministic whatever the row order)."""
    nf, s, q = n.cast(pl.Float64), total.cast(pl.Float64), squares.cast(pl.Float64)
    var = pl.when(nf > 1).then(((q - s * s / nf) / (nf - 1)).clip(lower_bound=0.0)).otherwise(None)
    return [
        (s / nf).alias(f"{prefix}mean_{suffix}"),
        var.sqrt().alias(f"sd_{suffix}"),
        (var.sqrt() / nf.sqrt()).alias(f"sem_{suffix}"),
    ]


def _order(frame: pl.DataFrame, order: Sequence[str], keys: Sequence[str]) -> pl.DataFrame:
    rank = {name: i for i, name in enumerate(order)}
    return frame.with_columns(_rank=pl.col("assistance").replace_strict(rank, return_dtype=pl.Int32)).sort(["_rank", *keys]).drop("_rank")


def summarise(episodes: pl.LazyFrame | pl.DataFrame, order: Sequence[str], by: Sequence[str] = ()) -> pl.DataFrame:
    """Per cell (and ``by``): episodes, total steps (mean, SD, SEM, 95% CI, median), success rate, mode switches, interventions."""
    keys = [*CELL, *by]
    steps = pl.col("total_steps").cast(pl.Int64)
    tracked = "model_error" in episodes.lazy().collect_schema().names()
    raw = (
        episodes.lazy()
        .group_by(keys)
        .agg(
            *([pl.col("model_error").mean().alias("mean_model_error")] if tracked else []),
            episodes=pl.len(),
            _s=steps.sum(),
            _q=(steps * steps).sum(),
            median_total_steps=pl.col("total_steps").median(),
            _success=pl.col("reached_goal").cast(pl.Int64).sum(),
            _switches=pl.col("mode_switches").cast(pl.Int64).sum(),
            _interventions=pl.col("interventions").cast(pl.Int64).sum(),
            _optimal=pl.col("optimal_steps").cast(pl.Int64).sum(),
        )
        .collect()
    )
    n = pl.col("episodes").cast(pl.Float64)
    out = raw.with_columns(*_moments(pl.col("episodes"), pl.col("_s"), pl.col("_q"), "", "total_steps"))
    out = out.with_columns(
        ci95_total_steps=pl.col("sem_total_steps") * _t95(out["episodes"]),
        success_rate=pl.col("_success") / n,
        mean_mode_switches=pl.col("_switches") / n,
        mean_interventions=pl.col("_interventions") / n,
        mean_optimal_steps=pl.col("_optimal") / n,
    )
    columns = [
        *keys,
        "episodes",
        "mean_total_steps",
        "sd_total_steps",
        "sem_total_steps",
        "ci95_total_steps",
        "median_total_steps",
        "success_rate",
        "mean_mode_switches",
        "mean_interventions",
        "mean_optimal_steps",
        *(["mean_model_error"] if tracked else []),
    ]
    return _order(out.select(columns), order, [*CELL[1:], *by])


def compare(episodes: pl.LazyFrame | pl.DataFrame, order: Sequence[str]) -> pl.DataFrame:
    """Paired differences of total steps, ``condition - baseline`` for every pair of conditions (baseline first in grid order), per noise cell.

    Episode i of a noise cell is the same user, trial and random stream under
    every condition, so the difference is taken episode by episode; ``z`` is
    its mean over its standard error (negative: the condition needs fewer steps).
    """
    pairs = [(a, b) for i, a in enumerate(order) for b in order[i + 1 :]]
    if not pairs:
        return pl.DataFrame(schema={"noise_ui_a": pl.Float64, "noise_um_ui": pl.Float64, "baseline": pl.String, "condition": pl.String})
    steps = {a: pl.col("total_steps").filter(pl.col("assistance") == a).first().cast(pl.Int64) for a in order}
    wide = episodes.lazy().group_by(["noise_ui_a", "noise_um_ui", "episode"]).agg(**{f"_{a}": e for a, e in steps.items()})
    d = {f"{a}|{b}": pl.col(f"_{b}") - pl.col(f"_{a}") for a, b in pairs}
    sums = (
        wide.group_by(["noise_ui_a", "noise_um_ui"])
        .agg(episodes=pl.len(), **{f"s{k}": e.sum() for k, e in d.items()}, **{f"q{k}": (e * e).sum() for k, e in d.items()})
        .collect()
    )
    frames = []
    for j, (a, b) in enumerate(pairs):
        k = f"{a}|{b}"
        frames.append(
            sums.select(
                "noise_ui_a",
                "noise_um_ui",
                pl.lit(a).alias("baseline"),
                pl.lit(b).alias("condition"),
                "episodes",
                *_moments(pl.col("episodes"), pl.col(f"s{k}"), pl.col(f"q{k}"), "", "difference"),
                pl.lit(j).alias("_pair"),
            )
        )
    out = pl.concat(frames).with_columns(z=pl.col("mean_difference") / pl.col("sem_difference"))
    out = out.with_columns(ci95_difference=pl.col("sem_difference") * _t95(out["episodes"]))
    return out.sort(["noise_ui_a", "noise_um_ui", "_pair"]).select(
        "noise_ui_a",
        "noise_um_ui",
        "baseline",
        "condition",
        "episodes",
        "mean_difference",
        "sd_difference",
        "sem_difference",
        "ci95_difference",
        "z",
    )


def write_csv(frame: pl.DataFrame, path: Path) -> Path:
    """A CSV with floats rounded to 6 significant decimals, so a table reads well and diffs cleanly."""
    rounded = frame.with_columns(pl.col(pl.Float64).round(6))
    return write_atomic(path, lambda tmp: rounded.write_csv(tmp))
