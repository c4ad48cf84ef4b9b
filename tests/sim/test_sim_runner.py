"""The study runner: the live pipeline's decisions, bit-for-bit reproducibility across runs, --jobs and sub-grids, paired conditions."""

from __future__ import annotations

import numpy as np
import polars as pl
import pyarrow as pa
import pytest

from teleassist.errors import PluginError
from teleassist.sim.grid import preset, with_levels
from teleassist.sim.reference import run_chunk_scalar
from teleassist.sim.runner import ChunkRunner, plan, run_grid
from teleassist.sim.table import EPISODE_SCHEMA

SMALL = with_levels(preset("argallab-2020"), noise_ui_a=[0.1, 0.5], noise_um_ui=[0.3, 0.7])


@pytest.mark.parametrize(("name", "cell"), [("argallab-2020", 5), ("paper", 6), ("paper", 0)])
def test_the_vectorised_study_equals_a_per_step_loop_through_the_live_assistant(name: str, cell: int) -> None:
    """Episode by episode: the same steps, goal, switches and interventions as run_episode + Assistant.decide by label."""
    runner = ChunkRunner(preset(name))
    chunk = plan(runner.design, 240)[cell]
    table = pl.from_arrow(runner.run(chunk, 11))
    for policy, ref in zip(runner.design.grid.assistance, run_chunk_scalar(runner, chunk, 11)):
        rows = table.filter(pl.col("assistance") == policy)
        assert rows["episode"].to_list() == list(range(chunk.lo, chunk.hi))
        for field in ("total_steps", "reached_goal", "mode_switches", "interventions"):
            assert np.array_equal(rows[field].to_numpy(), getattr(ref, field)), (policy, field)


def test_a_seed_gives_the_same_table_bit_for_bit_and_another_seed_does_not() -> None:
    a, b = run_grid(SMALL, 300, seed=7), run_grid(SMALL, 300, seed=7)
    assert a.schema == EPISODE_SCHEMA and a.equals(b)
    c = run_grid(SMALL, 300, seed=8)
    assert not np.array_equal(a.column("total_steps").to_numpy(), c.column("total_steps").to_numpy())


def test_the_results_do_not_depend_on_the_number_of_processes() -> None:
    one = run_grid(SMALL, 2600, seed=1, jobs=1)  # two blocks per cell
    two = run_grid(SMALL, 2600, seed=1, jobs=2)
    assert one.equals(two)


def test_a_sub_grid_gives_exactly_the_episodes_it_has_in_the_full_grid() -> None:
    full = pl.from_arrow(run_grid(SMALL, 200, seed=4)).drop("chunk")
    sub = pl.from_arrow(run_grid(with_levels(SMALL, noise_ui_a=[0.5], noise_um_ui=[0.3]), 200, seed=4)).drop("chunk")
    part = full.filter((pl.col("noise_ui_a") == 0.5) & (pl.col("noise_um_ui") == 0.3))
    assert sub.equals(part)


def test_conditions_are_paired_on_users_trials_and_random_numbers() -> None:
    episodes = pl.from_arrow(run_grid(SMALL, 480, seed=2))
    keys = ["noise_ui_a", "noise_um_ui", "episode"]
    by = {a: episodes.filter(pl.col("assistance") == a).sort(keys) for a in SMALL.assistance}
    for a in ("filter", "corrective"):
        for column in ("trial", "configuration", "epsilon", "optimal_steps"):
            assert by[a][column].equals(by["none"][column]), (a, column)
    # an episode without interventions is the same episode under every condition
    same = by["filter"]["interventions"] == 0
    assert same.sum() > 0 and (by["filter"]["total_steps"].filter(same) == by["none"]["total_steps"].filter(same)).all()


def test_episode_rows_are_consistent() -> None:
    grid = with_levels(SMALL, max_steps=60)
    episodes = pl.from_arrow(run_grid(grid, 240, seed=5))
    assert episodes.height == 240 * 4 * 3
    assert (episodes["total_steps"] <= 60).all() and (episodes["total_steps"] >= episodes["optimal_steps"]).all()
    assert (episodes.filter(~pl.col("reached_goal"))["total_steps"] == 60).all()
    assert (
        episodes.filter(pl.col("reached_goal"))["mode_switches"] >= episodes.filter(pl.col("reached_goal"))["optimal_mode_switches"]
    ).all()
    assert (episodes.filter(pl.col("assistance") == "none")["interventions"] == 0).all()
    assert (episodes["optimal_mode_switches"] == 5).any()  # the study's 3-turn trials need 5 switches
    assert set(episodes["epsilon"].unique().to_list()) == set(grid.epsilon)


def test_any_installed_policy_can_be_simulated_and_an_unknown_one_is_named() -> None:
    table = run_grid(with_levels(SMALL, assistance=["corrective"], noise_ui_a=[0.1], noise_um_ui=[0.7]), 100)
    assert set(table.column("assistance").to_pylist()) == {"corrective"}
    with pytest.raises(PluginError, match="no assistance policy 'oracle'"):
        ChunkRunner(with_levels(SMALL, assistance=["oracle"]))


def test_progress_is_reported_per_chunk() -> None:
    seen: list[int] = []
    table = run_grid(SMALL, 100, progress=seen.append)
    assert sum(seen) == table.num_rows and len(seen) == len(plan(ChunkRunner(SMALL).design, 100))
    assert isinstance(table, pa.Table)


def test_a_user_who_plans_worse_needs_more_steps() -> None:
    """temperature > 0 draws a from a softmax over the actions' cost-to-go: detours on top of interface errors."""
    grid = with_levels(SMALL, noise_ui_a=[0.1], noise_um_ui=[0.3], assistance=["none"])
    optimal = pl.from_arrow(run_grid(grid, 600, seed=1))["total_steps"]
    noisy = pl.from_arrow(run_grid(with_levels(grid, temperature=1.0), 600, seed=1))["total_steps"]
    assert noisy.mean() > optimal.mean() + 5 * (noisy.std() / 600**0.5)
