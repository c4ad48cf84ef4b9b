"""The built-in ``point_robot``: the 2020 study's 3-DoF point robot (x, y, θ, one mode at a time), simulated.

It is :class:`~teleassist.task.PointRobot` behind the robot contract: the
task is :data:`~teleassist.model.vocabulary.POINT_ROBOT`, an interface drives
it through its own default mapping onto that task, and a generated schedule
draws its trials with :func:`teleassist.task.sample_trials`. Its behaviour is
the simulator's before robots were plugins, byte for byte.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated

import msgspec

from teleassist.model.vocabulary import POINT_ROBOT, ControlMapping, TaskSpec
from teleassist.plugins._robot import RobotPlugin, SimulatedRobot
from teleassist.task import DynamicsParams, PointRobot, Trial, sample_trials

_DEFAULT = DynamicsParams()


class PointRobotConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The point robot's speeds (the 2020 study's)."""

    linear_speed: Annotated[float, msgspec.Meta(gt=0.0, le=100.0)] = _DEFAULT.linear_speed
    """Translation speed while a motion command is held, world units/s."""
    angular_speed: Annotated[float, msgspec.Meta(gt=0.0, le=100.0)] = _DEFAULT.angular_speed
    """Rotation speed while a motion command is held, rad/s."""


class PointRobotPlugin(RobotPlugin):
    name = "point_robot"
    config_type = PointRobotConfig
    trial_type = Trial

    def tasks(self) -> tuple[TaskSpec, ...]:
        return (POINT_ROBOT,)

    def trials(self, *, n: int, seed: int, time_limit_s: float, turns: Sequence[int]) -> list[Trial]:
        return sample_trials(seed, n, list(turns), time_limit_s=time_limit_s)

    def open(self, *, config: PointRobotConfig, mapping: ControlMapping, dt: float) -> SimulatedRobot:
        params = DynamicsParams(linear_speed=config.linear_speed, angular_speed=config.angular_speed, dt=dt)
        return SimulatedRobot(lambda trial: PointRobot(trial, mapping=mapping, params=params), mapping, robot=self.name)


ROBOT = PointRobotPlugin()
