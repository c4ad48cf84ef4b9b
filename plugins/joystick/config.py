"""Joystick configuration: deadzones, re-centring, low-pass filter, mode set and device layout."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.plugins import MotionSettings

Fraction = Annotated[float, msgspec.Meta(ge=0.0, le=1.0, description="A fraction of full deflection, 0-1.")]


class JoystickConfig(MotionSettings, frozen=True, kw_only=True, forbid_unknown_fields=True):
    inner: Fraction = 0.05
    """Inner deadzone: deflections below it are centre (ROS joy's default 0.05)."""
    outer: Fraction = 1.0
    """Outer deadzone edge: deflections at or above it read as full; between, rescaled linearly from 0."""
    shape: Literal["radial", "axial"] = "radial"
    """radial: the deadzone is a circle on the (x, y) vector; axial: each axis on its own."""
    centre: tuple[float, float] = (0.0, 0.0)
    """The stick's rest position (x, y) in device units after filtering: the anchor of the centre estimate (measure it for a stick with a known offset)."""
    recenter: bool = True
    """Follow slow drift of the rest position while the stick is centred, at most ``recenter_rate`` per second and never beyond ``recenter_band`` of ``centre``."""
    recenter_band: Fraction = 0.2
    """How far the centre estimate may drift from ``centre``; an estimate that would leave it stops the stick until it is back at ``centre``."""
    recenter_tau_s: Annotated[float, msgspec.Meta(gt=0.0, le=600.0)] = 2.0
    """Time constant of drift following, seconds."""
    recenter_rate: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)] = 0.01
    """Cap on the speed of drift following, deflection per second: a push slower than drift is still a push."""
    lowpass_hz: Annotated[float, msgspec.Meta(ge=0.0, le=100.0)] = 0.0
    """First-order low-pass (tremor) filter cut-off, Hz; 0 = off (one study found tremor filtering did not help driving)."""
    mode_set: Literal["1d", "xy_t"] = "1d"
    """1d: one axis per mode (x, y, θ: the point robot); xy_t: a planar mode and a rotation mode (task point_robot_xy_t)."""
    device_axes: tuple[int, int] = (0, 1)
    """Device axis indices of x and y."""
    invert_y: bool = True
    """Device y is positive toward the user (js and evdev); forward is positive in the sample."""
    device_buttons: tuple[int, int] = (0, 1)
    """Device button indices of Button 1 and Button 2."""

    def __post_init__(self) -> None:
        if not self.inner < self.outer:
            raise ValueError(f"the inner deadzone {self.inner} must be below the outer edge {self.outer}")
        if self.recenter_band < self.inner:
            raise ValueError(f"recenter_band {self.recenter_band} must be at least the inner deadzone {self.inner}")
        if not all(-1.0 < v < 1.0 and v == v for v in self.centre):
            raise ValueError(f"centre {self.centre} must lie strictly inside (-1, 1) on both axes")
