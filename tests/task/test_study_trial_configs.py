"""The 2020 study's trial configurations: the loader, their optimal plans, and agreement with the study's own optimal actions."""

from __future__ import annotations

import csv
import gzip
import json
from collections.abc import Iterator
from pathlib import Path

import pytest

from teleassist.errors import ConfigError
from teleassist.model.vocabulary import POINT_ROBOT
from teleassist.studies.argallab2020 import fixture_pack
from teleassist.studies.argallab2020.trial_configs import load_trial_config, trial_configs
from teleassist.task import TaskGraph, build_graph

PACK = fixture_pack()
needs_pack = pytest.mark.skipif(PACK is None, reason="argallab-2020 fixture pack absent")


def test_trial_configs_without_the_pack_is_one_clear_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read"):
        trial_configs(tmp_path)


def test_loader_rejects_a_damaged_file_naming_it(tmp_path: Path) -> None:
    doc = {
        "trial": 3,
        "env_params": {
            "r_to_g_relative_orientation": {"enum": "RGOrient", "name": "BOTTOM_RIGHT", "value": 3},
            "num_turns": 3,
            "start_direction": {"enum": "StartDirection", "name": "X", "value": 0},
            "assistance_type": 1,
            "robot_position": [22.5, 5.0],
            "robot_orientation": 0.0,
            "goal_position": [7.5, 15.0],
            "goal_orientation": 1.5707963267948966,
            "start_mode": "y",
            "location_of_turn": 3,
        },
    }
    path = tmp_path / "3.json"
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match=r"3\.json: goal \(7\.5, 15\.0\) is not BOTTOM_RIGHT"):
        load_trial_config(path)
    doc["env_params"]["r_to_g_relative_orientation"]["name"] = "TOP_LEFT"
    doc["env_params"]["start_mode"] = "x"
    path.write_text(json.dumps(doc))
    with pytest.raises(ConfigError, match=r"3\.json: .*first segment's mode"):
        load_trial_config(path)
    doc["env_params"]["start_mode"] = "y"
    path.write_text(json.dumps(doc))
    config = load_trial_config(path)
    assert (config.index, config.condition, config.trial.turn_corner, config.trial.start_direction) == (3, "corrective", 3, "x")
    path.write_text("{")
    with pytest.raises(ConfigError, match="cannot read"):
        load_trial_config(path)


@pytest.mark.fixtures
@needs_pack
def test_every_study_trial_has_five_mode_switches_and_ten_steps() -> None:
    configs = trial_configs(PACK)
    assert [c.index for c in configs] == list(range(36))
    graph = build_graph([c.trial for c in configs])
    for i, config in enumerate(configs):
        assert graph.optimal_mode_switches(i) == 5, config.path
        assert graph.optimal_steps(i) == 10, config.path
    assert {c.condition for c in configs} == {"filter", "corrective", "none"}


def _rows(path: Path) -> Iterator[dict[str, str]]:
    with gzip.open(path, "rt", newline="") as f:
        yield from csv.DictReader(f)


@pytest.mark.fixtures
@needs_pack
def test_greedy_optimal_action_matches_the_studys_logged_optimal_action() -> None:
    """Every ``optimal_a`` the study logged equals our greedy action in the robot's logged discrete state.

    The robot state and the inference call are separate topics merged by
    arrival, so the state a row sees may be one transition stale or early: the
    logged action must match the current, previous or next logged state.
    """
    configs = trial_configs(PACK)
    graph = build_graph([c.trial for c in configs])
    checked = exact = 0
    for path in sorted(PACK.glob("trials/*/*.csv.gz")):
        if "_no_assistance_" in path.name:
            continue
        idx = int(path.name.split("_")[-1].split(".")[0])
        trial = configs[idx].trial
        states: list[int] = []
        pending: list[str] = []
        for row in _rows(path):
            if row["discrete_location"]:
                oriented = abs(float(row["discrete_orientation"]) - trial.goal_orientation) < 1e-3
                s = graph.state_index(idx, int(row["discrete_location"][1:]), oriented, row["robot_state_mode"])
                if not states or states[-1] != s:
                    for logged in pending:  # rows logged in the previous state: judge with its neighbours
                        checked += 1
                        exact += logged == _name(graph, states[-1])
                        assert logged in {_name(graph, x) for x in (*states[-2:], s)}, (path.name, logged)
                    pending = []
                    states.append(s)
            if row.get("optimal_a") and states:
                pending.append(row["optimal_a"])
        for logged in pending:
            checked += 1
            exact += logged == _name(graph, states[-1])
            assert logged in {_name(graph, x) for x in states[-2:]}, (path.name, logged)
    assert checked > 100_000
    assert exact / checked > 0.999


def _name(graph: TaskGraph, state: int) -> str:
    a = int(graph.optimal_action[state])
    return POINT_ROBOT.actions[a] if a >= 0 else ""
