"""The tagged union of all messages, the stream → message-type map, and the codec.

Wire format: MessagePack of a map, with the tag in the ``type`` field. Maps
(not arrays) let any struct, the header included, gain appended fields with
defaults while old readers keep working.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import Any, Union

import msgspec

from teleassist.schemas.assist import AdaptationControl, AssistanceControl, AssistanceDecision, InferenceResult, RobotCommand
from teleassist.schemas.device import GenericSample, HeadArraySample, JoystickSample, MeasuredAction, SipPuffSample
from teleassist.schemas.header import Header
from teleassist.schemas.keys import Stream
from teleassist.schemas.robot import RobotState, TrialControl, TrialEvent
from teleassist.schemas.study import CalibrationPrompt, CalibrationResponse, QuestionnaireResponse, SessionEvent, UserModelAnnouncement
from teleassist.schemas.system import FrameAck, Heartbeat, LatencyProbe

STREAM_TYPES: Mapping[Stream, tuple[type[Header], ...]] = MappingProxyType(
    {
        Stream.RAW: (SipPuffSample, JoystickSample, HeadArraySample, GenericSample),
        Stream.MEASURED: (MeasuredAction,),
        Stream.INFERENCE: (InferenceResult,),
        Stream.DECISION: (AssistanceDecision,),
        Stream.COMMAND: (RobotCommand,),
        Stream.STATE: (RobotState,),
        Stream.TRIAL: (TrialEvent,),
        Stream.CONTROL: (AssistanceControl, TrialControl, AdaptationControl),
        Stream.CALIBRATION: (CalibrationPrompt, CalibrationResponse),
        Stream.SESSION: (SessionEvent,),
        Stream.QUESTIONNAIRE: (QuestionnaireResponse,),
        Stream.MODEL: (UserModelAnnouncement,),
        Stream.HEARTBEAT: (Heartbeat,),
        Stream.PROBE: (LatencyProbe,),
        Stream.SYNC: (FrameAck,),
    }
)
"""Which messages may be published on each stream; a subscriber's decoder accepts exactly these."""

MESSAGE_TYPES: tuple[type[Header], ...] = tuple(t for types in STREAM_TYPES.values() for t in types)

Message = Union[MESSAGE_TYPES]  # type: ignore[valid-type]  # noqa: UP007 - a union of a tuple built at import
"""The tagged union of every bus message."""

RawSample = Union[STREAM_TYPES[Stream.RAW]]  # type: ignore[valid-type]  # noqa: UP007 - as above
CalibrationMessage = Union[STREAM_TYPES[Stream.CALIBRATION]]  # type: ignore[valid-type]  # noqa: UP007 - as above

_BY_TAG: Mapping[str, type[Header]] = MappingProxyType({str(t.__struct_config__.tag): t for t in MESSAGE_TYPES})


def tag_of(cls: type[Header] | Header) -> str:
    """The wire tag of a message type (``"measured_action"`` …)."""
    return str(cls.__struct_config__.tag)


def type_for_tag(tag: str) -> type[Header]:
    """The message type of a wire tag; KeyError names the unknown tag."""
    try:
        return _BY_TAG[tag]
    except KeyError:
        raise KeyError(f"unknown message type {tag!r}") from None


def stream_of(cls: type[Header] | Header) -> Stream:
    """The stream a message type is published on."""
    t = cls if isinstance(cls, type) else type(cls)
    for stream, types in STREAM_TYPES.items():
        if t in types:
            return stream
    raise KeyError(f"{t.__name__} is not a bus message")


encode: Callable[[Header], bytes] = msgspec.msgpack.Encoder().encode
"""Encode one message to its wire bytes (the encoder's own method: a wrapper would cost a Python frame per message on every hop)."""


def decoder(stream: Stream | None = None) -> msgspec.msgpack.Decoder[Any]:
    """A typed decoder for one stream (or for any message). Build it once, at start."""
    types = MESSAGE_TYPES if stream is None else STREAM_TYPES[Stream(stream)]
    return msgspec.msgpack.Decoder(Union[types] if len(types) > 1 else types[0])  # type: ignore[valid-type]  # noqa: UP007 - as above
