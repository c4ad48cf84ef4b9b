"""The paper's Figure 5 from a run's summary: mean total steps per input-distortion level, one panel per internal-model noise level.

Drawn on matplotlib's Agg canvas directly (no pyplot, no global state, no
display needed), so it works the same in a worker, a test or a headless server.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from teleassist.lake.layout import write_atomic

if TYPE_CHECKING:
    import polars as pl

ERROR_BARS = {"ci95": "95% CI of the mean", "sem": "± 1 SEM", "sd": "± 1 SD"}
"""Choices for the error bars and how the y axis names them."""

COLOURS = {"none": "#9a9a9a", "filter": "#e69f00", "corrective": "#0072b2"}
"""Okabe–Ito colours of the built-in conditions (colour-blind safe); other policies take the rest of the palette."""
_MORE = ("#009e73", "#cc79a7", "#d55e00", "#56b4e9", "#f0e442")


def _colour(name: str, k: int) -> str:
    return COLOURS.get(name, _MORE[k % len(_MORE)])


def figure5(
    summary: pl.DataFrame,
    path: Path,
    *,
    title: str = "",
    error_bars: str = "ci95",
    dpi: int = 150,
    um_label: str = "noise in $p(\\phi_m \\mid \\phi_i)$",
) -> Path:
    """Write the figure as a PNG at ``path``; ``summary`` is :func:`~teleassist.sim.summary.summarise` output; ``um_label`` names the x axis."""
    import polars as pl  # here, not at import: every `teleassist` start reads ERROR_BARS from this module
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    if error_bars not in ERROR_BARS:
        raise ValueError(f"unknown error bars {error_bars!r}; expected one of {', '.join(ERROR_BARS)}")
    column = {"ci95": "ci95_total_steps", "sem": "sem_total_steps", "sd": "sd_total_steps"}[error_bars]
    conditions = list(dict.fromkeys(summary["assistance"].to_list()))
    ui_levels = sorted(set(summary["noise_ui_a"].to_list()))
    um_levels = sorted(set(summary["noise_um_ui"].to_list()))
    lookup = {(r["assistance"], r["noise_ui_a"], r["noise_um_ui"]): r for r in summary.iter_rows(named=True)}

    panels = len(ui_levels)
    fig = Figure(figsize=(1.2 + 3.1 * panels, 4.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, panels, sharey=True, squeeze=False)[0]
    x = np.arange(len(um_levels))
    width = 0.8 / max(1, len(conditions))
    top = 0.0
    for ax, ui in zip(axes, ui_levels):
        for k, name in enumerate(conditions):
            rows = [lookup.get((name, ui, um)) for um in um_levels]
            mean = np.array([r["mean_total_steps"] if r else np.nan for r in rows], dtype=float)
            err = np.array([r[column] if r and r[column] is not None else 0.0 for r in rows], dtype=float)
            offset = (k - (len(conditions) - 1) / 2) * width
            ax.bar(
                x + offset,
                mean,
                width * 0.92,
                yerr=err,
                color=_colour(name, k),
                label=name,
                capsize=2.5,
                error_kw={"elinewidth": 0.9, "ecolor": "#222222"},
            )
            top = max(top, float(np.nanmax(mean + err)) if np.isfinite(mean).any() else 0.0)
        optimal = [r["mean_optimal_steps"] for r in summary.filter(pl.col("noise_ui_a") == ui).iter_rows(named=True)]
        if optimal:
            ax.axhline(float(np.mean(optimal)), color="#444444", linestyle=(0, (3, 3)), linewidth=0.9, label="optimal plan")
        ax.set_title(f"noise in $p(\\phi_i \\mid a)$ = {ui:g}", fontsize=10)
        ax.set_xticks(x, [f"{um:g}" for um in um_levels])
        ax.set_xlabel(um_label)
        ax.grid(axis="y", color="#dddddd", linewidth=0.7)
        ax.set_axisbelow(True)
        for side in ("top", "right"):
            ax.spines[side].set_visible(False)
    axes[0].set_ylabel(f"total steps (mean, {ERROR_BARS[error_bars]})")
    axes[0].set_ylim(0, top * 1.08 if top > 0 else 1)
    handles, labels = axes[0].get_legend_handles_labels()
    first = [labels.index(c) for c in conditions] + [i for i, label in enumerate(labels) if label not in conditions]
    handles, labels = [handles[i] for i in first], [labels[i] for i in first]
    fig.legend(handles, labels, loc="outside lower center", ncols=len(labels), frameon=False, fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10.5)
    return write_atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=dpi, metadata={"Software": None}))
