"""The joystick interface: two axes and two buttons.

Φ is Right, Left, Forward, Back, Button 1, Button 2. With the ``1d`` mode set
(the point robot) x mode uses Right/Left, y mode Forward/Back, θ mode Left
(counter-clockwise, +θ) / Right, and the buttons switch mode (1: x→y→θ, 2:
back), one switch per press. The ``xy_t`` mode set drives
:data:`XY_THETA_ROBOT`: a planar mode and a rotation mode, with the stick's
second axis idle in θ.
"""

from __future__ import annotations

from collections.abc import Sequence

from teleassist.model.vocabulary import POINT_ROBOT, ControlMapping, InterfaceSpec, TaskSpec
from teleassist.plugins import (
    CalibrationRecipe,
    DeviceBackend,
    DeviceState,
    Example,
    InterfacePlugin,
    InterfaceTraits,
    MotionParadigm,
    all_backends,
    paradigm,
    standard_recipe,
    unknown_task,
)
from teleassist.plugins.joystick.config import JoystickConfig
from teleassist.plugins.joystick.discretiser import JoystickDiscretiser, deadzone, direction
from teleassist.plugins.joystick.generative import JoystickPerson
from teleassist.plugins.joystick.keyboard import JoystickKeyboard
from teleassist.schemas import JoystickSample

__all__ = [
    "INTERFACE",
    "JOYSTICK",
    "XY_THETA_ROBOT",
    "Joystick",
    "JoystickConfig",
    "JoystickDiscretiser",
    "JoystickKeyboard",
    "JoystickPerson",
    "deadzone",
    "direction",
]

JOYSTICK = InterfaceSpec(
    "joystick",
    ("Right", "Left", "Forward", "Back", "Button 1", "Button 2"),
    channels=("x+", "x-", "y+", "y-", "button 1", "button 2"),
)
"""Φ of the joystick; each stick direction and each button is its own physical side (channel)."""

XY_THETA_ROBOT = TaskSpec(
    "point_robot_xy_t",
    actions=("move_p", "move_n", "move_p2", "move_n2", "mode_r", "mode_l"),
    modes=("xy", "t"),
    mode_switches=("mode_r", "mode_l"),
)
"""The point robot with a planar mode (move_p/n along x, move_p2/n2 along y) and a rotation mode (move_p = +θ; the second axis is idle)."""

_MOTION = {"Right", "Left", "Forward", "Back"}


def _mapping(task: TaskSpec) -> ControlMapping:
    switch = {"mode_r": "Button 1", "mode_l": "Button 2"}
    if task == POINT_ROBOT:
        return ControlMapping(
            JOYSTICK,
            task,
            {
                "x": {"move_p": "Right", "move_n": "Left", **switch},
                "y": {"move_p": "Forward", "move_n": "Back", **switch},
                "t": {"move_p": "Left", "move_n": "Right", **switch},
            },
        )
    if task == XY_THETA_ROBOT:
        return ControlMapping(
            JOYSTICK,
            task,
            {
                "xy": {"move_p": "Right", "move_n": "Left", "move_p2": "Forward", "move_n2": "Back", **switch},
                "t": {"move_p": "Left", "move_n": "Right", "move_p2": "Forward", "move_n2": "Back", **switch},
            },
        )
    raise unknown_task("joystick", task, (POINT_ROBOT, XY_THETA_ROBOT))


class Joystick(InterfacePlugin):
    name = "joystick"
    spec = JOYSTICK
    config_type = JoystickConfig
    raw_type = JoystickSample
    tasks = (POINT_ROBOT, XY_THETA_ROBOT)

    def task(self, *, config: JoystickConfig) -> TaskSpec:
        """The task the configured mode set drives."""
        return POINT_ROBOT if config.mode_set == "1d" else XY_THETA_ROBOT

    def default_mapping(self, *, task: TaskSpec) -> ControlMapping:
        return _mapping(task)

    def discretiser(self, *, config: JoystickConfig, instance: str) -> JoystickDiscretiser:
        return JoystickDiscretiser(config, instance=instance)

    def traits(self) -> InterfaceTraits:
        return InterfaceTraits.from_spec(JOYSTICK, switches=frozenset({"Button 1", "Button 2"}), proportional=frozenset(_MOTION))

    def backends(self) -> Sequence[DeviceBackend]:
        return all_backends()

    def from_device(self, state: DeviceState, *, instance: str, config: JoystickConfig) -> JoystickSample:
        """Pick the configured axes and buttons; a lost device reads as centred with no button (stop)."""

        def axis(i: int) -> float:
            return max(-1.0, min(1.0, state.axes[i])) if state.connected and i < len(state.axes) else 0.0

        def button(i: int) -> int:
            return 1 if state.connected and i < len(state.buttons) and state.buttons[i] else 0

        x, y = axis(config.device_axes[0]), axis(config.device_axes[1])
        return JoystickSample(
            interface=instance,
            device=state.device,
            axes=[x, -y if config.invert_y else y],
            buttons=[button(config.device_buttons[0]), button(config.device_buttons[1])],
            t_ns=state.t_ns,
            origin_ns=state.t_ns,
        )

    def keyboard(self, *, instance: str) -> JoystickKeyboard:
        return JoystickKeyboard(instance=instance)

    def calibration(self, *, task: TaskSpec) -> CalibrationRecipe:
        return standard_recipe(self.default_mapping(task=task), phase2_window_s=4.0)

    def motion(self, *, config: JoystickConfig, mapping: ControlMapping | None = None) -> MotionParadigm:
        return paradigm(
            config.paradigm,
            mapping=mapping or _mapping(self.task(config=config)),
            latch_s=config.latch_s,
            max_silence_s=config.max_silence_s,
        )

    def generative(self, *, config: JoystickConfig, instance: str, impairment: float) -> JoystickPerson:
        return JoystickPerson(config, instance=instance, impairment=impairment)

    def examples(self, *, instance: str) -> Sequence[Example]:
        def s(ms: int, x: float, y: float, b1: int = 0, b2: int = 0) -> JoystickSample:
            return JoystickSample(interface=instance, axes=[x, y], buttons=[b1, b2], origin_ns=ms * 1_000_000)

        return [
            Example("push right then back to centre", [s(0, 0.0, 0.0), s(10, 0.5, 0.1), s(20, 0.9, 0.0), s(30, 0.02, 0.0)], ["Right"]),
            Example("inside the deadzone is centre", [s(0, 0.0, 0.0), s(10, 0.03, -0.04), s(20, 0.0, 0.0)], []),
            Example(
                "one switch per press, no motion until the stick is centred",
                [
                    s(0, 0.0, 0.0),
                    s(10, 0.0, 0.0, b1=1),
                    s(20, 0.0, 0.0, b1=1),
                    s(30, 0.0, 0.8),
                    s(40, 0.0, 0.8),
                    s(50, 0.0, 0.0),
                    s(60, 0.0, -0.7),
                    s(70, 0.0, 0.0),
                ],
                ["Button 1", "Back"],
            ),
        ]


INTERFACE = Joystick()
