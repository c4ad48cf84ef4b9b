"""The built-in ``arm6``: a 6-DoF assistive arm's end effector in velocity mode, one axis (or pair) at a time, plus a gripper; simulated.

It is :class:`~teleassist.task.arm6_robot.ArmRobot` behind the robot contract
(kinematics in numpy, no physics engine). Its tasks are the arm's mode sets
(:mod:`teleassist.task.arm6`): one axis per mode for a sip-and-puff
(``arm6``), translation / rotation / gripper pairs for a joystick
(``arm6_pairs``) and the same pairs cycled by one switch for a head array
(``arm6_pairs_cycle``). An interface that declares one of these tasks drives
it through its own default mapping; the built-in interfaces through the
arm's default rows. A generated schedule draws reach-and-grasp trials whose
goal differs from the start on ``moving_axes`` of the six axes.
"""

from __future__ import annotations

from typing import Annotated

import msgspec
import numpy as np

from teleassist.errors import ConfigError, PluginError
from teleassist.model.vocabulary import ControlMapping, TaskSpec
from teleassist.plugins._registry import LoadedInterface
from teleassist.plugins._robot import RobotPlugin, SimulatedRobot
from teleassist.task.arm6 import AXES, DEFAULT_TIME_LIMIT_S, MODE_SETS, ArmTrial, default_mapping, draw_arm_trial
from teleassist.task.arm6_robot import ArmParams, ArmRobot

_DEFAULT = ArmParams()
MovingAxes = Annotated[int, msgspec.Meta(ge=0, le=len(AXES))]


class Arm6Config(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The arm's speeds and the trials a generated schedule draws."""

    linear_speed: Annotated[float, msgspec.Meta(gt=0.0, le=10.0)] = _DEFAULT.linear_speed
    """End-effector translation speed while a motion is held, m/s."""
    angular_speed: Annotated[float, msgspec.Meta(gt=0.0, le=10.0)] = _DEFAULT.angular_speed
    """End-effector rotation speed while a motion is held, rad/s."""
    gripper_time_s: Annotated[float, msgspec.Meta(gt=0.0, le=60.0)] = _DEFAULT.gripper_time_s
    """Seconds from open to closed at full speed."""
    moving_axes: Annotated[list[MovingAxes], msgspec.Meta(min_length=1)] = msgspec.field(default_factory=lambda: [2])
    """generated schedules: each trial's goal differs from its start on this many of the six pose axes, drawn from the list."""


class Arm6Plugin(RobotPlugin):
    time_limit_s = DEFAULT_TIME_LIMIT_S
    """Six axes and a grasp take longer than the point robot's path: 120 s."""
    name = "arm6"
    config_type = Arm6Config
    trial_type = ArmTrial

    def tasks(self) -> tuple[TaskSpec, ...]:
        return tuple(m.task for m in MODE_SETS.values())

    def mapping(self, *, interface: LoadedInterface, interface_config: msgspec.Struct) -> ControlMapping:
        for task in self.tasks():
            if task in interface.tasks:
                return interface.default_mapping(task=task, config=interface_config)
        try:
            return default_mapping(interface.spec)
        except ConfigError as exc:
            raise PluginError(f"robot 'arm6': {exc}; or declare one of the arm's tasks in the interface's tasks") from None

    def trials(self, *, config: Arm6Config, n: int, seed: int, time_limit_s: float) -> list[ArmTrial]:
        rng = np.random.default_rng([seed, 6])
        out = []
        for i in range(n):
            k = int(config.moving_axes[int(rng.integers(len(config.moving_axes)))])
            out.append(draw_arm_trial(rng, k, i, time_limit_s=time_limit_s))
        return out

    def open(self, *, config: Arm6Config, mapping: ControlMapping, dt: float) -> SimulatedRobot:
        params = ArmParams(
            linear_speed=config.linear_speed, angular_speed=config.angular_speed, gripper_time_s=config.gripper_time_s, dt=dt
        )
        return SimulatedRobot(lambda trial: ArmRobot(trial, mapping=mapping, params=params), mapping, robot=self.name)


ROBOT = Arm6Plugin()
