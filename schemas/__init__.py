"""The bus contract: every message teleassist exchanges is a msgspec Struct defined here.

Evolution rule: a message changes **only** by appending fields that have
defaults (and by bumping :data:`SCHEMA_VERSION`); a field is never removed,
renamed or retyped, and a tag never changes. New message types may be added.
``tests/test_schemas.py`` fails when the committed JSON Schema in
``schemas/json/`` or the golden bytes in ``tests/golden/`` drift from the
Structs.
"""

from teleassist.schemas.assist import AdaptationControl, AssistanceControl, AssistanceDecision, InferenceResult, Outcome, RobotCommand
from teleassist.schemas.device import GenericSample, HeadArraySample, JoystickSample, MeasuredAction, SipPuffSample
from teleassist.schemas.header import SCHEMA_VERSION, Header
from teleassist.schemas.keys import Stream
from teleassist.schemas.registry import (
    MESSAGE_TYPES,
    STREAM_TYPES,
    CalibrationMessage,
    Message,
    RawSample,
    decoder,
    encode,
    stream_of,
    tag_of,
    type_for_tag,
)
from teleassist.schemas.robot import RobotState, TrialAction, TrialControl, TrialEvent, TrialEventKind
from teleassist.schemas.study import CalibrationPrompt, CalibrationResponse, QuestionnaireResponse, SessionEvent, UserModelAnnouncement
from teleassist.schemas.system import FrameAck, Heartbeat, LatencyProbe

__all__ = [
    "MESSAGE_TYPES",
    "SCHEMA_VERSION",
    "STREAM_TYPES",
    "AdaptationControl",
    "AssistanceControl",
    "AssistanceDecision",
    "CalibrationMessage",
    "CalibrationPrompt",
    "CalibrationResponse",
    "FrameAck",
    "GenericSample",
    "HeadArraySample",
    "Header",
    "Heartbeat",
    "InferenceResult",
    "JoystickSample",
    "LatencyProbe",
    "MeasuredAction",
    "Message",
    "Outcome",
    "QuestionnaireResponse",
    "RawSample",
    "RobotCommand",
    "RobotState",
    "SessionEvent",
    "SipPuffSample",
    "Stream",
    "TrialAction",
    "TrialControl",
    "TrialEvent",
    "TrialEventKind",
    "UserModelAnnouncement",
    "decoder",
    "encode",
    "stream_of",
    "tag_of",
    "type_for_tag",
]
