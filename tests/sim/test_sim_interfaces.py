"""The simulation study per interface: the point robot driven by each interface, with the interface's own p(φm|φi)."""

from __future__ import annotations

from pathlib import Path

import msgspec
import numpy as np
import polars as pl
import pytest

from teleassist.cli import main
from teleassist.errors import ConfigError
from teleassist.plugins import load_interface
from teleassist.sim.grid import preset, with_levels
from teleassist.sim.runner import ChunkRunner, distortion_seed, plan, run_grid
from teleassist.synthetic.distortion import interface_distortion

SMALL = with_levels(preset("argallab-2020"), noise_ui_a=[0.1], noise_um_ui=[0.3, 0.7], distortion_attempts=60)


@pytest.mark.parametrize("interface", ["sip_and_puff", "joystick", "head_array"])
def test_every_builtin_interface_runs_the_study_on_its_own_distortion(interface: str) -> None:
    grid = with_levels(SMALL, interface=interface, distortion="interface")
    runner = ChunkRunner(grid)
    assert runner.design.graph.mapping == load_interface(interface).default_mapping(task=runner.design.graph.mapping.task)
    chunk = plan(runner.design, 40)[1]  # η_um = 0.7
    _, um = runner.models(chunk.cell, 5)
    own = interface_distortion(load_interface(interface), impairment=0.7, attempts=60, seed=distortion_seed(5, 0.7)).matrix()
    assert um.shape == (runner.design.n_configurations, *own.shape) and np.array_equal(um[0], own) and np.array_equal(um[-1], own)
    episodes = pl.from_arrow(runner.run(chunk, 5))
    assert episodes["reached_goal"].mean() > 0.9 and set(episodes["assistance"]) == {"none", "filter", "corrective"}


def test_the_interface_distortion_is_the_same_whatever_the_processes_and_in_a_sub_grid() -> None:
    grid = with_levels(SMALL, interface="head_array", distortion="interface")
    one, two = run_grid(grid, 2600, seed=3, jobs=1), run_grid(grid, 2600, seed=3, jobs=2)
    assert one.equals(two)
    sub = pl.from_arrow(run_grid(with_levels(grid, noise_um_ui=[0.7]), 2600, seed=3)).drop("chunk")
    assert sub.equals(pl.from_arrow(one).filter(pl.col("noise_um_ui") == 0.7).drop("chunk"))


def test_a_grid_names_what_it_cannot_simulate() -> None:
    with pytest.raises(ConfigError, match=r"grid 'argallab-2020': no interface plugin 'joystik' \(did you mean 'joystick'\?\)"):
        with_levels(SMALL, interface="joystik")
    with pytest.raises(ConfigError, match="distortion_attempts must be in 10"):
        with_levels(SMALL, distortion="interface", distortion_attempts=3)


def test_simulate_interface_writes_its_summary_figure_and_verdict(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = [
        "simulate",
        "--preset",
        "argallab-2020",
        "--interface",
        "joystick",
        "--turns",
        "1",
        "--noise-ui",
        "0.1",
        "--noise-um",
        "0.3,0.7",
    ]
    assert main([*argv, "--episodes-per-cell", "160", "--out", str(tmp_path / "js"), "--jobs", "1"]) == 0
    out = capsys.readouterr().out
    assert "of grid 'argallab-2020-joystick'" in out and "interface joystick on the point_robot; p(φm|φi): the interface's own" in out
    assert "paper finding" in out  # the verdict of the claim on this interface
    manifest = msgspec.json.decode((tmp_path / "js" / "simulation.json").read_bytes())
    assert (manifest["grid"]["interface"], manifest["grid"]["distortion"]) == ("joystick", "interface")
    assert (tmp_path / "js" / "figure5.png").stat().st_size > 0 and (tmp_path / "js" / "summary.csv").exists()
    assert main([*argv, "--distortion", "noise", "--episodes-per-cell", "40", "--out", str(tmp_path / "noise"), "--jobs", "1"]) == 0
    assert msgspec.json.decode((tmp_path / "noise" / "simulation.json").read_bytes())["grid"]["distortion"] == "noise"
