"""Drift and adaptation in the simulation: absent, a run is today's bit for bit; present, the truth moves and the model follows it."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from teleassist.cli import main
from teleassist.errors import ConfigError
from teleassist.model.noise import synthetic_arrays
from teleassist.sim.grid import preset, with_levels
from teleassist.sim.runner import run_grid
from teleassist.synthetic.drift import Drift
from teleassist.synthetic.user import SyntheticUser, UserSampler
from teleassist.task.graph import build_graph
from teleassist.task.trial import trial_grid

GOLDEN = Path(__file__).resolve().parents[1] / "golden" / "sim_no_drift.json"


def digest(table: pa.Table) -> str:
    """sha256 over every column's values (independent of the Parquet writer's version)."""
    h = hashlib.sha256()
    for name in table.column_names:
        h.update(name.encode())
        col = np.asarray(table[name].to_numpy(zero_copy_only=False))
        h.update(col.astype(str if col.dtype == object else col.dtype).tobytes())
    return h.hexdigest()


def _small(name: str, **more):
    return with_levels(preset(name), noise_ui_a=(0.1, 0.5), noise_um_ui=(0.3, 0.7), **more)


@pytest.mark.parametrize("name", ["paper", "argallab-2020"])
def test_without_drift_and_adaptation_the_episodes_are_todays(name: str) -> None:
    expected = json.loads(GOLDEN.read_text())[name]
    table = run_grid(_small(name), 600, seed=7)
    assert "model_error" not in table.column_names
    assert digest(table) == expected
    assert digest(run_grid(_small(name, drift="", adapt=False), 600, seed=7)) == expected


def test_simulate_without_drift_writes_todays_parquet(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    argv = ["simulate", "--preset", "paper", "--noise-ui", "0.1,0.5", "--noise-um", "0.3,0.7", "--episodes-per-cell", "600"]
    assert main([*argv, "--seed", "7", "--jobs", "1", "--no-figure", "--out", str(out)]) == 0
    table = pa.concat_tables([pq.read_table(p) for p in sorted((out / "episodes").glob("part-*.parquet"))])
    assert digest(table) == json.loads(GOLDEN.read_text())["paper"]
    assert "model error" not in capsys.readouterr().out


def test_drift_specs_parse_and_bad_ones_name_the_form() -> None:
    assert Drift.parse("eta:+0.3@100") == Drift("eta", 0.3, 100) and Drift.parse("shift:0.4@50").spec == "shift:0.4@50"
    assert Drift("eta", 0.3, 100).weight(50) == 0.5 and Drift("eta", 0.3, 100).weight(500) == 1.0
    for bad in ("eta:0.3", "tilt:0.1@5", "shift:1.5@10", "eta:+0.1@0"):
        with pytest.raises(ConfigError, match="drift"):
            Drift.parse(bad)
    with pytest.raises(ConfigError, match="grid 'paper'"):
        with_levels(preset("paper"), drift="nope")


def test_the_eta_drift_is_the_paper_definitions_eta_and_the_shift_moves_soft_to_hard() -> None:
    from teleassist.model.vocabulary import SIP_AND_PUFF

    _, um = synthetic_arrays("paper", 0.1, 0.3, count=2)
    _, expected = synthetic_arrays("paper", 0.1, 0.6, count=2)
    assert np.allclose(Drift("eta", 0.3, 10).end(um, SIP_AND_PUFF, 0.3), expected)
    shifted = Drift("shift", 0.4, 10).end(um, SIP_AND_PUFF, 0.3)
    assert np.allclose(shifted.sum(axis=-1), 1.0) and np.array_equal(shifted[:, :2], um[:, :2])
    assert np.allclose(shifted[:, 2, 0], 0.6 * um[:, 2, 0] + 0.4) and np.allclose(shifted[:, 3, 1], 0.6 * um[:, 3, 1] + 0.4)


def test_the_sampler_draws_from_the_mixture_with_the_same_uniforms() -> None:
    graph = build_graph(trial_grid((1,)))
    ui, um = synthetic_arrays("paper", 0.2, 0.3, count=1)
    end = Drift("shift", 1.0, 1).end(um, graph.mapping.interface, 0.3)
    start_user, end_user = SyntheticUser(ui[0], um[0]), SyntheticUser(ui[0], end[0])
    drifting = UserSampler(graph, [start_user], drift_to=end)
    states = np.repeat(graph.start_state, 500)
    u = np.random.default_rng(3).random((states.size, 3))
    base, final = UserSampler(graph, [start_user]), UserSampler(graph, [end_user])
    rng = np.random.default_rng(0)
    assert np.array_equal(drifting.draw(states, rng, uniforms=u).phi_m, base.draw(states, rng, uniforms=u).phi_m)
    assert np.array_equal(drifting.draw(states, rng, uniforms=u, drift=1.0).phi_m, final.draw(states, rng, uniforms=u).phi_m)


def test_adaptation_tracks_the_model_and_never_changes_what_no_assistance_does() -> None:
    static = run_grid(_small("paper", drift="shift:0.4@20"), 300, seed=1).to_pydict()
    adaptive = run_grid(_small("paper", drift="shift:0.4@20", adapt=True), 300, seed=1).to_pydict()
    none = np.array(static["assistance"]) == "none"
    assert np.array_equal(np.array(static["total_steps"])[none], np.array(adaptive["total_steps"])[none])  # the same people and luck
    assert np.all(np.array(static["model_error"]) >= 0) and np.all(np.array(adaptive["model_error"]) >= 0)
    assert not np.array_equal(static["model_error"], adaptive["model_error"])  # the adapted rows moved away from the calibrated ones
    no_drift = run_grid(_small("paper", adapt=True), 300, seed=1).to_pydict()
    assert np.mean(no_drift["model_error"]) < np.mean(adaptive["model_error"])


def test_simulate_reports_the_model_error_with_drift(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = ["simulate", "--preset", "paper", "--noise-ui", "0.3", "--noise-um", "0.3", "--episodes-per-cell", "200", "--jobs", "1"]
    assert main([*argv, "--drift", "eta:+0.2@30", "--adapt", "on", "--no-figure", "--out", str(tmp_path / "r")]) == 0
    out = capsys.readouterr().out
    assert "mean model error (TV to the true p(φm|φi) at the episode's end)" in out
    manifest = json.loads((tmp_path / "r" / "simulation.json").read_text())
    assert manifest["grid"]["drift"] == "eta:+0.2@30" and manifest["grid"]["adapt"] is True
