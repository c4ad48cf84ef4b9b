"""Freshness of wall-clock input, the one rule: how old a message is since the raw sample it descends from.

A service that falls behind (overload, a stall, a backed-up upstream) must
not work through seconds of queued input and act on it late: what is older
than the limit when the inference, the policy or the simulator reaches it
is shed, counted, and the robot stops (:func:`too_old`). The age is always
measured from the raw sample (``origin_ns``, carried end to end), never
from when a hop published; the bus itself judges no age. Lock-step input
carries simulated time and is never judged; neither is a message without an
origin.

The limit is :data:`MAX_INPUT_AGE_S`, or :data:`BROWSER_MAX_INPUT_AGE_S` in a
deployment whose adapter reads the study page's keys (``source = "bus"``);
a deployment sets its own with ``max_input_age_s`` of the inference, the
policy and the simulator (:func:`limit_for` resolves it).

It relies on the wall clocks of the hosts agreeing: see deploy/README.md.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, TypeVar

import msgspec

if TYPE_CHECKING:
    from teleassist.runtime.config import DeploymentConfig

_NS = 1_000_000_000

MAX_INPUT_AGE_S = 0.25
"""Wall clock: input whose raw sample is older than this when a service reaches it is not acted on (stop, never a late motion).

A service that cannot keep up (overload, a stall) so sheds what queued up
instead of working through seconds of backlog; each shed message is counted.
Lock-step input carries simulated time and is never shed.
"""

BROWSER_MAX_INPUT_AGE_S = 0.75
"""The limit when the raw samples are the study page's keys (adapter ``source = "bus"``).

They cross a browser, a WebSocket and the study app's emulated device
clock before the adapter, which on a loaded 2-core PC leaves them a few
hundred ms old at the robot (``benchmarks/notes.md``): the default would
stop every held key. Still well under a second, so a stalled pipeline
stops the robot.
"""

C = TypeVar("C", bound=msgspec.Struct)


def browser_input(deployment: DeploymentConfig) -> bool:
    """True when an enabled adapter of the deployment reads the study page's keys."""
    return any(
        deployment.kind_of(name) == "adapter" and table.get("enabled", True) and table.get("source") == "bus"
        for name, table in deployment.services.items()
    )


def limit_for(config: C, deployment: DeploymentConfig) -> C:
    """``config`` with the deployment's limit: its own ``max_input_age_s`` if set away from the default, else the
    browser's limit in a deployment of browser input, else the default."""
    if config.max_input_age_s != MAX_INPUT_AGE_S or not browser_input(deployment):  # type: ignore[attr-defined]
        return config
    return msgspec.structs.replace(config, max_input_age_s=BROWSER_MAX_INPUT_AGE_S)  # type: ignore[call-arg]


def max_age_ns(max_age_s: float) -> int:
    return round(max_age_s * _NS)


def too_old(origin_ns: int, frame: int, now_ns: int, limit_ns: int) -> bool:
    """True when wall-clock input (``frame == 0``) whose raw sample was read at ``origin_ns`` is older than ``limit_ns`` at ``now_ns``."""
    return not frame and origin_ns > 0 and now_ns - origin_ns > limit_ns
