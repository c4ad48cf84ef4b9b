"""Joystick configuration: deadzones, re-centring, low-pass filter, mode set and device layout."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.plugins._paradigms import DEFAULT_MAX_SILENCE_S
from teleassist.plugins.sip_and_puff.config import Paradigm, Silence

Fraction = Annotated[float, msgspec.Meta(ge=0.0, le=1.0, description="A fraction of full deflection, 0-1.")]


class JoystickConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    inner: Fraction = 0.05
    """Inner deadzone: deflections below it are centre (ROS joy's default 0.05)."""
    outer: Fraction = 1.0
    """Outer deadzone edge: deflections at or above it read as full; between, rescaled linearly from 0."""
    shape: Literal["radial", "axial"] = "radial"
    """radial: the deadzone is a circle on the (x, y) vector; axial: each axis on its own."""
    recenter: bool = True
    """Adopt the first reading as the centre if it is within ``recenter_band``, and follow slow drift inside the inner deadzone."""
    recenter_band: Fraction = 0.2
    recenter_tau_s: Annotated[float, msgspec.Meta(gt=0.0, le=600.0)] = 2.0
    """Time constant of drift following, seconds."""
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
    paradigm: Paradigm = "momentary"
    latch_s: Annotated[float, msgspec.Meta(gt=0.0, le=60.0)] = 2.0
    max_silence_s: Silence = DEFAULT_MAX_SILENCE_S
    """Every paradigm: a deflection or press whose commands stop for this long without an end stops, and stays stopped until it ends."""

    def __post_init__(self) -> None:
        if not self.inner < self.outer:
            raise ValueError(f"the inner deadzone {self.inner} must be below the outer edge {self.outer}")
        if self.recenter_band < self.inner:
            raise ValueError(f"recenter_band {self.recenter_band} must be at least the inner deadzone {self.inner}")
