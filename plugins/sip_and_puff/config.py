"""Sip-and-puff configuration: bands per polarity, units, ramp windows and the motion paradigm.

The defaults are the 2020 study's (fixture README §2, domain notes §3): on
|v| of the normalised pressure, Zero Band < 0.002 <= Soft <= 0.3 <
Soft-Hard Deadband <= 0.5 < Hard, the same for sip and puff, no ramp
windows, momentary motion.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.plugins import MotionSettings

Level = Annotated[float, msgspec.Meta(ge=0.0, description="A pressure level in the configured unit (>= 0).")]
Window = Annotated[float, msgspec.Meta(ge=0.0, le=5000.0, description="A time window in ms (0-5000; clinical controllers offer 0-2000).")]

NORMALISED_FULL_SCALE = 1.0


class Thresholds(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The bands of one polarity, on |pressure| in the configured unit."""

    deadband: Level = 0.002
    """Below this: Zero Band, no command (clinical controllers call it the deadband)."""
    soft: Level = 0.3
    """deadband <= |p| <= soft: Soft Sip / Soft Puff."""
    hard: Level = 0.5
    """|p| > hard: Hard Sip / Hard Puff; soft < |p| <= hard: the Soft-Hard Deadband (no command)."""

    def __post_init__(self) -> None:
        if not self.deadband <= self.soft <= self.hard:
            raise ValueError(f"thresholds must satisfy deadband <= soft <= hard, got {self.deadband}, {self.soft}, {self.hard}")

    def scaled(self, factor: float) -> Thresholds:
        return Thresholds(deadband=self.deadband * factor, soft=self.soft * factor, hard=self.hard * factor)


class SipPuffConfig(MotionSettings, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Configuration of one sip-and-puff instance (all fields have the study's defaults)."""

    unit: Literal["normalised", "kPa", "cmH2O"] = "normalised"
    """Unit of every level below; kPa and cmH2O need ``full_scale``."""
    full_scale: Annotated[float, msgspec.Meta(gt=0.0)] | None = None
    """The pressure that reads as |v| = 1, in ``unit`` (e.g. 3.5 kPa)."""
    sip: Thresholds = msgspec.field(default_factory=Thresholds)
    puff: Thresholds = msgspec.field(default_factory=Thresholds)
    sip_enabled: bool = True
    """False: sips carry no command (users ask for a switch to disable one side)."""
    puff_enabled: bool = True
    ramp_up_ms: Window = 0.0
    """A soft reading becomes a command only after the pressure stayed in the soft band this long (0 = at once, the study)."""
    ramp_down_ms: Window = 0.0
    """Soft readings within this long after the last hard reading of a blow carry no command (the way down from a hard blow)."""
    end_idle_ms: Window = 0.0
    """0: a blow ends at the device's release event (buttons all 0), as in the study; > 0: also after this long in the Zero Band."""
    saturation: Level | None = None
    """|p| >= this sets the saturated flag (default: the full scale)."""
    lock_after_switch: bool = False
    """True: after the first hard reading of a blow, the rest of the blow carries no command. Off by default: the study locked in the teleoperation node, which every paradigm does too."""

    def __post_init__(self) -> None:
        if self.unit != "normalised" and self.full_scale is None:
            raise ValueError(f"unit {self.unit} needs full_scale (the pressure that reads as |v| = 1, in {self.unit})")
        full = self.full_scale_in_unit
        for side, t in (("sip", self.sip), ("puff", self.puff)):
            if t.hard > full:
                raise ValueError(f"{side}.hard = {t.hard} {self.unit} is above the full scale {full} {self.unit}")
        if self.saturation is not None and self.saturation > full:
            raise ValueError(f"saturation = {self.saturation} {self.unit} is above the full scale {full} {self.unit}")

    @property
    def full_scale_in_unit(self) -> float:
        return self.full_scale if self.full_scale is not None else NORMALISED_FULL_SCALE

    def normalised(self) -> tuple[Thresholds, Thresholds, float]:
        """(sip, puff, saturation) on the normalised |v| the device reports."""
        k = 1.0 / self.full_scale_in_unit
        sat = (self.saturation if self.saturation is not None else self.full_scale_in_unit) * k
        return self.sip.scaled(k), self.puff.scaled(k), sat
