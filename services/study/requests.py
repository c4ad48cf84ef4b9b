"""What the browser may send (WebSocket frames and ``POST /api``), as strict msgspec Structs.

Every request is a JSON object with a ``type`` tag. Decoding is strict (no
unknown fields, bounded strings and lists, finite numbers), so malformed JSON,
a wrong type or an out-of-range value is refused at the door with msgspec's
path in the message (``Expected `int` >= 0 - at `$.prompt_id```) and nothing
changes. Requests that submit data carry a client-made ``nonce``; the session
refuses a nonce it has seen, so a replayed or double-clicked submission
counts once.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.schemas.types import Count, Name, Text

Nonce = Annotated[str, msgspec.Meta(min_length=8, max_length=64, pattern=r"^[A-Za-z0-9_-]+$")]
Seconds = Annotated[float, msgspec.Meta(ge=0.0, le=3600.0)]
Short = Annotated[str, msgspec.Meta(max_length=64)]


class _Request(msgspec.Struct, kw_only=True, forbid_unknown_fields=True, tag_field="type"):
    pass


class Key(_Request, kw_only=True, tag="key"):
    """A key went down or up on the participant page (``KeyboardEvent.key``)."""

    key: Short
    down: bool


class ReleaseKeys(_Request, kw_only=True, tag="release_keys"):
    """The page lost focus: every held key is released (a stop)."""


class Answer(_Request, kw_only=True, tag="answer"):
    """Phase 1: the interface action chosen for the prompt on screen."""

    prompt_id: Count
    response: Name
    rt_s: Seconds
    nonce: Nonce


class Submit(_Request, kw_only=True, tag="submit"):
    """A questionnaire. ``values`` for TLX and Likert (null = blank), ``answers`` for the TLX comparisons, ``orders`` for rankings."""

    instrument: Literal["nasa_tlx", "nasa_tlx_weights", "likert", "ranking"]
    block: int = -1
    values: Annotated[list[float | None], msgspec.Meta(max_length=64)] = []
    answers: Annotated[list[Short], msgspec.Meta(max_length=64)] = []
    orders: Annotated[list[Annotated[list[Short], msgspec.Meta(max_length=16)]], msgspec.Meta(max_length=16)] = []
    nonce: Nonce


class CreateParticipant(_Request, kw_only=True, tag="create_participant"):
    participant: Short
    interface: Short
    keyboard: bool = True
    order: int | None = None
    """Index of the block order (default: the participant's creation index)."""
    notes: Text = ""
    nonce: Nonce


class SelectParticipant(_Request, kw_only=True, tag="select_participant"):
    """Make an existing participant's session the active one (it resumes where it stopped)."""

    participant: Short


Step = Literal[
    "phase1",
    "phase2",
    "stop_phase2",
    "review",
    "evaluation",
    "block",
    "pause",
    "continue",
    "stop_trial",
    "rerun_trial",
    "retry_start",
    "post",
]


class Advance(_Request, kw_only=True, tag="advance"):
    """An experimenter's decision: begin or repeat a phase, start a block, pause, continue, stop or re-run a trial."""

    step: Step
    override: bool = False
    """Proceed although the proficiency check failed (the console asks first)."""
    prior: bool = False
    """Phase 2: calibrate with the population prior (a few prompts per command, then the stopping rule)."""


class Fit(_Request, kw_only=True, tag="fit"):
    counting: Literal["time-weighted", "pooled", "per-blow"] = "time-weighted"
    deadband: Literal["merge", "class", "drop"] = "merge"
    smoothing: Annotated[float, msgspec.Meta(ge=0.0, le=1.0)] = 0.01


class SaveModel(_Request, kw_only=True, tag="save_model"):
    notes: Text = ""
    nonce: Nonce


class Settings(_Request, kw_only=True, tag="settings"):
    cue: Literal["off", "visual", "sound"]


class Adaptation(_Request, kw_only=True, tag="adaptation"):
    """Freeze (or resume) the online adaptation of the participant's model in the inference service."""

    frozen: bool = True


Request = Key | ReleaseKeys | Answer | Submit | CreateParticipant | SelectParticipant | Advance | Fit | SaveModel | Settings | Adaptation
PARTICIPANT_REQUESTS = (Key, ReleaseKeys, Answer, Submit)
"""What the participant page may send; everything else needs the console."""

_decoder = msgspec.json.Decoder(Request)


class RequestError(ValueError):
    """A request that does not decode; the message says why and where."""


def decode_request(data: bytes | str) -> Request:
    if len(data) > 65536:
        raise RequestError("request too large (over 64 KiB)")
    try:
        return _decoder.decode(data)
    except msgspec.ValidationError as exc:
        raise RequestError(f"invalid request: {exc}") from None
    except msgspec.DecodeError as exc:
        raise RequestError(f"malformed JSON: {exc}") from None
