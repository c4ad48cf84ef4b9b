"""The simulation study on the 6-DoF arm: the live assistant's decisions, the arm's columns, the CLI, and the point robot untouched."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import polars as pl
import pytest

from teleassist.cli import main
from teleassist.errors import ConfigError
from teleassist.sim.grid import Design, preset, with_levels
from teleassist.sim.reference import run_chunk_scalar
from teleassist.sim.runner import ChunkRunner, plan, run_grid
from teleassist.sim.table import EPISODE_SCHEMA
from teleassist.task.arm6 import ArmGraph

ARM = with_levels(preset("arm6"), noise_ui_a=[0.1, 0.5], noise_um_ui=[0.3], arm_trials=4)


@pytest.mark.parametrize("interface", ["sip_and_puff", "joystick", "head_array"])
def test_the_vectorised_arm_study_equals_a_per_step_loop_through_the_live_assistant(interface: str) -> None:
    runner = ChunkRunner(with_levels(ARM, interface=interface))
    assert isinstance(runner.design.graph, ArmGraph) and runner.design.graph.mapping.interface.name == interface
    chunk = plan(runner.design, 120)[1]
    table = pl.from_arrow(runner.run(chunk, 3))
    for policy, ref in zip(runner.design.grid.assistance, run_chunk_scalar(runner, chunk, 3)):
        rows = table.filter(pl.col("assistance") == policy)
        for field in ("total_steps", "reached_goal", "mode_switches", "interventions"):
            assert np.array_equal(rows[field].to_numpy(), getattr(ref, field)), (policy, field)


def test_arm_episodes_carry_the_arms_factors_and_computed_optima() -> None:
    d = Design.build(ARM)
    assert d.n_configurations == len(ARM.moving_axes) and d.task.by == "moving_axes"
    table = pl.from_arrow(run_grid(ARM, 60, seed=1))
    assert "turns" not in table.columns and {"moving_axes", "axes"} <= set(table.columns)
    assert table.height == 60 * len(ARM.assistance) * len(d.noise_cells)
    for row in table.unique("trial").iter_rows(named=True):
        i = list(d.trial_columns["trial"]).index(row["trial"])
        assert row["optimal_steps"] == d.graph.optimal_steps(i) and row["optimal_mode_switches"] == d.graph.optimal_mode_switches(i)
        assert row["moving_axes"] == len(row["axes"].split("+")) if row["axes"] else row["moving_axes"] == 0
    assert run_grid(preset("paper"), 6).schema == EPISODE_SCHEMA  # the point robot's table is unchanged


def test_an_exact_user_needs_exactly_the_optimal_plan_on_the_arm() -> None:
    grid = with_levels(ARM, noise_ui_a=[0.0], noise_um_ui=[0.0], noise="paper", assistance=["none"])
    table = pl.from_arrow(run_grid(grid, 48))
    assert table["reached_goal"].all() and (table["total_steps"] == table["optimal_steps"]).all()


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"interface": "keyboard"}, "no default mapping for interface 'keyboard'"),
        ({"moving_axes": [7]}, "moving_axes must be distinct numbers in 0 … 6"),
        ({"crossed": ["turns"]}, "unknown crossed 'turns'"),
        ({"task": "arm7"}, "unknown task 'arm7'"),
    ],
)
def test_bad_arm_grids_name_the_field(change: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        with_levels(ARM, **change)


def test_simulate_task_arm6_writes_the_arms_summaries(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "arm"
    argv = ["simulate", "--task", "arm6", "--interface", "head_array", "--noise-ui", "0.1", "--noise-um", "0.5"]
    code = main([*argv, "--episodes-per-cell", "30", "--jobs", "1", "--out", str(out)])
    stdout = capsys.readouterr().out
    assert code == 0 and "grid 'arm6-head_array'" in stdout
    by = pl.read_csv(out / "summary_by_moving_axes.csv")
    assert set(by["moving_axes"]) == {2, 4, 6} and (out / "figure5.png").stat().st_size > 0
    assert not (out / "summary_by_turns.csv").exists()
    code = main(["simulate", "--preset", "paper", "--task", "arm6", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert code == 2 and "does not fit grid 'paper'" in err and err.count("\n") == 1
