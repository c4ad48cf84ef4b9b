"""Calibration and user-model messages (paper section VII-B)."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.schemas.header import Header
from teleassist.schemas.types import Count, Document, Name, NonNegative, Text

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


class SessionEvent(Header, tag="session_event", kw_only=True):
    """A study session started, resumed after a restart, or ended."""

    kind: Literal["start", "resume", "end"]
    """start, resume (after a crash or restart) or end."""
    participant: Name
    """Pseudonymous participant id (never a name)."""
    interface: Name = ""
    """Interface plugin used in this session."""
    protocol: Name = ""
    """Protocol name, e.g. argallab-2020 or demo."""
    block_order: Annotated[list[Name], msgspec.Meta(max_length=64)] = []
    """Assistance conditions in block order (counterbalanced)."""
    notes: Text = ""
    """Free-text experimenter notes (no identifying data)."""


Instrument = Literal["nasa_tlx", "nasa_tlx_weights", "likert", "ranking"]

TLX_SUBSCALES: tuple[str, ...] = ("mental", "physical", "temporal", "performance", "effort", "frustration")
"""The ``nasa_tlx`` item ids, in the order of Hart & Staveland (the study app asks them, the analysis scores them)."""


class QuestionnaireResponse(Header, tag="questionnaire", kw_only=True):
    """One completed questionnaire.

    Instruments and their items:

    * ``nasa_tlx``: items ``mental, physical, temporal, performance, effort,
      frustration``; ``values`` 0-100, ``None`` for a blank (never scored 0).
    * ``nasa_tlx_weights``: the 15 pairwise comparisons, items ``a|b``;
      ``answers`` the subscale chosen in each pair.
    * ``likert``: items are statement ids; ``values`` 1-7 (1 = strongly disagree).
    * ``ranking``: items ``preference, intuitiveness, helpfulness, difficulty``;
      ``answers`` the conditions in rank order joined by ``>``, e.g.
      ``corrective>filter>none``.
    """

    participant: Name
    """Pseudonymous participant id."""
    instrument: Instrument
    """Which questionnaire (see the class docstring)."""
    block: int = -1
    """Block the questionnaire followed (-1 = post-session)."""
    condition: Name = ""
    """Assistance condition of that block ("" = post-session)."""
    items: Annotated[list[Name], msgspec.Meta(max_length=64)]
    """Item ids, in the order asked."""
    values: Annotated[list[Annotated[float, msgspec.Meta(ge=0.0, le=100.0)] | None], msgspec.Meta(max_length=64)] = []
    """Numeric answers per item (None = left blank)."""
    answers: Annotated[list[Name], msgspec.Meta(max_length=64)] = []
    """Text answers per item (comparisons, rankings)."""
