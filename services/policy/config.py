"""``[services.policy]``: the assistance plugin in force, ε, the safety options and the timeouts of deciding."""

from __future__ import annotations

from typing import Annotated

import msgspec

from teleassist.model.assistance import DEFAULT_EPSILON
from teleassist.runtime.config import InputAge, Probability, ServiceConfig
from teleassist.services.freshness import MAX_INPUT_AGE_S
from teleassist.services.inference.config import Form


class PolicyConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """An assistance plugin with ε, switchable per trial by AssistanceControl messages."""

    policy: str = "none"
    """The assistance plugin in force until an AssistanceControl names another."""
    epsilon: Probability = DEFAULT_EPSILON
    """Entropy threshold ε until an AssistanceControl sets another."""
    form: Form = "known_goal"
    """Which inference form to decide on."""
    interface: str = "sip_and_puff"
    """The interface plugin (its Φ and control mapping)."""
    name: str = ""
    """Interface instance to serve; "" = the plugin name."""
    same_channel: bool = False
    """Safety: never correct across the interface's channels (sip/puff polarity); block instead."""
    no_motion_to_switch: bool = False
    """Safety: never turn a motion command into a mode switch; block instead."""
    max_per_event: Annotated[int, msgspec.Meta(ge=0)] | None = None
    """Safety: at most this many interventions per blow or press."""
    inference_timeout_s: Annotated[float, msgspec.Meta(gt=0.0, le=10.0)] = 0.05
    """Wall clock: a measured command whose inference has not arrived after this long becomes no command, seconds."""
    lockstep_timeout_s: Annotated[float, msgspec.Meta(gt=0.0, le=600.0)] = 5.0
    """Lock-step: how long to wait for an inference, robot state or trial setting before giving up (no command), seconds."""
    max_input_age_s: InputAge = MAX_INPUT_AGE_S
    """Wall clock: a measured action older than this (since its raw sample) is not decided: the first of a run becomes no command, the rest are shed (counted), seconds."""
