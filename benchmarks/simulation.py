"""The simulation study: the real runner against a per-step scalar loop of the same model, and the whole 2020 grid against its 60 s target.

1. A fixed slice of the ``argallab-2020`` grid (the diagonal noise cells
   (.1, .1), (.3, .3), (.5, .5), (.7, .7), 1,200 episodes each under none,
   filter and corrective: 14,400 episodes) runs in this process through
   :meth:`ChunkRunner.run` (vectorised episodes, the policies' decision tables)
   and through :class:`ScalarChunk` (``run_episode`` one step at a time,
   every decision by ``Assistant.decide`` on labels, as the live policy service
   makes it; the Assistants are built before the clock starts, while the real
   runner's time includes building its tables). Both see the same random numbers, so their outcomes must be
   identical; the script checks that before it prints the ratio.
2. ``teleassist simulate --preset argallab-2020 --episodes-per-cell 4800``
   (230,400 episodes) through :func:`simulate` with every core, writing every
   output, timed end to end; the scalar loop's cost is extrapolated to the same
   episodes for the ratio.

    .venv/bin/python benchmarks/simulation.py [--jobs J]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import bench_line

from teleassist.sim.grid import preset
from teleassist.sim.reference import ScalarChunk
from teleassist.sim.runner import ChunkRunner, default_jobs, plan
from teleassist.sim.study import simulate

SLICE_EPISODES = 1200
DIAGONAL = ((0.1, 0.1), (0.3, 0.3), (0.5, 0.5), (0.7, 0.7))
FULL_EPISODES = 4800
SEED = 2020


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--jobs", type=int, default=default_jobs(), help=f"processes for the full grid (default {default_jobs()}, all cores)"
    )
    args = parser.parse_args()

    grid = preset("argallab-2020")
    runner = ChunkRunner(grid)
    chunks = [c for c in plan(runner.design, SLICE_EPISODES) if runner.design.noise_cells[c.cell] in DIAGONAL]
    n_slice = sum(c.episodes for c in chunks) * len(grid.assistance)

    t = time.perf_counter()
    tables = [runner.run(c, SEED) for c in chunks]
    vectorised = time.perf_counter() - t
    t = time.perf_counter()
    scalar_chunks = [ScalarChunk(runner, c, SEED) for c in chunks]
    for sc in scalar_chunks:
        sc.prepare()
    setup = time.perf_counter() - t
    t = time.perf_counter()
    scalar_out = [sc.run() for sc in scalar_chunks]
    scalar = time.perf_counter() - t

    identical = all(
        np.array_equal(table.column(field).to_numpy().reshape(len(grid.assistance), -1)[k], getattr(outcome, field))
        for table, outcomes in zip(tables, scalar_out)
        for k, outcome in enumerate(outcomes)
        for field in ("total_steps", "reached_goal", "mode_switches", "interventions")
    )
    if not identical:
        raise SystemExit("the vectorised runner and the scalar loop disagree: the ratio would compare different models")
    steps = sum(int(table.column("total_steps").to_numpy().astype(np.int64).sum()) for table in tables)
    print(
        f"slice: {n_slice:,} episodes ({steps:,} steps) of the argallab-2020 grid, noise cells {', '.join(f'{a:g}/{b:g}' for a, b in DIAGONAL)}"
    )
    print(f"  real runner (1 process)          {vectorised:8.2f} s   {n_slice / vectorised:10,.0f} episodes/s")
    print(f"  scalar loop + Assistant.decide   {scalar:8.2f} s   {n_slice / scalar:10,.0f} episodes/s   {scalar / steps * 1e6:.1f} µs/step")
    print(
        f"    (not counted: building its {sum(sc.assistants for sc in scalar_chunks):,} Assistants, {setup:.2f} s; the real runner's time includes its tables)"
    )
    print("  outcomes identical episode by episode: yes")
    print(bench_line("sim_slice_vectorised", "-", vectorised, "s", scalar / vectorised))
    print(bench_line("sim_slice_scalar", "-", scalar, "s"))

    with tempfile.TemporaryDirectory() as tmp:
        t = time.perf_counter()
        result = simulate(grid, Path(tmp) / "run", episodes_per_cell=FULL_EPISODES, seed=SEED, jobs=args.jobs)
        full = time.perf_counter() - t
    n_full = result.manifest.episodes
    scalar_full = scalar / n_slice * n_full
    print(
        f"full grid: {n_full:,} episodes ({result.manifest.cells} cells × {FULL_EPISODES:,}), {args.jobs} process(es), every output written"
    )
    print(
        f"  teleassist simulate --preset argallab-2020   {full:8.2f} s   (target <= 60 s; scalar loop, extrapolated: {scalar_full:,.0f} s on one core)"
    )
    print(bench_line("sim_2020_grid_full", "<= 60 s", full, "s", scalar_full / full))


if __name__ == "__main__":
    main()
