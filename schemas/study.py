"""Calibration and user-model messages (paper section VII-B)."""

from __future__ import annotations

from typing import Literal

from teleassist.schemas.header import Header
from teleassist.schemas.types import Count, Document, Name, NonNegative

CalibrationPhase = Literal[1, 2]
"""1: internal model p(φi|a); 2: input distortion p(φm|φi)."""


class CalibrationPrompt(Header, tag="calibration_prompt", kw_only=True):
    """A prompt shown to the participant, or the end of its window."""

    participant: Name
    """Pseudonymous participant id."""
    interface: Name
    """Interface instance name."""
    phase: CalibrationPhase
    """1: internal model p(φi|a); 2: input distortion p(φm|φi)."""
    block: Count = 0
    """Block index within the phase."""
    prompt_id: Count
    """Unique within the participant's session; a re-queued prompt gets a new id."""
    kind: Literal["show", "end"] = "show"
    """show: the prompt appears; end: its response window closed."""
    target: Name
    """Phase 1: the task action shown (e.g. move_p); phase 2: the command to issue (e.g. Soft Puff)."""
    mode: Name = ""
    """Phase 1: the mode the action is shown in."""
    window_s: NonNegative = 5.0
    """Length of the response window, seconds."""


class CalibrationResponse(Header, tag="calibration_response", kw_only=True):
    """The participant's answer to a prompt: a chosen command (phase 1) or a labelled sample (phase 2)."""

    participant: Name
    """Pseudonymous participant id."""
    interface: Name
    """Interface instance name."""
    phase: CalibrationPhase
    """1 or 2, as in the prompt."""
    prompt_id: Count
    """The prompt answered."""
    response: Name
    """Phase 1: the command chosen; phase 2: the measured label of one sample ("" = none)."""
    rt_s: NonNegative = 0.0
    """Seconds from the prompt to this response."""
    event_id: Count = 0
    """Phase 2: blow or press id of the sample."""


class UserModelAnnouncement(Header, tag="user_model", kw_only=True):
    """A personalised user model became current for a participant and interface."""

    participant: Name
    """Pseudonymous participant id."""
    interface: Name
    """Interface plugin name the model is for."""
    version: Name
    """Version of the model in the model store."""
    digest: Name = ""
    """sha256 of model_json."""
    model_json: Document = ""
    """The model in the model store's JSON format, so a subscriber needs no shared file system."""
