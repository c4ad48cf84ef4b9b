"""``teleassist plugins new --kind robot``: a separate, installable package for a new robot, ready to run.

The scaffold is a working simulated robot on the point robot's task (x, y,
θ, one mode at a time) without the path: it moves freely, its a* moves the
current mode's axis towards the goal or switches to the next axis still to
do. It is written only against the public door :mod:`teleassist.plugins`,
with its own entry point under ``teleassist.robots`` and a first test that
asserts it shows up in ``teleassist plugins list`` and passes the robot
contract kit. A robot author edits it from there.
"""

from __future__ import annotations

from pathlib import Path
from string import Template

from teleassist.plugins._scaffold import write_package

PYPROJECT = Template("""\
[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = "$dist"
version = "0.1.0"
description = "The $name robot for teleassist."
requires-python = ">=3.11"
dependencies = ["teleassist>=0.1"]

[project.optional-dependencies]
test = ["pytest>=8"]

# The entry point is the whole registration: teleassist's robot service finds the robot by this name.
[project.entry-points."teleassist.robots"]
$name = "$module:ROBOT"

[tool.setuptools]
package-dir = { "" = "src" }
packages = ["$module"]
""")

MODULE = Template('''\
"""The $name robot: a point in the plane with a heading, driven one axis (mode) at a time, simulated.

Everything here comes from the public door, ``teleassist.plugins``. For a
robot on hardware, keep the task and replace the body: return the puts,
tokens and subscriptions your robot needs from ``wiring``/``outbox`` and
read its state in ``receive`` (see the ``ros2`` robot).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import msgspec

from teleassist.plugins import (
    NO_INPUT,
    POINT_ROBOT,
    ControlMapping,
    RobotInput,
    RobotPlugin,
    RobotState,
    SimulatedRobot,
    TaskSpec,
    Trial,
    TrialOutcome,
    sample_trials,
)

AXES = ("x", "y", "t")
TOLERANCE = 0.1


class ${cls}Config(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    speed: float = 3.0
    """Units (or rad) per second of a full-speed motion."""


@dataclass(frozen=True)
class ${cls}State:
    pose: tuple[float, float, float]
    mode: int
    velocity: float = 0.0
    elapsed_s: float = 0.0
    switches: int = 0
    steps: int = 0
    switching_event: int = -1


class ${cls}Body:
    """One trial: the pose goes straight towards the goal on the active axis; a mode switch is one per event."""

    def __init__(self, trial: Trial, mapping: ControlMapping, config: ${cls}Config) -> None:
        self.trial, self.mapping, self.config = trial, mapping, config
        self.goal = (*trial.goal, trial.goal_orientation)

    def reset(self) -> ${cls}State:
        return ${cls}State(pose=(*self.trial.start, self.trial.start_orientation), mode=POINT_ROBOT.mode_index(self.trial.start_mode))

    def step(self, state: ${cls}State, command: RobotInput, dt: float) -> ${cls}State:
        still = replace(state, velocity=0.0, elapsed_s=state.elapsed_s + dt)
        if command.end or command.phi == NO_INPUT:
            return replace(still, switching_event=-1) if command.event_id == state.switching_event else still
        if command.event_id == state.switching_event:
            return still
        action = self.mapping.task.actions[int(self.mapping.action_of[state.mode, command.phi])]
        if action in ("mode_r", "mode_l"):
            mode = (state.mode + (1 if action == "mode_r" else -1)) % len(AXES)
            return replace(still, mode=mode, switches=state.switches + 1, steps=state.steps + 1, switching_event=command.event_id)
        sign = 1 if action == "move_p" else -1
        pose = list(state.pose)
        pose[state.mode] += sign * self.config.speed * command.speed * dt
        arrived = abs(pose[state.mode] - self.goal[state.mode]) <= TOLERANCE
        if arrived:
            pose[state.mode] = self.goal[state.mode]
        return replace(still, pose=tuple(pose), velocity=sign * self.config.speed * command.speed, steps=state.steps + arrived)

    def _done(self, state: ${cls}State) -> list[bool]:
        return [abs(p - g) <= TOLERANCE for p, g in zip(state.pose, self.goal)]

    def optimal_action(self, state: ${cls}State) -> str:
        done = self._done(state)
        if all(done):
            return ""
        if not done[state.mode]:
            return "move_p" if self.goal[state.mode] > state.pose[state.mode] else "move_n"
        return "mode_r"

    def at_goal(self, state: ${cls}State) -> bool:
        return all(self._done(state))

    def timed_out(self, state: ${cls}State) -> bool:
        return state.elapsed_s > self.trial.time_limit_s

    def outcome(self, state: ${cls}State) -> TrialOutcome:
        distance = abs(state.pose[0] - self.goal[0]) + abs(state.pose[1] - self.goal[1])
        return TrialOutcome(state.elapsed_s, distance, self.at_goal(state) and state.elapsed_s <= self.trial.time_limit_s, state.switches, state.steps)

    def message(self, state: ${cls}State, trial_id: str = "") -> RobotState:
        v = [state.velocity if state.mode == i else 0.0 for i in range(3)]
        return RobotState(
            trial_id=trial_id, x=state.pose[0], y=state.pose[1], theta=state.pose[2], vx=v[0], vy=v[1], omega=v[2],
            mode=AXES[state.mode], moving=state.velocity != 0.0, elapsed_s=state.elapsed_s, optimal_action=self.optimal_action(state),
        )

    def probe(self, asked: RobotState) -> RobotState | None:
        if asked.mode not in AXES or not all(math.isfinite(v) for v in (asked.x, asked.y, asked.theta)):
            return None
        return self.message(${cls}State(pose=(asked.x, asked.y, asked.theta), mode=AXES.index(asked.mode)), asked.trial_id)


class $cls(RobotPlugin):
    name = "$name"
    config_type = ${cls}Config
    trial_type = Trial

    def tasks(self) -> tuple[TaskSpec, ...]:
        return (POINT_ROBOT,)

    def trials(self, *, n: int, seed: int, time_limit_s: float, turns: Sequence[int]) -> list[Trial]:
        return sample_trials(seed, n, list(turns), time_limit_s=time_limit_s)

    def open(self, *, config: ${cls}Config, mapping: ControlMapping, dt: float) -> SimulatedRobot:
        return SimulatedRobot(lambda trial: ${cls}Body(trial, mapping, config), mapping, robot=self.name)


ROBOT = $cls()
''')

TEST = Template('''\
"""The first tests of the $name robot: it is installed, found, and conforms."""

from teleassist.cli import main
from teleassist.plugins.testing import RobotContract


def test_shows_up_in_plugins_list(capsys) -> None:
    assert main(["plugins", "list", "--kind", "robot"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()]
    assert ["robot", "$name", "$dist", "0.1.0", "ok"] in [row[:5] for row in rows]


class TestContract(RobotContract):
    plugin = "$name"
''')

README = Template("""\
# $dist

The `$name` robot for [teleassist](https://pypi.org/project/teleassist/), scaffolded by
`teleassist plugins new --kind robot $name`.

```
pip install -e '.[test]'
teleassist plugins list --kind robot   # shows $name
teleassist plugins check $name         # runs the robot contract kit (R1-R8)
pytest
```

and in a deployment file:

```toml
[services.simulator]
robot = "$name"
```

Edit `src/$module/__init__.py`: the task, the body (its step, a*, outcome and state message),
the trials. The contract is documented in teleassist's `plugins/README.md`.
""")


def scaffold_robot(name: str, directory: Path, *, force: bool = False) -> list[Path]:
    """Write the robot package ``teleassist-<name>`` into ``directory``; returns the files written."""
    return write_package("robot", name, directory, (PYPROJECT, MODULE, TEST, README), force=force)
