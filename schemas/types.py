"""Constrained field types shared by the messages.

Bounds are part of the contract: a decoder built from these types rejects NaN,
infinities and out-of-range values at the door, with msgspec's path in the
error (``Expected `float` <= 1.0 - at `$.pressure```), so no service has to
re-check them before acting.
"""

from __future__ import annotations

import sys
from typing import Annotated

import msgspec

_MAX = sys.float_info.max

Finite = Annotated[float, msgspec.Meta(ge=-_MAX, le=_MAX, description="A finite float (NaN and infinities are rejected).")]
"""Any finite float."""

Signed = Annotated[float, msgspec.Meta(ge=-1.0, le=1.0, description="A normalised value in [-1, 1].")]
"""A normalised device value in [-1, 1] (sip-and-puff pressure, joystick axis)."""

Unit = Annotated[float, msgspec.Meta(ge=0.0, le=1.0, description="A value in [0, 1].")]
"""A probability, a proximity, a normalised entropy."""

NonNegative = Annotated[float, msgspec.Meta(ge=0.0, le=_MAX, description="A finite float >= 0.")]

Count = Annotated[int, msgspec.Meta(ge=0)]
"""A non-negative integer (sequence numbers, ids, counters)."""

Name = Annotated[str, msgspec.Meta(max_length=128)]
"""A short label or identifier."""

Text = Annotated[str, msgspec.Meta(max_length=4096)]
"""Free text such as a reason or an error message."""

Document = Annotated[str, msgspec.Meta(max_length=1 << 20)]
"""An embedded JSON document (a user model, a trial configuration), at most 1 MiB."""
