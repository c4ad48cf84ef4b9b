"""Device-side messages: raw samples from input hardware and measured interface actions.

Raw samples are what a device backend read, already normalised but not yet
interpreted. A :class:`MeasuredAction` is the interface plugin's discretiser
output, φm in the paper: one interface-level action label per raw sample.
"""

from __future__ import annotations

from typing import Annotated

import msgspec

from teleassist.schemas.header import Header
from teleassist.schemas.types import Count, Name, Signed, Unit

_MAX_CHANNELS = 32
Axes = Annotated[list[Signed], msgspec.Meta(max_length=_MAX_CHANNELS)]
Buttons = Annotated[list[Count], msgspec.Meta(max_length=_MAX_CHANNELS)]


class SipPuffSample(Header, tag="sip_puff_sample", kw_only=True):
    """One reading of a sip-and-puff device (Origin Instruments Breeze class)."""

    interface: Name
    """Interface instance name (the last key-expression segment)."""
    device: Name = ""
    """Persistent id of the device the backend read."""
    pressure: Signed
    """Normalised pressure in [-1, 1]: sip positive, puff negative."""
    buttons: Buttons = []
    """The device's side buttons ([puff side, sip side] on the Breeze); all zero marks the end of a blow."""


class JoystickSample(Header, tag="joystick_sample", kw_only=True):
    """One reading of a joystick."""

    interface: Name
    """Interface instance name (the last key-expression segment)."""
    device: Name = ""
    """Persistent id of the device the backend read."""
    axes: Axes
    """Axis deflections in [-1, 1]: x to the right, y forward."""
    buttons: Buttons = []
    """Button states, 1 = pressed."""


class HeadArraySample(Header, tag="head_array_sample", kw_only=True):
    """One reading of a head array: three pads in the headrest and the user switch."""

    interface: Name
    """Interface instance name (the last key-expression segment)."""
    device: Name = ""
    """Persistent id of the device the backend read."""
    pads: Annotated[list[Unit], msgspec.Meta(min_length=3, max_length=3)]
    """Back, left and right pad proximities in [0, 1] (1 = touching; switch pads report 0 or 1)."""
    switch: bool = False
    """The user switch (mode change, reverse)."""
    signal_ok: bool = True
    """False when the normally-closed circuit opened: a fault that every consumer treats as stop."""


class GenericSample(Header, tag="generic_sample", kw_only=True):
    """A raw sample of an interface without a dedicated message (third-party plugins)."""

    interface: Name
    """Interface instance name (the last key-expression segment)."""
    device: Name = ""
    """Persistent id of the device the backend read."""
    axes: Axes = []
    """Continuous channels in [-1, 1]."""
    buttons: Buttons = []
    """Discrete channels, 1 = active."""


class MeasuredAction(Header, tag="measured_action", kw_only=True):
    """φm: the interface-level action the discretiser read from one raw sample."""

    interface: Name
    """Interface instance name."""
    action: Name
    """A label of the interface's Φ, or "" when the sample carries no command (zero band, deadband, end of a blow)."""
    label: Name = ""
    """The discretiser's own band name, e.g. "Soft-Hard Puff Deadband" or "Zero Band"."""
    event_id: Count = 0
    """Blow or press id: every sample of one blow or press shares it."""
    magnitude: Unit = 0.0
    """|pressure| or deflection, for proportional motion paradigms."""
    end: bool = False
    """True on the sample that ends a blow or press."""
    saturated: bool = False
    """True when the reading was at the sensor's full scale (a hard blow may be stronger than measured)."""
    frame: Count = 0
    """The lock-step frame of the robot state this input answers (see :class:`~teleassist.schemas.FrameAck`); 0 on the wall clock."""
