"""Freshness of wall-clock input: how old a message is since the raw sample it descends from.

A service that falls behind (overload, a stall, a backed-up upstream) must
not work through seconds of queued input and act on it late: what is older
than its limit is shed, counted, and the robot stops (see
:data:`MAX_INPUT_AGE_S`). Lock-step input
carries simulated time and is never judged; neither is a message without an
origin.
"""

from __future__ import annotations

_NS = 1_000_000_000

MAX_INPUT_AGE_S = 0.25
"""Wall clock: input whose raw sample is older than this when a service reaches it is not acted on (stop, never a late motion).

A service that cannot keep up (overload, a stall) so sheds what queued up
instead of working through seconds of backlog; each shed message is counted.
Lock-step input carries simulated time and is never shed.
"""


def max_age_ns(max_age_s: float) -> int:
    return round(max_age_s * _NS)


def too_old(origin_ns: int, frame: int, now_ns: int, limit_ns: int) -> bool:
    """True when wall-clock input (``frame == 0``) whose raw sample was read at ``origin_ns`` is older than ``limit_ns`` at ``now_ns``."""
    return not frame and origin_ns > 0 and now_ns - origin_ns > limit_ns
