"""The robot contract: the built-in robots are listed and conform; a broken robot fails validation or the kit's rules by name."""

from __future__ import annotations

import json
from typing import Any

import pytest

from teleassist.cli import main
from teleassist.errors import PluginError
from teleassist.model.vocabulary import POINT_ROBOT, TaskSpec
from teleassist.plugins import PluginInfo, RobotPlugin, SimulatedRobot, load_robot, validate_robot
from teleassist.plugins.testing import RobotContract, check_robot
from teleassist.task import PointRobot

INFO = PluginInfo("robot", "broken", "tests:ROBOT", "tests", "0")


class TestPointRobot(RobotContract):
    plugin = "point_robot"


class TestArm6(RobotContract):
    plugin = "arm6"


class TestRos2(RobotContract):
    plugin = "ros2"


def test_the_built_in_robots_are_listed_with_their_package(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plugins", "list", "--kind", "robot", "--json"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert {(r["name"], r["package"], r["status"]) for r in rows} == {(n, "teleassist", "ok") for n in ("point_robot", "arm6", "ros2")}


def test_plugins_check_runs_the_robot_kit_for_a_robot(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plugins", "check", "arm6"]) == 0
    assert "arm6: 8 of 8 rules passed" in capsys.readouterr().out


def test_validation_names_every_problem() -> None:
    class Bad(RobotPlugin):
        name = "other"

        def tasks(self, *, config: Any, extra: int = 0) -> tuple[TaskSpec, ...]:
            return (POINT_ROBOT,)

    with pytest.raises(PluginError) as err:
        validate_robot(Bad(), info=INFO)
    text = str(err.value)
    assert "name attribute is 'other'" in text and "has no open() method" in text and "stray argument 'extra'" in text


class _NeverArrives:
    """A point robot whose motion never reaches a waypoint, and whose stop leaves it moving."""

    def __init__(self, trial: Any, mapping: Any) -> None:
        self.inner = PointRobot(trial, mapping=mapping)

    def __getattr__(self, name: str) -> Any:
        return getattr(self.inner, name)

    def step(self, state: Any, command: Any, dt: float) -> Any:
        import dataclasses

        after = self.inner.step(state, command, dt)
        return dataclasses.replace(after, x=state.x, y=state.y, location=state.location, vx=1.0)  # always "moving", never arriving


class Stuck(RobotPlugin):
    name = "broken"

    def tasks(self) -> tuple[TaskSpec, ...]:
        return (POINT_ROBOT,)

    def trials(self, *, n: int, seed: int, time_limit_s: float, turns: Any) -> list[Any]:
        return load_robot("point_robot").trials(n=n, seed=seed, time_limit_s=time_limit_s, turns=turns)

    def open(self, *, mapping: Any, dt: float) -> SimulatedRobot:
        return SimulatedRobot(lambda trial: _NeverArrives(trial, mapping), mapping, robot=self.name)


def test_a_robot_that_never_arrives_or_stops_fails_those_rules() -> None:
    results = {r.rule: r for r in check_robot(validate_robot(Stuck(), info=INFO))}
    assert all(results[r].ok for r in ("R1", "R2", "R3", "R4", "R8"))
    assert not results["R5"].ok and "moves without input" in results["R5"].detail
    assert not results["R6"].ok and "did not reach the goal" in results["R6"].detail
    assert not results["R7"].ok and "still moves" in results["R7"].detail
