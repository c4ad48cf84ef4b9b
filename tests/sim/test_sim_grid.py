"""The study grid: the presets' factors, balanced configurations, drawn factors, validation and grid files."""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from teleassist.errors import ConfigError
from teleassist.sim.grid import FACTORS, PRESETS, Design, Grid, load_grid, preset, with_levels
from teleassist.sim.runner import CHUNK_EPISODES, ChunkRunner, plan, run_grid
from teleassist.task import CORNERS


def test_the_paper_preset_is_table_one() -> None:
    grid = preset("paper")
    assert grid.noise == "paper" and grid.assistance == ("none", "filter", "corrective") and grid.turns == (1, 2, 3)
    assert grid.noise_ui_a == grid.noise_um_ui == (0.1, 0.3, 0.5, 0.7)
    design = Design.build(grid)
    assert len(design.noise_cells) == 16 and design.n_configurations == 3  # turns only: everything else is drawn
    assert [key for key in design.configuration_key] == [(1,), (2,), (3,)]


def test_the_2020_preset_crosses_its_extra_factors_into_480_configurations() -> None:
    grid = preset("argallab-2020")
    assert grid.noise == "argallab-2020" and grid.epsilon == (0.5, 0.6, 0.7, 0.8, 0.9)
    design = Design.build(grid)
    # turns × corner × direction × the two valid start modes × goal orientation × ε
    assert design.n_configurations == 3 * len(CORNERS) * 2 * 2 * 2 * 5 == 480
    assert 4800 % design.n_configurations == 0
    keys = set(zip(design.configuration_key, design.configuration_epsilon.tolist()))
    assert len(keys) == 480  # every configuration is distinct
    # the turn corner is the only drawn factor: a configuration's candidates differ only in it
    for k in range(design.n_configurations):
        members = design.candidates[design.offsets[k] : design.offsets[k + 1]]
        assert sorted(design.trial_columns["turn_corner"][members]) == list(range(1, design.configuration_key[k][0] + 1))


def test_episodes_visit_every_configuration_once_per_round_and_drawn_trials_match_their_configuration() -> None:
    runner = ChunkRunner(preset("argallab-2020"))
    d = runner.design
    chunks = plan(d, 4800)
    configurations = []
    for chunk in chunks[:2]:  # noise cell 0, both blocks
        configuration, trial = runner.draw_trials(chunk, 0, np.random.default_rng(chunk.index))
        configurations.append(configuration)
        for i, factor in enumerate(d.grid.crossed):
            expected = np.array([d.configuration_key[k][i] for k in configuration])
            assert np.array_equal(d.trial_columns[factor][trial], expected), factor
    rounds = np.concatenate(configurations).reshape(10, 480)
    assert all(np.array_equal(np.sort(r), np.arange(480)) for r in rounds)
    assert not np.array_equal(rounds[0], rounds[1])  # each round has its own order
    assert np.array_equal(runner.draw_trials(chunks[0], 0, np.random.default_rng(0))[0], configurations[0])


def test_drawn_factors_are_uniform() -> None:
    """In the paper preset corner, direction, start mode, turn corner and goal orientation are drawn per episode."""
    grid = with_levels(preset("paper"), turns=[2], noise_ui_a=[0.1], noise_um_ui=[0.1], assistance=["none"])
    episodes = pl.from_arrow(run_grid(grid, 8000, seed=3))
    for factor, levels in (("start_corner", 4), ("start_direction", 2), ("turn_corner", 2), ("goal_orientation", 2)):
        counts = episodes[factor].value_counts()["count"].to_numpy()
        assert counts.size == levels
        p = 1 / levels
        assert np.all(np.abs(counts - 8000 * p) < 5 * math.sqrt(8000 * p * (1 - p))), factor
    assert (episodes["start_mode"] != episodes["start_direction"]).all()
    pairs = episodes.group_by("start_direction", "start_mode").len()
    assert pairs.height == 4  # each direction with both of its valid start modes


def test_plans_cut_cells_into_equal_blocks_independent_of_anything_else() -> None:
    design = Design.build(preset("paper"))
    chunks = plan(design, 4800)
    assert len(chunks) == 16 * 2 and {c.episodes for c in chunks} == {2400}
    assert [c.index for c in chunks] == list(range(len(chunks)))
    for _, group in itertools.groupby(chunks, key=lambda c: c.cell):
        blocks = list(group)
        assert blocks[0].lo == 0 and blocks[-1].hi == 4800
        assert all(a.hi == b.lo for a, b in itertools.pairwise(blocks))
    odd = plan(design, CHUNK_EPISODES * 2 + 1)
    assert sum(c.episodes for c in odd if c.cell == 0) == CHUNK_EPISODES * 2 + 1 and max(c.episodes for c in odd) <= CHUNK_EPISODES


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"noise": "gauss"}, "unknown noise definition 'gauss'"),
        ({"noise_ui_a": [0.1, 1.5]}, "every noise_ui_a level must be in"),
        ({"noise_um_ui": []}, "noise_um_ui needs at least one level"),
        ({"epsilon": [0.5, 0.5]}, "epsilon lists a level twice"),
        ({"turns": [0]}, "turns must be >= 1"),
        ({"start_corners": ["middle"]}, "unknown start_corners 'middle'"),
        ({"crossed": ["colour"]}, r"Invalid enum value 'colour' - at `\$.crossed\[0\]`"),
        ({"max_steps": 0}, "max_steps must be in"),
        ({"temperature": -1.0}, "temperature must be"),
        ({"assistance": []}, "assistance needs at least one level"),
    ],
)
def test_a_bad_grid_is_rejected_naming_the_field(changes: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        with_levels(preset("paper"), **changes)


def test_no_trial_fits_is_an_error() -> None:
    with pytest.raises(ConfigError, match="no trial fits"):
        Design.build(with_levels(preset("paper"), start_directions=["x"], start_modes=["x"]))


def test_grid_files_in_toml_and_json(tmp_path: Path) -> None:
    toml = tmp_path / "grid.toml"
    toml.write_text(
        'name = "mine"\nnoise = "argallab-2020"\nnoise_ui_a = [0.2]\ncrossed = ["turns", "start_corner"]\nepsilon = [0.7, 0.9]\n'
    )
    grid = load_grid(toml)
    assert grid.name == "mine" and grid.noise_ui_a == (0.2,) and grid.noise_um_ui == PRESETS["paper"].noise_um_ui
    assert Design.build(grid).n_configurations == 3 * 4 * 2
    js = tmp_path / "grid.json"
    js.write_bytes(grid.to_json())
    assert load_grid(js) == grid
    (tmp_path / "simulation.json").write_text('{"format": "x", "grid": ' + grid.to_json().decode() + "}")
    assert load_grid(tmp_path / "simulation.json") == grid
    (tmp_path / "bad.toml").write_text('name = "x"\ncolour = 3\n')
    with pytest.raises(ConfigError, match=r"bad.toml"):
        load_grid(tmp_path / "bad.toml")
    with pytest.raises(ConfigError, match="cannot read grid file"):
        load_grid(tmp_path / "absent.toml")


def test_factors_cover_the_trial_generator() -> None:
    assert set(FACTORS) == {"turns", "start_corner", "start_direction", "start_mode", "turn_corner", "goal_orientation"}
    assert Grid(name="x").crossed == ("turns",)
