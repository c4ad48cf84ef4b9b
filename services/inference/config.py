"""``[services.inference]``: whose model, for which interface instance, in which inference forms."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.runtime.config import InputAge, ServiceConfig
from teleassist.services.freshness import MAX_INPUT_AGE_S

Form = Literal["known_goal", "full"]
"""known_goal: a* from the robot state (the 2020 study's form); full: paper eq. 6 with p(a|s) from the state's action costs."""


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
    forms: Annotated[list[Form], msgspec.Meta(min_length=1, max_length=2)] = msgspec.field(default_factory=lambda: ["known_goal"])
    """Inference forms published for every measured command: known_goal (a* from the robot state, the 2020 study's) and/or full (paper eq. 6)."""
    beta: Annotated[float, msgspec.Meta(ge=0.0, le=1000.0)] = 1.0
    """Full form: p(a|s) = softmax(-beta · action cost) over the robot state's action costs."""
    max_input_age_s: InputAge = MAX_INPUT_AGE_S
    """Wall clock: a measured command older than this (since its raw sample) gets no inference (counted as ``stale``), seconds."""
