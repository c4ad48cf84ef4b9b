"""Head-array configuration: pad type, reverse method and device layout."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.plugins import MotionSettings

Fraction = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]


class HeadArrayConfig(MotionSettings, frozen=True, kw_only=True, forbid_unknown_fields=True):
    pads: Literal["switch", "proportional"] = "switch"
    """switch: a pad is on or off; proportional: its proximity sets the magnitude."""
    threshold: Fraction = 0.5
    """A pad is active strictly above this proximity (switch pads report 0 or 1; 0 is always at rest); must be > 0."""
    full: Fraction = 1.0
    """proportional: the reading that gives full magnitude; between threshold and full, rescaled from 0."""
    reverse: Literal["auto_toggle", "double_click"] = "auto_toggle"
    """auto_toggle: pressing the back pad again within ``toggle_s`` of releasing it flips the direction, after that it is forward again;
    double_click: two back-pad activations within ``double_click_s`` drive in reverse while the second is held."""
    toggle_s: Annotated[float, msgspec.Meta(ge=0.25, le=5.0)] = 2.0
    """Auto-toggle window, seconds (clinical range 0.25-5)."""
    double_click_s: Annotated[float, msgspec.Meta(ge=0.1, le=2.0)] = 0.4
    source: Literal["buttons", "axes"] = "buttons"
    """Device layout for from_device: pads on buttons 0-2 (switch pads behind a USB switch box) or axes 0-2 (proportional); the user switch is button 3."""
    axis_rest: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """source = axes: each pad axis's reading with nobody near the pad (device units, -1..1); it reads as proximity 0, +1 as 1, and
    anything below rest as 0. The default 0 is safe for pads that rest at 0 or -1 (a centred axis is never a push); set -1 to use the full travel of a pad that rests at -1."""

    def __post_init__(self) -> None:
        if not 0.0 < self.threshold < self.full:
            raise ValueError(f"threshold {self.threshold} must be above 0 (a pad at rest) and below full {self.full}")
        if not all(-1.0 <= r < 1.0 for r in self.axis_rest):
            raise ValueError(f"axis_rest {self.axis_rest} must be in [-1, 1) on every pad")
