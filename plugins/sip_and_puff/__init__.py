"""The sip-and-puff interface (Origin Instruments Breeze class), as in the 2020 study.

Φ is Hard Puff, Hard Sip, Soft Puff, Soft Sip (canonical order). Registered
under ``teleassist.interfaces`` as ``sip_and_puff`` in teleassist's own
pyproject, through the same door as any third-party interface.
"""

from __future__ import annotations

from collections.abc import Sequence

from teleassist.model.vocabulary import POINT_ROBOT, SIP_AND_PUFF, SNP_POINT_ROBOT, ControlMapping, TaskSpec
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
from teleassist.plugins.sip_and_puff.config import SipPuffConfig, Thresholds
from teleassist.plugins.sip_and_puff.discretiser import SipPuffDiscretiser, band
from teleassist.plugins.sip_and_puff.generative import SipPuffPerson
from teleassist.plugins.sip_and_puff.keyboard import SipPuffKeyboard
from teleassist.schemas import SipPuffSample

__all__ = ["INTERFACE", "SipAndPuff", "SipPuffConfig", "SipPuffDiscretiser", "SipPuffKeyboard", "SipPuffPerson", "Thresholds", "band"]

_PHASE1_PICTURES = {
    ("x", "move_p"): "right",
    ("x", "move_n"): "left",
    ("y", "move_p"): "up",
    ("y", "move_n"): "down",
    ("t", "move_p"): "counterclockwise",
    ("t", "move_n"): "clockwise",
    ("x", "mode_r"): "mode_switch_right_1",
    ("y", "mode_r"): "mode_switch_right_2",
    ("t", "mode_r"): "mode_switch_right_3",
    ("x", "mode_l"): "mode_switch_left_1",
    ("y", "mode_l"): "mode_switch_left_2",
    ("t", "mode_l"): "mode_switch_left_3",
}
"""The study's phase-1 action pictures (fixture README §5)."""


class SipAndPuff(InterfacePlugin):
    name = "sip_and_puff"
    spec = SIP_AND_PUFF
    config_type = SipPuffConfig
    raw_type = SipPuffSample
    tasks = (POINT_ROBOT,)

    def default_mapping(self, *, task: TaskSpec) -> ControlMapping:
        if task != POINT_ROBOT:
            raise unknown_task(self.name, task, self.tasks)
        return SNP_POINT_ROBOT

    def discretiser(self, *, config: SipPuffConfig, instance: str) -> SipPuffDiscretiser:
        return SipPuffDiscretiser(config, instance=instance)

    def traits(self) -> InterfaceTraits:
        return InterfaceTraits.from_spec(
            SIP_AND_PUFF, switches=frozenset({"Hard Puff", "Hard Sip"}), proportional=frozenset({"Soft Puff", "Soft Sip"})
        )

    def backends(self) -> Sequence[DeviceBackend]:
        return all_backends()

    def from_device(self, state: DeviceState, *, instance: str) -> SipPuffSample:
        """The Breeze is a joystick: axis 0 is the pressure, buttons 0/1 are the puff/sip sides.

        The js API reports sip as negative; like ROS's joy driver, which
        recorded the study's data, the axis is negated so that sip > 0.
        A lost device reads as a release (end of blow: stop).
        """
        if not state.connected or not state.axes:
            return SipPuffSample(
                interface=instance, device=state.device, pressure=0.0, buttons=[0, 0], t_ns=state.t_ns, origin_ns=state.t_ns
            )
        buttons = [*state.buttons, 0, 0][:2]  # puff and sip sides; one the device lacks reads as released
        return SipPuffSample(
            interface=instance,
            device=state.device,
            pressure=max(-1.0, min(1.0, -state.axes[0])) + 0.0,
            buttons=buttons,
            t_ns=state.t_ns,
            origin_ns=state.t_ns,
        )

    def keyboard(self, *, config: SipPuffConfig, instance: str) -> SipPuffKeyboard:
        return SipPuffKeyboard(config, instance=instance)

    def calibration(self, *, task: TaskSpec) -> CalibrationRecipe:
        return standard_recipe(self.default_mapping(task=task), describe=_PHASE1_PICTURES, phase2_window_s=4.0)

    def motion(self, *, config: SipPuffConfig, mapping: ControlMapping | None = None) -> MotionParadigm:
        sip, puff, _ = config.normalised()
        return paradigm(
            config.paradigm,
            mapping=mapping or SNP_POINT_ROBOT,
            latch_s=config.latch_s,
            lo=min(sip.deadband, puff.deadband),
            hi=max(sip.soft, puff.soft),
            max_silence_s=config.max_silence_s,
        )

    def examples(self, *, instance: str) -> Sequence[Example]:
        return sip_puff_examples(instance)

    def generative(self, *, config: SipPuffConfig, instance: str, impairment: float) -> SipPuffPerson:
        return SipPuffPerson(config, SIP_AND_PUFF, instance=instance, impairment=impairment)


def _blow(instance: str, levels: list[float], *, t0_ms: int = 0, dt_ms: int = 4) -> list[SipPuffSample]:
    """A blow through ``levels`` (normalised pressures), then the release event."""
    side = [1, 0] if min(levels) < 0 else [0, 1]
    samples = [
        SipPuffSample(interface=instance, pressure=v, buttons=side, origin_ns=(t0_ms + i * dt_ms) * 1_000_000) for i, v in enumerate(levels)
    ]
    samples.append(SipPuffSample(interface=instance, pressure=0.0, buttons=[0, 0], origin_ns=(t0_ms + len(levels) * dt_ms) * 1_000_000))
    return samples


def _ramp(peak: float, step: float = 0.0108582) -> list[float]:
    n = int(abs(peak) / step)
    up = [round((i + 1) * step * (1 if peak > 0 else -1), 7) for i in range(n)]
    return up + up[-2::-1]


def sip_puff_examples(instance: str) -> list[Example]:
    return [
        Example("soft puff", _blow(instance, _ramp(-0.2)), ["Soft Puff"]),
        Example("hard sip passes the soft band both ways", _blow(instance, _ramp(0.8)), ["Soft Sip", "Hard Sip", "Soft Sip"]),
        Example(
            "ramp windows hide the pass through the soft band",
            _blow(instance, _ramp(0.8)),
            ["Hard Sip"],
            config=SipPuffConfig(ramp_up_ms=200.0, ramp_down_ms=200.0),
        ),
        Example("zero band and deadband carry no command", _blow(instance, [0.001, -0.001, 0.4, -0.45, 0.0]), []),
    ]


INTERFACE = SipAndPuff()
