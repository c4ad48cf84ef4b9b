"""One canonical example of every message, with fixed header values.

Golden-bytes tests encode these and compare with ``tests/golden/``; the JSON
Schema export embeds them as examples. Changing a value here is a deliberate
wire change and needs the golden files regenerated.
"""

from __future__ import annotations

import json

from teleassist.schemas.assist import AdaptationControl, AssistanceControl, AssistanceDecision, InferenceResult, RobotCommand
from teleassist.schemas.device import GenericSample, HeadArraySample, JoystickSample, MeasuredAction, SipPuffSample
from teleassist.schemas.header import Header
from teleassist.schemas.robot import RobotState, TrialControl, TrialEvent
from teleassist.schemas.study import CalibrationPrompt, CalibrationResponse, QuestionnaireResponse, SessionEvent, UserModelAnnouncement
from teleassist.schemas.system import FrameAck, Heartbeat, LatencyProbe

_H = dict(
    session="example",
    source="example.source",
    boot_ns=1_700_000_000_000_000_000,
    seq=7,
    t_ns=1_700_000_000_123_456_789,
    origin_ns=1_700_000_000_123_000_000,
)
_SNP = ["Hard Puff", "Hard Sip", "Soft Puff", "Soft Sip"]

EXAMPLES: tuple[Header, ...] = (
    SipPuffSample(**_H, interface="sip_and_puff", device="breeze-0", pressure=-0.21, buttons=[1, 0]),
    JoystickSample(**_H, interface="joystick", device="js0", axes=[0.5, -0.25], buttons=[0, 1]),
    HeadArraySample(**_H, interface="head_array", device="ha0", pads=[0.0, 1.0, 0.0], switch=False, signal_ok=True),
    GenericSample(**_H, interface="chin_switch", device="dev0", axes=[0.1], buttons=[1]),
    MeasuredAction(
        **_H, interface="sip_and_puff", action="Soft Puff", label="Soft Puff", event_id=12, magnitude=0.21, end=False, frame=412
    ),
    InferenceResult(
        **_H,
        interface="sip_and_puff",
        event_id=12,
        measured="Hard Puff",
        inferred="Soft Puff",
        labels=_SNP,
        posterior=[0.25, 0.0, 0.75, 0.0],
        entropy=0.405,
        mode="x",
        optimal_action="move_p",
        form="known_goal",
        model="P01/sip_and_puff/1",
        measured_seq=6,
        evidence=0.41,
    ),
    AssistanceDecision(
        **_H,
        interface="sip_and_puff",
        event_id=12,
        policy="corrective",
        epsilon=0.9,
        measured="Hard Puff",
        inferred="Soft Puff",
        entropy=0.405,
        outcome="corrected",
        output="Soft Puff",
        reason="inferred Soft Puff differs from measured Hard Puff and H=0.405 <= 0.9",
    ),
    RobotCommand(**_H, interface="sip_and_puff", event_id=12, action="Soft Puff", magnitude=1.0, end=False, outcome="corrected", frame=412),
    AssistanceControl(**_H, policy="filter", epsilon=0.8, trial_id="t3"),
    AdaptationControl(**_H, participant="p01", interface="sip_and_puff", frozen=True, reason="frozen from the console"),
    RobotState(
        **_H,
        trial_id="t3",
        x=22.5,
        y=5.0,
        theta=0.0,
        vx=3.9,
        vy=0.0,
        omega=0.0,
        mode="x",
        location="p0",
        orientation=0.0,
        moving=True,
        elapsed_s=1.25,
        frame=412,
        sim_ns=1_700_000_008_240_000_000,
        optimal_action="move_p",
        action_costs=[10.0, 12.0, 11.0, 12.0],
        time_to_next_s=1.92,
    ),
    TrialEvent(
        **_H,
        kind="end",
        trial_id="t3",
        participant="P01",
        condition="corrective",
        block=0,
        trial=13,
        config=json.dumps({"num_turns": 3}),
        time_s=21.4,
        final_distance=0.0,
        success=True,
        mode_switches=5,
        steps=10,
    ),
    TrialControl(
        **_H,
        action="start",
        trial_id="t3",
        participant="P01",
        condition="corrective",
        block=0,
        trial=13,
        config=json.dumps({"turns": 3}),
    ),
    CalibrationPrompt(
        **_H,
        participant="P01",
        interface="sip_and_puff",
        phase=1,
        block=0,
        prompt_id=3,
        kind="show",
        target="move_p",
        mode="x",
        window_s=5.0,
    ),
    CalibrationResponse(
        **_H, participant="P01", interface="sip_and_puff", phase=1, prompt_id=3, response="Soft Puff", rt_s=1.2, event_id=0
    ),
    UserModelAnnouncement(**_H, participant="P01", interface="sip_and_puff", version="1", digest="0" * 64, model_json="{}"),
    SessionEvent(
        **_H,
        kind="start",
        participant="P01",
        interface="sip_and_puff",
        protocol="argallab-2020",
        block_order=["corrective", "none", "filter"],
    ),
    QuestionnaireResponse(
        **_H,
        participant="P01",
        instrument="nasa_tlx",
        block=0,
        condition="corrective",
        items=["mental", "physical", "temporal", "performance", "effort", "frustration"],
        values=[40.0, 25.0, None, 30.0, 35.0, 10.0],
    ),
    Heartbeat(**_H, service="policy", instance="policy", state="running", pid=4242, uptime_s=12.5, interval_s=0.05),
    LatencyProbe(**_H, hop=1, payload=b"\x00\x01"),
    FrameAck(**_H, interface="sip_and_puff", frame=412, measured=3),
)
