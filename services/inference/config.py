"""``[services.inference]``: whose model, for which interface instance, in which inference forms, and whether it adapts."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.model.adaptation import ANNOUNCE_CHANGE, FORGETTING, MAX_ENTROPY, MAX_STEP, MOTION_ONLY, SAME_CHANNEL
from teleassist.runtime.config import InputAge, Probability, ServiceConfig
from teleassist.services.freshness import MAX_INPUT_AGE_S

Form = Literal["known_goal", "full", "interface"]
"""known_goal: a* from the robot state (the 2020 study's form); full: paper eq. 6 with p(a|s) from the state's action costs;
interface: p(φi | the blow's raw samples so far) from an intent model, with no robot or task state."""

RAW_WAIT_S = 0.02
"""Interface form, wall clock: how long a measured command waits for its raw sample (below the policy's inference timeout)."""


class AdaptationConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """``[services.inference.adaptation]``: online adaptation of p(φm | φi) from the known-goal evidence (off by default)."""

    enabled: bool = False
    """Adapt this participant's model during use (the decisions' outcomes say which samples may teach it: never a corrected one)."""
    forgetting: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)] = FORGETTING
    """λ per piece of evidence (a blow)."""
    max_step: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)] = MAX_STEP
    """No update moves more than this share of a row's mass."""
    floor: Annotated[float, msgspec.Meta(ge=0.0, lt=1.0)] | None = None
    """No update takes a probability below this; None = the model's smoothing floor."""
    announce_change: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)] = ANNOUNCE_CHANGE
    """Total-variation change of a row that makes a new model version (stored and announced)."""
    max_entropy: Probability = MAX_ENTROPY
    """Gate: evidence only from known-goal posteriors with normalised entropy at most this."""
    motion_only: bool = MOTION_ONLY
    """Gate: evidence only when a* is a motion, not a mode switch."""
    same_channel: bool = SAME_CHANNEL
    """Gate: evidence only when φm is on the channel of f(a*)."""


class InferenceConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """The participant's model and the inference forms to publish."""

    participant: str = "synthetic"
    """Whose model to load from the store (and whose announcements to follow)."""
    interface: str = "sip_and_puff"
    """The interface plugin the model is for (its control mapping)."""
    name: str = ""
    """Interface instance to serve; "" = the plugin name."""
    version: Annotated[int, msgspec.Meta(ge=1)] | None = None
    """Pin a model version; None = the store's current one, then every announced one."""
    store: str = ""
    """Model store folder; "" = $TELEASSIST_MODEL_STORE, else .teleassist/models beside the lake."""
    forms: Annotated[list[Form], msgspec.Meta(min_length=1, max_length=3)] = msgspec.field(default_factory=lambda: ["known_goal"])
    """Inference forms published for every measured command: known_goal (a* from the robot state, the 2020 study's), full (paper eq. 6)
    and/or interface (from the raw samples alone; needs an intent model)."""
    intent_model: str = ""
    """Interface form: a model file (…/x.json), or a store id participant/interface[/N] (N: intent-vN); "" = the participant's current
    intent model in the store, else the pooled one."""
    raw_wait_s: Annotated[float, msgspec.Meta(gt=0.0, le=1.0)] = RAW_WAIT_S
    """Interface form, wall clock: a measured command whose raw sample has not come after this long gets no result (no command), seconds."""
    beta: Annotated[float, msgspec.Meta(ge=0.0, le=1000.0)] = 1.0
    """Full form: p(a|s) = softmax(-beta · action cost) over the robot state's action costs."""
    max_input_age_s: InputAge = MAX_INPUT_AGE_S
    """Wall clock: a measured command older than this (since its raw sample) gets no inference (counted as ``stale``), seconds."""
    adaptation: AdaptationConfig = msgspec.field(default_factory=AdaptationConfig)
    """Online adaptation of p(φm | φi) (off by default; on per participant)."""
