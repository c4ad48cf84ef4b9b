"""The head-array interface: back, left and right pads in the headrest and a user switch.

Φ is Forward, Reverse, Left, Right, Switch. For the one-axis-at-a-time
point robot the default mapping is SNP-like (domain notes §4): the back pad
moves along the active mode, forward or in reverse (like a soft puff or
sip), and the side pads switch mode (like a hard puff or sip), one switch
per activation. The user switch is left free by the default mapping (a
clinician can give it a task action in a custom mapping).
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
from teleassist.plugins.head_array.config import HeadArrayConfig
from teleassist.plugins.head_array.discretiser import HeadArrayDiscretiser
from teleassist.plugins.head_array.generative import HeadArrayPerson
from teleassist.plugins.head_array.keyboard import HeadArrayKeyboard
from teleassist.schemas import HeadArraySample

__all__ = [
    "HEAD_ARRAY",
    "INTERFACE",
    "HeadArray",
    "HeadArrayConfig",
    "HeadArrayDiscretiser",
    "HeadArrayKeyboard",
    "HeadArrayPerson",
    "proximity",
]

HEAD_ARRAY = InterfaceSpec(
    "head_array",
    ("Forward", "Reverse", "Left", "Right", "Switch"),
    channels=("back pad forward", "back pad reverse", "left pad", "right pad", "user switch"),
)
"""Φ of the head array; the back pad's two directions, each side pad and the switch are separate channels."""

SNP_LIKE = {"move_p": "Forward", "move_n": "Reverse", "mode_r": "Right", "mode_l": "Left"}


def proximity(axis: float, rest: float) -> float:
    """A pad axis reading as proximity in [0, 1]: 0 at (or below) the pad's rest reading, 1 at +1."""
    return max(0.0, min(1.0, (axis - rest) / (1.0 - rest)))


class HeadArray(InterfacePlugin):
    name = "head_array"
    spec = HEAD_ARRAY
    config_type = HeadArrayConfig
    raw_type = HeadArraySample
    tasks = (POINT_ROBOT,)

    def default_mapping(self, *, task: TaskSpec) -> ControlMapping:
        if task != POINT_ROBOT:
            raise unknown_task(self.name, task, self.tasks)
        return ControlMapping(HEAD_ARRAY, task, {mode: SNP_LIKE for mode in task.modes})

    def discretiser(self, *, config: HeadArrayConfig, instance: str) -> HeadArrayDiscretiser:
        return HeadArrayDiscretiser(config, instance=instance)

    def traits(self, *, config: HeadArrayConfig) -> InterfaceTraits:
        return InterfaceTraits.from_spec(
            HEAD_ARRAY,
            switches=frozenset({"Left", "Right", "Switch"}),
            proportional=frozenset({"Forward", "Reverse"}) if config.pads == "proportional" else frozenset(),
        )

    def backends(self) -> Sequence[DeviceBackend]:
        return all_backends()

    def from_device(self, state: DeviceState, *, instance: str, config: HeadArrayConfig) -> HeadArraySample:
        """Pads from buttons 0-2 or axes 0-2, the user switch from button 3; a lost device is a lost signal."""
        if not state.connected:
            return HeadArraySample(
                interface=instance, device=state.device, pads=[0.0, 0.0, 0.0], signal_ok=False, t_ns=state.t_ns, origin_ns=state.t_ns
            )
        if config.source == "axes":  # proximity from each pad's rest reading; an axis the device does not have is a pad at rest
            pads = [proximity(state.axes[i], config.axis_rest[i]) if i < len(state.axes) else 0.0 for i in range(3)]
        else:
            pads = [1.0 if i < len(state.buttons) and state.buttons[i] else 0.0 for i in range(3)]
        switch = len(state.buttons) > 3 and bool(state.buttons[3])
        return HeadArraySample(interface=instance, device=state.device, pads=pads, switch=switch, t_ns=state.t_ns, origin_ns=state.t_ns)

    def keyboard(self, *, instance: str) -> HeadArrayKeyboard:
        return HeadArrayKeyboard(instance=instance)

    def calibration(self, *, task: TaskSpec) -> CalibrationRecipe:
        return standard_recipe(self.default_mapping(task=task))

    def motion(self, *, config: HeadArrayConfig, mapping: ControlMapping | None = None) -> MotionParadigm:
        return paradigm(
            config.paradigm,
            mapping=mapping or self.default_mapping(task=POINT_ROBOT),
            latch_s=config.latch_s,
            lo=0.0,
            hi=1.0,
            max_silence_s=config.max_silence_s,
        )

    def generative(self, *, config: HeadArrayConfig, instance: str, impairment: float) -> HeadArrayPerson:
        return HeadArrayPerson(config, instance=instance, impairment=impairment)

    def examples(self, *, instance: str) -> Sequence[Example]:
        def s(ms: int, back: float = 0.0, left: float = 0.0, right: float = 0.0, switch: bool = False, ok: bool = True) -> HeadArraySample:
            return HeadArraySample(interface=instance, pads=[back, left, right], switch=switch, signal_ok=ok, origin_ns=ms * 1_000_000)

        return [
            Example("back pad drives forward", [s(0), s(10, back=1.0), s(20, back=1.0), s(30)], ["Forward"]),
            Example(
                "auto-toggle: a second push within 2 s reverses",
                [s(0), s(10, back=1.0), s(100), s(600, back=1.0), s(700), s(5000, back=1.0), s(5100)],
                ["Forward", "Reverse", "Forward"],
            ),
            Example(
                "side pads and the switch, one event each",
                [s(0), s(10, left=1.0), s(20), s(30, switch=True), s(40, switch=True), s(50), s(60, right=1.0), s(70)],
                ["Left", "Switch", "Right"],
            ),
            Example(
                "a lost signal stops, and nothing resumes until released",
                [s(0), s(10, back=1.0), s(20, back=1.0, ok=False), s(30, back=1.0), s(40), s(50, right=1.0), s(60)],
                ["Forward", "Right"],
            ),
        ]


INTERFACE = HeadArray()
