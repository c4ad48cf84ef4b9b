"""Bad input on every subscriber of the four services, over real Zenoh: counted, logged, never a crash, never a motion.

The services run in threads on a private bus. A forger puts hand-made bytes
on every key a service listens to: undecodable bytes, another stream's
message, NaN and out-of-range values, a header from another session,
duplicate, out-of-order and stale sequence numbers, and well-formed
messages that make no sense (an unknown action, mode or policy, a broken
model). Each must show up in the subscriber's counters, no handler may
raise, and the robot must not move.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Any

import msgspec
import pytest
import zenoh
from pipeline_helpers import Services, deployment, metric

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.model.noise import synthetic_model
from teleassist.schemas import (
    AssistanceControl,
    FrameAck,
    Heartbeat,
    InferenceResult,
    MeasuredAction,
    RobotCommand,
    RobotState,
    Stream,
    UserModelAnnouncement,
    encode,
    keys,
)
from teleassist.services.adapter.factory import store_user_model

NAN = math.nan
REASONS = ("undecodable", "invalid", "oversized", "session_mismatch")


class Forger:
    """Puts hand-made payloads on the session's keys, with headers it chooses, once the key's subscribers are matched."""

    def __init__(self, node: Node) -> None:
        self.node, self.session = node, node.session_id
        self._pubs: dict[str, Any] = {}

    def key(self, stream: Stream, name: str | None) -> str:
        return keys.key(self.session, stream, name)

    def put(self, key: str, payload: bytes) -> None:
        pub = self._pubs.get(key)
        if pub is None:
            pub = self._pubs[key] = self.node.zenoh_session.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK)
        pub.put(payload)

    def reach(self, stream: Stream, name: str | None, harmless: Any, runners: tuple[Any, ...]) -> None:
        """Send a harmless valid message until every subscriber got one: then the routes exist (a put before them would reach nobody)."""
        label = {"key_expr": keys.metric_label(self.key(stream, name))}
        before = [metric(r, "teleassist_bus_messages_received_total", label) for r in runners]
        for seq in range(100):
            self.msg(stream, name, msgspec.structs.replace(harmless), seq=seq, source="reacher")
            if wait_until(
                lambda: all(metric(r, "teleassist_bus_messages_received_total", label) > b for r, b in zip(runners, before)), 0.2
            ):
                return
        raise AssertionError(f"{stream.value}: not every subscriber was reached")

    def raw(self, stream: Stream, name: str | None, data: dict[str, Any]) -> None:
        self.put(self.key(stream, name), msgspec.msgpack.encode({"session": self.session, **data}))

    def msg(
        self, stream: Stream, name: str | None, msg: Any, *, seq: int, boot: int = 10, source: str = "forger", session: str | None = None
    ) -> None:
        msg.session, msg.source, msg.boot_ns, msg.seq = session or self.session, source, boot, seq
        msg.t_ns = msg.t_ns or time.time_ns()  # fresh, unless a test forges the age (commands older than 0.5 s are dropped)
        self.put(self.key(stream, name), encode(msg))

    def bytes(self, stream: Stream, name: str | None, payload: bytes) -> None:
        self.put(self.key(stream, name), payload)


def rejected(runner: Any, stream: Stream, name: str | None) -> float:
    label = keys.metric_label(keys.key("x", stream, name))
    return sum(metric(runner, "teleassist_bus_decode_errors_total", {"key_expr": label, "reason": r}) for r in REASONS)


def dropped(runner: Any, stream: Stream, name: str | None, verdict: str) -> float:
    return metric(
        runner, "teleassist_bus_sequence_rejected_total", {"key_expr": keys.metric_label(keys.key("x", stream, name)), "verdict": verdict}
    )


def decode_attacks(
    f: Forger, stream: Stream, name: str | None, valid: dict[str, Any], numeric: str, other: Any, out_of_range: float = 7.5
) -> int:
    """Undecodable bytes, another stream's message, NaN, infinity and an out-of-range value, another session's header: 6 rejections."""
    f.bytes(stream, name, b"\x92\xc1\xff not msgpack")
    f.msg(stream, name, other, seq=0, source="other-stream")
    for bad in (NAN, math.inf, out_of_range):
        f.raw(stream, name, {**valid, numeric: bad})
    f.raw(stream, name, {**valid, "session": "another-session"})
    return 6


def sequence_attacks(f: Forger, stream: Stream, name: str | None, first: Any, forbidden: Any) -> None:
    """A harmless first message, then ``forbidden`` as a duplicate, out of order and from an older incarnation: all three dropped."""
    f.msg(stream, name, first, seq=5, source="replayer", boot=20)
    f.msg(stream, name, msgspec.structs.replace(forbidden), seq=5, source="replayer", boot=20)
    f.msg(stream, name, msgspec.structs.replace(forbidden), seq=3, source="replayer", boot=20)
    f.msg(stream, name, msgspec.structs.replace(forbidden), seq=9, source="replayer", boot=15)


@pytest.fixture
def pipeline(tmp_path: Path, bus: BusConfig, session_id: str, services: Services) -> dict[str, Any]:
    lake = tmp_path / "lake"
    store_user_model(synthetic_model("paper", 0.1, 0.2, participant="synthetic"), lake.parent / ".teleassist" / "models")
    dep = deployment(
        bus,
        session_id,
        lake,
        {
            "inference": {},
            "policy": {"policy": "filter"},
            "simulator": {
                "clock": "wall",
                "inter_trial_s": 0.0,
                "watch": [],
                "control_every_s": 600.0,
                "schedule": {"trials_per_block": 1, "conditions": ["filter"], "time_limit_s": 3600.0},
            },
        },
    )
    runners = {name: services.start(dep, name) for name in ("inference", "policy", "simulator")}
    sim = runners["simulator"].service
    assert wait_until(lambda: sim.core.running is not None, 10.0)
    return {**runners, "start": sim.core.robot.body.reset()}


def test_every_subscriber_of_inference_policy_and_simulator_counts_bad_input_and_nothing_moves(
    pipeline: dict[str, Any], bus: BusConfig, session_id: str
) -> None:
    inference, policy, simulator = pipeline["inference"], pipeline["policy"], pipeline["simulator"]
    with Node(service="forger", session=session_id, bus=bus) as node:
        f = Forger(node)
        snp = "sip_and_puff"
        state = RobotState(trial_id="synthetic-001", x=22.5, y=5.0, theta=0.0, mode="t", optimal_action="mode_r")
        measured = MeasuredAction(interface=snp, action="Soft Sip", label="Soft Sip", event_id=1, magnitude=0.2)
        command = RobotCommand(interface=snp, event_id=1, action="Soft Sip", magnitude=1.0)
        harmless = {
            Stream.MEASURED: MeasuredAction(interface=snp, action="", label="Zero Band"),
            Stream.INFERENCE: InferenceResult(
                interface=snp, measured="Soft Sip", inferred="Soft Sip", labels=[], posterior=[], entropy=1.0, measured_seq=99_999
            ),
            Stream.STATE: state,
            Stream.CONTROL: AssistanceControl(policy="filter"),
            Stream.MODEL: UserModelAnnouncement(participant="someone-else", interface=snp, version="1"),
            Stream.COMMAND: RobotCommand(interface=snp, event_id=0, action="", end=True),
            Stream.HEARTBEAT: Heartbeat(service="reacher", instance="reacher"),
        }
        plan = [  # (runners that subscribe, stream, name, a valid map, a bounded numeric field, another stream's message, a value out of its range)
            (
                (inference, policy),
                Stream.MEASURED,
                snp,
                {"type": "measured_action", "interface": snp, "action": "Soft Sip"},
                "magnitude",
                state,
                7.5,
            ),
            (
                (policy,),
                Stream.INFERENCE,
                snp,
                {
                    "type": "inference",
                    "interface": snp,
                    "measured": "Soft Sip",
                    "inferred": "Soft Sip",
                    "labels": [],
                    "posterior": [],
                    "entropy": 0.1,
                },
                "entropy",
                measured,
                7.5,
            ),
            (
                (inference, policy),
                Stream.STATE,
                None,
                {"type": "robot_state", "x": 1.0, "y": 1.0, "theta": 0.0, "mode": "x"},
                "elapsed_s",
                command,
                -1.0,
            ),
            ((policy,), Stream.CONTROL, "assistance", {"type": "assistance_control", "policy": "corrective"}, "epsilon", state, 7.5),
            (
                (inference,),
                Stream.MODEL,
                "synthetic",
                {"type": "user_model", "participant": "synthetic", "interface": snp, "version": "9"},
                "schema_version",
                command,
                -1.0,
            ),
            ((simulator,), Stream.COMMAND, snp, {"type": "command", "interface": snp, "action": "Soft Sip"}, "magnitude", measured, 7.5),
            (
                (simulator,),
                Stream.HEARTBEAT,
                "policy",
                {"type": "heartbeat", "service": "policy", "instance": "policy"},
                "uptime_s",
                command,
                -1.0,
            ),
        ]
        for runners, stream, name, valid, numeric, other, out_of_range in plan:
            f.reach(stream, name, harmless[stream], runners)
            before = [rejected(r, stream, name) for r in runners]
            n = decode_attacks(f, stream, name, valid, numeric, other, out_of_range)
            for r, b in zip(runners, before):
                assert wait_until(lambda r=r, b=b, s=stream, k=name, n=n: rejected(r, s, k) == b + n, 10.0), (
                    f"{stream.value}: {rejected(r, stream, name) - b} of {n} counted"
                )
        f.bytes(Stream.COMMAND, snp, b"\x00" * (3 << 20))  # oversized
        assert wait_until(
            lambda: (
                metric(simulator, "teleassist_bus_decode_errors_total", {"key_expr": f"teleassist/*/command/{snp}", "reason": "oversized"})
                == 1
            ),
            10.0,
        )

        # duplicates, reordering and stale incarnations: the forbidden message would be a motion if it got through
        stop = RobotCommand(interface=snp, event_id=1, action="", end=True)
        sequence_attacks(f, Stream.COMMAND, snp, stop, command)
        sequence_attacks(f, Stream.MEASURED, snp, MeasuredAction(interface=snp, action="", label="Zero Band"), measured)
        for r, stream in ((simulator, Stream.COMMAND), (policy, Stream.MEASURED), (inference, Stream.MEASURED)):
            assert wait_until(lambda r=r, s=stream: all(dropped(r, s, snp, v) == 1 for v in ("duplicate", "out_of_order", "stale")), 10.0)

        # well-formed nonsense: an unknown action, mode, policy and a broken model
        f.msg(Stream.COMMAND, snp, RobotCommand(interface=snp, event_id=2, action="Rocket Boost"), seq=0, source="nonsense")
        assert wait_until(lambda: metric(simulator, "teleassist_simulator_commands_refused_total") >= 1, 10.0)
        f.msg(Stream.MEASURED, snp, MeasuredAction(interface=snp, action="Rocket Boost", event_id=3), seq=0, source="nonsense")
        assert wait_until(lambda: metric(policy, "teleassist_policy_blocked_total", {"reason": "unknown_action"}) == 1, 10.0)
        models = {"key_expr": "teleassist/*/model/synthetic"}
        before = metric(inference, "teleassist_bus_messages_received_total", models)
        f.msg(
            Stream.MODEL,
            "synthetic",
            UserModelAnnouncement(participant="synthetic", interface=snp, version="7", model_json='{"format": "x"}'),
            seq=0,
            source="nonsense",
        )
        assert wait_until(lambda: metric(inference, "teleassist_bus_messages_received_total", models) == before + 1, 10.0)
        controls = {"key_expr": "teleassist/*/control/assistance"}
        before = metric(policy, "teleassist_bus_messages_received_total", controls)
        f.msg(Stream.CONTROL, "assistance", AssistanceControl(policy="no_such_policy"), seq=0, source="nonsense")
        assert wait_until(
            lambda: metric(policy, "teleassist_bus_messages_received_total", controls) == before + 1, 10.0
        )  # in force before the next
        f.msg(Stream.MEASURED, snp, MeasuredAction(interface=snp, action="Soft Sip", event_id=5), seq=1, source="nonsense")
        assert wait_until(lambda: metric(policy, "teleassist_policy_blocked_total", {"reason": "unknown_policy"}) == 1, 10.0)
        replies = node.query(keys.query_key(session_id, "optimal_action"), b"\xc1 garbage", timeout_s=5.0)
        assert len(replies) == 1 and msgspec.msgpack.decode(replies[0])["type"] == "robot_state"

    for runner in (inference, policy, simulator):
        assert metric(runner, "teleassist_service_errors_total") == 0  # no handler raised
        assert not runner.node.stopping
    assert inference.service.core.model.ref == "synthetic/sip_and_puff/1"  # the broken announcement changed nothing
    core = simulator.service.core
    start = pipeline["start"]
    assert (core.robot.state.x, core.robot.state.y, core.robot.state.theta, core.robot.state.mode) == (
        start.x,
        start.y,
        start.theta,
        start.mode,
    )
    assert not core.teleop.moving and core.robot.state.mode_switches == 0


def test_the_adapters_state_subscriber_counts_bad_states_and_no_blow_comes_of_nonsense(
    tmp_path: Path, bus: BusConfig, session_id: str, services: Services
) -> None:
    adapter = services.start(deployment(bus, session_id, tmp_path / "lake", {"adapter": {}}), "adapter")
    with Node(service="forger", session=session_id, bus=bus) as node:
        f = Forger(node)
        f.reach(Stream.STATE, None, RobotState(trial_id="", x=1.0, y=1.0, theta=0.0, mode="x"), (adapter,))
        n = decode_attacks(
            f,
            Stream.STATE,
            None,
            {"type": "robot_state", "x": 1.0, "y": 1.0, "theta": 0.0, "mode": "x"},
            "elapsed_s",
            MeasuredAction(interface="a", action=""),
            -1.0,
        )
        assert wait_until(lambda: rejected(adapter, Stream.STATE, None) == n, 10.0)
        for k, (mode, a) in enumerate([("z", "move_p"), ("x", "fly"), ("x", "")], start=1):  # an unknown mode, an unknown action, the goal
            f.msg(
                Stream.STATE,
                None,
                RobotState(trial_id="t", x=1.0, y=1.0, theta=0.0, mode=mode, optimal_action=a, frame=k, sim_ns=10**18 + k * 10**9),
                seq=k,
                source="sim",
            )
        sequence_attacks(
            f,
            Stream.STATE,
            None,
            RobotState(trial_id="", x=1.0, y=1.0, theta=0.0, mode="x"),
            RobotState(trial_id="t", x=1.0, y=1.0, theta=0.0, mode="x", optimal_action="move_p", frame=9),
        )
        assert wait_until(lambda: all(dropped(adapter, Stream.STATE, None, v) == 1 for v in ("duplicate", "out_of_order", "stale")), 10.0)
    assert wait_until(
        lambda: metric(adapter, "teleassist_bus_messages_received_total", {"key_expr": "teleassist/*/state"}) >= 5, 10.0
    )  # reached, 3 nonsense, 1 first
    assert adapter.service.source.user.blows == 0 and metric(adapter, "teleassist_adapter_samples_total") == 0
    assert metric(adapter, "teleassist_service_errors_total") == 0


def test_the_lockstep_simulator_counts_bad_acks_and_only_its_own_answer_advances_a_frame(
    tmp_path: Path, bus: BusConfig, session_id: str, services: Services
) -> None:
    dep = deployment(
        bus, session_id, tmp_path / "lake", {"simulator": {"watch": [], "speed": 0.0, "lockstep_timeout_s": 600.0, "inter_trial_s": 0.0}}
    )
    simulator = services.start(dep, "simulator")  # lock-step with no upstream to wait for: it sends frame 1 and waits
    sim = simulator.service
    assert wait_until(lambda: sim.frame is not None, 10.0)
    frame = sim.frame.frame
    with Node(service="forger", session=session_id, bus=bus) as node:
        f = Forger(node)
        f.reach(Stream.SYNC, "sip_and_puff", FrameAck(interface="sip_and_puff", frame=frame + 1000), (simulator,))
        n = decode_attacks(
            f,
            Stream.SYNC,
            "sip_and_puff",
            {"type": "frame_ack", "interface": "sip_and_puff", "frame": frame},
            "measured",
            RobotCommand(interface="a", action=""),
        )
        assert wait_until(lambda: rejected(simulator, Stream.SYNC, "sip_and_puff") == n, 10.0)
        f.msg(
            Stream.SYNC, "sip_and_puff", FrameAck(interface="sip_and_puff", frame=frame + 50, measured=0), seq=0, source="acker"
        )  # a frame never sent
        f.msg(
            Stream.SYNC, "sip_and_puff", FrameAck(interface="joystick", frame=frame, measured=0), seq=1, source="acker"
        )  # another interface
        f.msg(
            Stream.COMMAND,
            "sip_and_puff",
            RobotCommand(interface="sip_and_puff", event_id=1, action="Soft Sip", frame=frame + 50),
            seq=0,
            source="cmd",
        )
        assert wait_until(lambda: metric(simulator, "teleassist_simulator_commands_refused_total") == 1, 10.0)
        assert sim.frame.frame == frame and sim.core.clock_ns == sim.frame.sim_ns  # no simulated time passed
        f.msg(
            Stream.SYNC, "sip_and_puff", FrameAck(interface="sip_and_puff", frame=frame, measured=0), seq=2, source="acker"
        )  # the real answer
        assert wait_until(lambda: sim.frame is not None and sim.frame.frame == frame + 1, 10.0)
    assert metric(simulator, "teleassist_service_errors_total") == 0
