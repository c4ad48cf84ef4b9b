"""PNG figures in the style of the paper's Figures 6-8, with significance brackets (* p<.05, ** p<.01, *** p<.001).

matplotlib runs headless (Agg) and is imported inside the functions, so
importing :mod:`teleassist.analysis` stays cheap.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl

from teleassist.analysis.metrics import CONDITIONS
from teleassist.analysis.stats import METRICS, MetricSpec, TestResult, stars

LABELS = {"none": "No assistance", "filter": "Filter", "corrective": "Corrective"}
COLORS = {"none": "#8c8c8c", "filter": "#e08a2c", "corrective": "#2c7fb8"}
DPI = 150


def _pyplot() -> Any:
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    plt.rcParams.update(
        {
            "font.size": 9,
            "axes.titlesize": 10,
            "axes.labelsize": 9,
            "axes.spines.top": False,
            "axes.spines.right": False,
            "figure.dpi": DPI,
            "savefig.dpi": DPI,
            "savefig.bbox": "tight",
        }
    )
    return plt


def _label(c: str) -> str:
    return LABELS.get(c, c)


def _brackets(ax: Any, positions: dict[str, float], result: TestResult | None, top: float, step: float) -> float:
    """Draw a bracket with stars over every significant pair; returns the new top of the data area."""
    if result is None:
        return top
    pairs = sorted(
        ((a, b, p) for (a, b), p in result.pairwise.items() if stars(p) and a in positions and b in positions),
        key=lambda x: abs(positions[x[0]] - positions[x[1]]),
    )
    y = top + step
    for a, b, p in pairs:
        x1, x2 = sorted((positions[a], positions[b]))
        ax.plot([x1, x1, x2, x2], [y, y + step * 0.35, y + step * 0.35, y], color="black", linewidth=0.8)
        ax.text((x1 + x2) / 2, y + step * 0.35, stars(p), ha="center", va="bottom", fontsize=10)
        y += step * 1.6
    return y


def _box(
    ax: Any, groups: Sequence[str], values: dict[str, np.ndarray], result: TestResult | None, ylabel: str, *, floor: float | None = None
) -> None:
    positions = {g: k for k, g in enumerate(groups)}
    data = [values[g] for g in groups]
    present = [d for d in data if d.size]
    if present:
        box = ax.boxplot(
            [d if d.size else np.array([np.nan]) for d in data],
            positions=list(positions.values()),
            widths=0.55,
            patch_artist=True,
            showfliers=False,
            medianprops={"color": "black"},
        )
        for patch, g in zip(box["boxes"], groups):
            patch.set_facecolor(COLORS.get(g, "#cccccc"))
            patch.set_alpha(0.55)
        rng = np.random.default_rng(0)
        for g in groups:
            v = values[g]
            ax.scatter(
                positions[g] + rng.uniform(-0.16, 0.16, v.size),
                v,
                s=7,
                color=COLORS.get(g, "#555555"),
                edgecolors="none",
                alpha=0.8,
                zorder=3,
            )
        hi = max(float(np.nanmax(d)) for d in present)
        lo = min(float(np.nanmin(d)) for d in present)
        base = floor if floor is not None else lo
        span = (hi - base) or max(abs(hi), 1.0)  # the visible range, so brackets keep a text height apart
        top = _brackets(ax, positions, result, hi, span * 0.08)
        ax.set_ylim(base if floor is not None else lo - span * 0.05, top + span * 0.04)
    else:
        ax.text(0.5, 0.5, "no data", transform=ax.transAxes, ha="center", va="center", color="#777777")
    ax.set_xticks(list(positions.values()), [_label(g) for g in groups])
    ax.set_xlim(-0.6, len(groups) - 0.4)
    ax.set_ylabel(ylabel)


def _result(results: Sequence[TestResult], metric: str) -> TestResult | None:
    return next((r for r in results if r.metric == metric and r.unit == "trials"), None)


def _values(frame: pl.DataFrame, spec: MetricSpec) -> dict[str, np.ndarray]:
    rows = frame.filter(pl.col("success")) if spec.successful_only else frame
    return {c: rows.filter(pl.col("condition") == c)[spec.column].drop_nulls().cast(pl.Float64).to_numpy() for c in spec.conditions}


def _groups(trials: pl.DataFrame, spec: MetricSpec) -> list[str]:
    present = set(trials["condition"].to_list())
    return [c for c in spec.conditions if c in present]


def performance_figure(trials: pl.DataFrame, results: Sequence[TestResult], path: Path) -> Path:
    """Figure 6: (a) time capped at the limit, (b) distance to the goal at the end, (c) success, (d) mode switches in successful trials."""
    plt = _pyplot()
    specs = {s.name: s for s in METRICS}
    fig, axes = plt.subplots(1, 4, figsize=(12.5, 3.4))
    for ax, name, letter in zip(axes, ("time_s", "final_distance"), "ab"):
        spec = specs[name]
        _box(ax, _groups(trials, spec), _values(trials, spec), _result(results, name), spec.label, floor=0.0)
        ax.set_title(f"({letter}) {'Trial time, capped at the limit' if name == 'time_s' else 'Distance to goal at the end'}")
    ax = axes[2]
    groups = _groups(trials, specs["success"])
    positions = {g: k for k, g in enumerate(groups)}
    pooled = [100 * float(trials.filter(pl.col("condition") == g)["success"].mean() or 0) for g in groups]
    ax.bar(
        list(positions.values()),
        pooled,
        width=0.6,
        color=[COLORS.get(g, "#cccccc") for g in groups],
        alpha=0.55,
        edgecolor="black",
        linewidth=0.6,
    )
    per = trials.group_by("participant", "condition").agg((pl.col("success").mean() * 100).alias("pct"))
    rng = np.random.default_rng(1)
    for g in groups:
        v = per.filter(pl.col("condition") == g)["pct"].to_numpy()
        ax.scatter(
            positions[g] + rng.uniform(-0.14, 0.14, v.size),
            v,
            s=14,
            color="black",
            zorder=3,
            label="participant" if g == groups[0] else None,
        )
    for g, p in zip(groups, pooled):
        ax.text(positions[g] + 0.3, 2, f"{p:.0f}%", ha="right", va="bottom", fontsize=8)
    top = _brackets(ax, positions, _result(results, "success"), 104.0, 9.0)
    ax.set_ylim(0, max(top + 4, 108))
    ax.set_yticks([0, 25, 50, 75, 100])
    ax.set_xticks(list(positions.values()), [_label(g) for g in groups])
    ax.set_xlim(-0.6, len(groups) - 0.4)
    ax.set_ylabel(specs["success"].label)
    ax.set_title("(c) Successful trials")
    if groups:
        ax.legend(loc="upper left", fontsize=7, frameon=False, bbox_to_anchor=(0.0, -0.1), handletextpad=0.2)
    ax = axes[3]
    spec = specs["mode_switches"]
    _box(ax, _groups(trials, spec), _values(trials, spec), _result(results, "mode_switches"), spec.label, floor=0.0)
    optimum = trials.filter(pl.col("success"))["optimal_mode_switches"].drop_nulls().unique().to_list()
    if len(optimum) == 1:
        ax.axhline(optimum[0], color="#444444", linestyle="--", linewidth=0.8, zorder=1, label=f"optimal plan ({optimum[0]})")
        ax.legend(loc="upper right", fontsize=7, frameon=False, bbox_to_anchor=(1.0, -0.1))
    ax.set_title("(d) Mode switches in successful trials")
    fig.tight_layout(w_pad=2.0)
    fig.savefig(path)
    plt.close(fig)
    return path


def interventions_figure(trials: pl.DataFrame, results: Sequence[TestResult], path: Path) -> Path:
    """Interventions per trial in the assisted conditions, as samples and as events (rising edges)."""
    plt = _pyplot()
    specs = {s.name: s for s in METRICS}
    fig, axes = plt.subplots(1, 2, figsize=(6.5, 3.2))
    for ax, name, title in zip(
        axes, ("interventions_samples", "interventions_events"), ("(a) Intervened samples", "(b) Intervention events")
    ):
        spec = specs[name]
        _box(ax, _groups(trials, spec), _values(trials, spec), _result(results, name), spec.label + " per trial", floor=0.0)
        ax.set_title(title)
    fig.tight_layout(w_pad=2.0)
    fig.savefig(path)
    plt.close(fig)
    return path


def tlx_figure(scores: pl.DataFrame, result: TestResult | None, path: Path, *, column: str = "raw_tlx") -> Path:
    """Figure 7: NASA-TLX by assistance condition (complete responses)."""
    plt = _pyplot()
    groups = [c for c in CONDITIONS if c in set(scores["condition"].to_list())] or list(CONDITIONS)
    values = {g: scores.filter(pl.col("condition") == g)[column].drop_nulls().to_numpy() for g in groups}
    fig, ax = plt.subplots(figsize=(3.4, 3.2))
    _box(ax, groups, values, result, "Raw NASA-TLX" if column == "raw_tlx" else "Weighted NASA-TLX", floor=0.0)
    ax.set_title("Perceived workload")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path


def likert_figure(summary: pl.DataFrame, path: Path) -> Path:
    """Figure 8: mean Likert score (+3 strongly agree … −3 strongly disagree) per statement and condition, bars = sd."""
    plt = _pyplot()
    items = list(dict.fromkeys(summary["item"].to_list()))
    groups = [c for c in (*CONDITIONS, *sorted(set(summary["condition"]) - set(CONDITIONS))) if c in set(summary["condition"].to_list())]
    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(items) + 1.5), 3.4))
    width = 0.8 / max(1, len(groups))
    for k, g in enumerate(groups):
        rows = {r["item"]: r for r in summary.filter(pl.col("condition") == g).to_dicts()}
        means = [rows.get(i, {}).get("mean") for i in items]
        sds = [rows.get(i, {}).get("sd") for i in items]
        x = np.arange(len(items)) + (k - (len(groups) - 1) / 2) * width
        ax.bar(
            x,
            [m if m is not None else np.nan for m in means],
            width * 0.95,
            yerr=[s if s is not None else 0 for s in sds],
            capsize=2,
            color=COLORS.get(g, "#bbbbbb"),
            alpha=0.8,
            label=_label(g) or "post-session",
            error_kw={"linewidth": 0.7},
        )
    ax.axhline(0, color="black", linewidth=0.6)
    ax.set_ylim(-3.4, 3.4)
    ax.set_yticks(range(-3, 4), ["−3 strongly\ndisagree", "−2", "−1", "0", "+1", "+2", "+3 strongly\nagree"])
    ax.set_xticks(range(len(items)), items, rotation=20, ha="right")
    ax.legend(fontsize=7, frameon=False, ncols=len(groups), loc="upper center", bbox_to_anchor=(0.5, 1.12))
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
    return path
