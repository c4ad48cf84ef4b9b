"""A whole simulation study into one folder: the episodes, the summaries, the comparisons, Figure 5 and the manifest.

Layout of ``DIR``:

- ``episodes/part-<chunk>.parquet``: one row per episode
  (:data:`~teleassist.sim.table.EPISODE_SCHEMA`), one file per chunk, every
  column in every file (no Hive partitions: a single part describes itself).
  Read them with ``polars.scan_parquet("DIR/episodes/*.parquet")`` or DuckDB's
  ``read_parquet('DIR/episodes/*.parquet')``.
- ``summary.csv``: per (assistance, noise_ui_a, noise_um_ui) cell;
  ``summary_by_turns.csv`` adds ``turns`` (the arm's ``summary_by_moving_axes.csv``
  adds ``moving_axes``); ``summary_by_epsilon.csv`` adds
  ``epsilon`` when the grid has more than one ε.
- ``comparisons.csv``: paired differences between the conditions per noise cell.
- ``figure5.png``: the paper's Figure 5.
- ``simulation.json``: the grid, the seed and the counts, written last, so a
  folder without it holds an interrupted run. It is also a grid file:
  ``teleassist simulate --grid DIR/simulation.json`` runs the same grid again.

Every file is a deterministic function of (grid, episodes per cell, seed).
"""

from __future__ import annotations

import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import msgspec
import polars as pl

from teleassist import __version__
from teleassist.errors import TeleassistError, UsageError
from teleassist.lake.layout import write_atomic
from teleassist.sim.grid import Grid
from teleassist.sim.runner import ChunkRunner, execute, plan
from teleassist.sim.summary import compare, summarise, write_csv
from teleassist.sim.table import EPISODES_DIR, write_part

MANIFEST = "simulation.json"
SUMMARY = "summary.csv"
SUMMARY_BY_TURNS = "summary_by_turns.csv"
SUMMARY_BY_MOVING_AXES = "summary_by_moving_axes.csv"
"""The arm's counterpart of ``summary_by_turns.csv`` (each task's summaries are split by its ``SimTask.by`` factor)."""
SUMMARY_BY_EPSILON = "summary_by_epsilon.csv"
COMPARISONS = "comparisons.csv"
FIGURE = "figure5.png"
OUTPUTS = (SUMMARY, SUMMARY_BY_TURNS, SUMMARY_BY_MOVING_AXES, SUMMARY_BY_EPSILON, COMPARISONS, FIGURE, MANIFEST)
"""The files of ``DIR`` a run owns besides ``episodes/``; ``force`` replaces exactly these."""
FORMAT = "teleassist-simulation/1"
MAX_SEED = 2**63 - 1


class OutputExists(TeleassistError):
    """The output folder already holds a simulation."""


class Manifest(msgspec.Struct, frozen=True, kw_only=True):
    """``simulation.json``: what was run, enough to run it again."""

    format: str
    teleassist: str
    grid: Grid
    seed: int
    episodes_per_cell: int
    cells: int
    configurations: int
    chunks: int
    episodes: int
    files: dict[str, str]


@dataclass(frozen=True)
class StudyResult:
    """A finished run: its folder, manifest and tables."""

    out: Path
    manifest: Manifest
    summary: pl.DataFrame
    by_turns: pl.DataFrame
    """Per cell and the task's ``by`` factor (turns on the point robot, moving_axes on the arm)."""
    comparisons: pl.DataFrame

    @property
    def figure(self) -> Path:
        return self.out / FIGURE


def scan_episodes(out: Path) -> pl.LazyFrame:
    """The episodes of a run folder as one lazy frame."""
    return pl.scan_parquet(out / EPISODES_DIR / "*.parquet")


def _prepare(out: Path, force: bool) -> None:
    if out.exists() and not out.is_dir():
        raise UsageError(f"output {out} is a file, not a folder")
    ours = [out / name for name in OUTPUTS if (out / name).exists()] + ([out / EPISODES_DIR] if (out / EPISODES_DIR).exists() else [])
    if ours and not force:
        raise OutputExists(f"{out} already holds simulation output ({ours[0].name}); pass --force to replace it or choose another --out")
    for path in ours:
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    out.mkdir(parents=True, exist_ok=True)


def simulate(
    grid: Grid,
    out: Path,
    *,
    episodes_per_cell: int,
    seed: int = 0,
    jobs: int = 1,
    force: bool = False,
    figure: bool = True,
    error_bars: str = "ci95",
    progress: Callable[[int], None] | None = None,
) -> StudyResult:
    """Run ``grid`` and write every output into ``out``; ``progress`` is called with the episodes each finished chunk adds."""
    if episodes_per_cell < 1:
        raise UsageError(f"episodes per cell must be >= 1 (got {episodes_per_cell})")
    if not 0 <= seed <= MAX_SEED:
        raise UsageError(f"seed must be in 0 … {MAX_SEED} (got {seed})")
    runner = ChunkRunner(grid)  # validates the grid and loads the policies before anything is written
    chunks = plan(runner.design, episodes_per_cell)
    _prepare(out, force)
    for chunk, table in execute(runner, chunks, seed, jobs):
        write_part(out, chunk, table)
        if progress:
            progress(table.num_rows)

    episodes = scan_episodes(out)
    summary = summarise(episodes, grid.assistance)
    by = runner.design.task.by
    by_turns = summarise(episodes, grid.assistance, by=(by,))
    comparisons = compare(episodes, grid.assistance)
    files = {
        "episodes": f"{EPISODES_DIR}/part-*.parquet",
        "summary": SUMMARY,
        f"summary_by_{by}": f"summary_by_{by}.csv",
        "comparisons": COMPARISONS,
    }
    write_csv(summary, out / SUMMARY)
    write_csv(by_turns, out / f"summary_by_{by}.csv")
    if len(grid.epsilon) > 1:
        write_csv(summarise(episodes, grid.assistance, by=("epsilon",)), out / SUMMARY_BY_EPSILON)
        files["summary_by_epsilon"] = SUMMARY_BY_EPSILON
    write_csv(comparisons, out / COMPARISONS)
    if figure:
        from teleassist.sim.figure import figure5

        um_label = f"impairment of the {grid.interface} user's generative model" if grid.distortion == "interface" else None
        figure5(
            summary,
            out / FIGURE,
            title=figure_title(grid, episodes_per_cell),
            error_bars=error_bars,
            **({"um_label": um_label} if um_label else {}),
        )
        files["figure"] = FIGURE

    manifest = Manifest(
        format=FORMAT,
        teleassist=__version__,
        grid=grid,
        seed=seed,
        episodes_per_cell=episodes_per_cell,
        cells=len(grid.assistance) * len(runner.design.noise_cells),
        configurations=runner.design.n_configurations,
        chunks=len(chunks),
        episodes=episodes_per_cell * len(grid.assistance) * len(runner.design.noise_cells),
        files=files,
    )
    text = msgspec.json.format(msgspec.json.encode(manifest), indent=2) + b"\n"

    def write_manifest(tmp: Path) -> None:
        tmp.write_bytes(text)

    write_atomic(out / MANIFEST, write_manifest)
    return StudyResult(out, manifest, summary, by_turns, comparisons)


def figure_title(grid: Grid, episodes_per_cell: int) -> str:
    eps = ", ".join(f"{e:g}" for e in grid.epsilon)
    task = "" if grid.task == "point_robot" and grid.interface == "sip_and_puff" else f", {grid.task} with {grid.interface}"
    extra = (f", drift {grid.drift}" if grid.drift else "") + (", adaptive model" if grid.adapt else "")
    noise = f"{grid.noise} noise definition" if grid.distortion == "noise" else f"{grid.noise} p(φi|a), {grid.interface}'s own p(φm|φi)"
    return f"Simulation study '{grid.name}'{task}\n{noise}, ε ∈ {{{eps}}}, {episodes_per_cell:,} episodes per cell{extra}"
