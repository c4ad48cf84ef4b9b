"""The pipeline's cores without Zenoh: adapter, synthetic user, inference, policy and simulator, driven by lists of messages."""

from __future__ import annotations

import dataclasses
import itertools
import math

import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teleassist.errors import ConfigError, PluginError
from teleassist.model.assistance import Assistant
from teleassist.model.errors import ModelError
from teleassist.model.inference import InferenceTables
from teleassist.model.noise import synthetic_model
from teleassist.plugins import load_interface, play
from teleassist.plugins.assistance import FILTER
from teleassist.schemas import (
    AssistanceControl,
    InferenceResult,
    MeasuredAction,
    RobotCommand,
    RobotState,
    SipPuffSample,
    UserModelAnnouncement,
)
from teleassist.services.adapter.config import SyntheticUserConfig
from teleassist.services.adapter.core import AdapterCore
from teleassist.services.adapter.factory import synthetic_user_model
from teleassist.services.adapter.synthetic import SyntheticUserSource
from teleassist.services.inference.config import InferenceConfig
from teleassist.services.inference.core import InferenceCore
from teleassist.services.interfaces import served
from teleassist.services.policy.config import PolicyConfig
from teleassist.services.policy.core import PolicyCore
from teleassist.services.simulator.config import SimulatorConfig
from teleassist.services.simulator.core import SimulatorCore
from teleassist.services.simulator.schedule import ScheduleConfig, ScheduledTrial, build_schedule
from teleassist.synthetic import SyntheticUser
from teleassist.task import make_trial

MS = 1_000_000
SERVED = served("sip_and_puff")
SNP = SERVED.plugin
MAPPING = SERVED.mapping
MODEL = synthetic_model("paper", 0.3, 0.4, seed=3).with_ref("p/sip_and_puff/1")
MODEL_TABLES = InferenceTables.from_model(MODEL)
T0 = 1_700_000_000_000_000_000


def snp(v: float, ms: float, buttons: list[int] | None = None) -> SipPuffSample:
    return SipPuffSample(
        interface="sip_and_puff",
        pressure=v,
        buttons=([1, 0] if v < 0 else [0, 1]) if buttons is None else buttons,
        origin_ns=T0 + round(ms * MS),
    )


def state(
    frame: int = 0,
    *,
    trial: str = "t1",
    mode: str = "x",
    a: str = "move_p",
    ms: float = 0.0,
    to_next: float = 0.0,
    costs: list[float] | None = None,
) -> RobotState:
    return RobotState(
        trial_id=trial,
        x=22.5,
        y=5.0,
        theta=0.0,
        mode=mode,
        frame=frame,
        sim_ns=T0 + round(ms * MS),
        optimal_action=a,
        time_to_next_s=to_next,
        action_costs=costs or [],
    )


def measured(action: str, *, seq: int = 0, event: int = 1, frame: int = 0, end: bool = False, origin: int = T0) -> MeasuredAction:
    m = MeasuredAction(
        interface="sip_and_puff",
        action=action,
        label=action or "Zero Band",
        event_id=event,
        frame=frame,
        end=end,
        magnitude=0.2,
        origin_ns=origin,
    )
    m.seq = seq
    return m


# --- adapter ------------------------------------------------------------------------------------
def test_the_adapter_releases_a_soft_command_held_by_a_ramp_window_when_the_window_ends_in_silence() -> None:
    core = AdapterCore(SNP, SNP.config({"ramp_up_ms": 100.0}), "snp")
    first = core.step(snp(-0.1, 0.0), frame=4)
    assert [(a.label, a.action, a.frame, a.interface) for a in first] == [("Soft Puff", "", 4, "snp")]
    assert core.due(T0 + 50 * MS) == []
    released = core.due(T0 + 120 * MS, frame=5)
    assert [(a.action, a.frame, a.origin_ns) for a in released] == [("Soft Puff", 5, T0)]  # it descends from the held sample


def test_feeding_a_frame_gives_what_the_offline_player_gives() -> None:
    samples = [snp(-0.05, 0), snp(-0.2, 4), snp(-0.6, 8), snp(-0.2, 12), snp(0.0, 16, [0, 0])]
    offline = [a.label for p in play([msgspec.structs.replace(s) for s in samples], SNP.discretiser(instance="x")) for a in p.actions]
    live = AdapterCore(SNP, SNP.config(), "x").feed(samples, until_ns=T0 + 20 * MS, frame=1)
    assert [a.label for a in live] == offline == ["Soft Puff", "Soft Puff", "Hard Puff", "Soft Puff", "Zero Band", "input stopped"]


# --- synthetic user ---------------------------------------------------------------------------------
def user(eta_ui: float = 0.0, eta_um: float = 0.0, seed: int = 7, interface: str = "sip_and_puff", **cfg: object) -> SyntheticUserSource:
    config = SyntheticUserConfig(eta_ui=eta_ui, eta_um=eta_um, seed=seed, attempts=40, **cfg)  # type: ignore[arg-type]
    it = served(interface)
    model = synthetic_user_model(config, it)
    return SyntheticUserSource.from_config(SyntheticUser.from_model(model, mapping=it.mapping), it.plugin, it.config, interface, config)


def frames(source: SyntheticUserSource, n: int, **st: object) -> list[list[SipPuffSample]]:
    return [source.respond(state(k + 1, ms=20.0 * k, **st)) for k in range(n)]  # type: ignore[arg-type]


def test_the_synthetic_user_waits_for_a_trial_and_a_reaction_pause_then_blows() -> None:
    u = user(pause_s=(0.3, 0.3))
    assert frames(u, 30, trial="") == [[]] * 30 and u.blows == 0
    out = [u.respond(state(k, ms=20.0 * k)) for k in range(1, 40)]
    first = next(k for k, batch in enumerate(out, 1) if batch)
    assert u.blows == 1
    assert out[first - 1][0].origin_ns >= T0 + 300 * MS  # nothing before the pause after the trial appeared
    assert all(s.origin_ns < T0 + 20 * MS * k for k, batch in enumerate(out, 1) for s in batch)  # each frame hands over its past


def test_the_same_seed_gives_the_same_samples_and_another_seed_others() -> None:
    a, b, c = (frames(user(0.3, 0.3, seed=s), 400, to_next=0.5) for s in (1, 1, 2))
    flat = lambda fs: [(s.origin_ns, s.pressure) for f in fs for s in f]  # noqa: E731
    assert flat(a) == flat(b) and flat(a) != flat(c)


def test_a_motion_blow_is_held_until_the_robot_should_reach_the_next_waypoint() -> None:
    u = user(overshoot_s=(0.1, 0.2), pause_s=(0.0, 0.0))
    u.respond(state(1, to_next=1.0))
    samples = u.due(T0 + 10 * 10**9)
    assert (
        1.1 <= (samples[-1].origin_ns - samples[0].origin_ns) / 1e9 <= 1.2 + 0.9 + 0.9 + 0.04
    )  # hold + the longest rise and fall + stop lag
    actions = {a.action for p in play(samples, SNP.discretiser()) for a in p.actions} - {""}
    assert actions == {"Soft Puff"}  # the exact user's f(x, move_p)


def test_no_blow_at_the_goal_or_on_a_state_the_user_cannot_read() -> None:
    u = user(pause_s=(0.0, 0.0))
    assert [u.respond(state(k, a="", ms=20.0 * k)) for k in range(1, 20)] == [[]] * 19
    u.respond(state(20, mode="z", ms=400.0))
    assert u.blows == 0


@pytest.mark.parametrize(("interface", "first"), [("joystick", "Right"), ("head_array", "Forward")])
def test_every_builtin_interface_is_driven_through_its_generative_model(interface: str, first: str) -> None:
    u = user(interface=interface, overshoot_s=(0.1, 0.1), pause_s=(0.0, 0.0))
    u.respond(state(1, to_next=0.5))  # x mode, a* = move_p: Right on a joystick, Forward (the back pad) on a head array
    samples = u.due(T0 + 10 * 10**9)
    plugin = load_interface(interface)
    assert samples and all(type(x) is plugin.raw_type for x in samples)
    actions = [a.action for p in play(samples, plugin.discretiser()) for a in p.actions if a.action]
    assert set(actions) == {first} and (samples[-1].origin_ns - samples[0].origin_ns) / 1e9 >= 0.6  # held to the waypoint, plus overshoot


def test_the_stored_model_is_the_interfaces_own_distortion_and_noise_distorts_when_asked() -> None:
    own = synthetic_user_model(SyntheticUserConfig(eta_um=0.7, attempts=40), served("joystick"))
    p = own.p_um_given_ui
    assert own.metadata.method.endswith("+interface:joystick") and own.metadata.options["distortion"] == "interface"
    right, forward, button = (own.mapping.interface.index(a) for a in ("Right", "Forward", "Button 1"))
    assert p[right, forward] > p[right, button]  # a stick drifts toward a neighbouring direction, never into a button
    noisy = synthetic_user_model(SyntheticUserConfig(eta_um=0.7, distortion="noise"), served("joystick"))
    assert noisy.metadata.method == "synthetic:paper" and np.allclose(np.diag(noisy.p_um_given_ui), 0.3 + 0.7 / 6)


def test_an_interface_without_a_generative_model_cannot_be_driven() -> None:
    from teleassist.services.adapter.synthetic import person

    class Mute:
        def generative(self, **_: object) -> None:
            return None

        name = "mute"

    with pytest.raises(ConfigError, match=r"interface .mute. has no generative model .* so the synthetic participant cannot drive it"):
        person(Mute(), None, "mute", SyntheticUserConfig())  # type: ignore[arg-type]


# --- inference --------------------------------------------------------------------------------------
def inference(forms: tuple[str, ...] = ("known_goal",)) -> InferenceCore:
    core = InferenceCore(InferenceConfig(forms=list(forms), participant="p"))
    core.set_model(MODEL)
    return core


def test_in_lockstep_a_measured_action_waits_for_its_frames_state_and_uses_that_mode() -> None:
    core = InferenceCore(InferenceConfig(participant="p"))
    assert core.on_measured(measured("Soft Puff", seq=5, frame=3), 5) == []
    assert core.on_state(state(3, mode="y", a="mode_r")) == []  # no model yet
    core.on_state(state(2, mode="t"))
    [r] = core.set_model(MODEL)
    expected = MODEL_TABLES.known_goal("y", "mode_r", "Soft Puff")
    assert (r.mode, r.optimal_action, r.measured_seq, r.inferred, r.entropy) == (
        "y",
        "mode_r",
        5,
        expected.inferred,
        pytest.approx(expected.entropy),
    )


def test_on_the_wall_clock_the_latest_state_is_used_and_nothing_comes_without_model_or_state() -> None:
    bare = InferenceCore(InferenceConfig(participant="p"))
    assert bare.on_measured(measured("Soft Puff"), 0) == [] and bare.dropped == {"no_model": 1}
    core = inference()
    assert core.on_measured(measured("Soft Puff"), 0) == [] and core.dropped == {"no_state": 1}
    core.on_state(state(mode="x"))
    core.on_state(state(mode="t", a="move_n"))  # the mode when the inference runs, not at the sample (the study's)
    [r] = core.on_measured(measured("Soft Puff", seq=9), 9)
    assert (r.mode, r.optimal_action, r.measured_seq, r.form) == ("t", "move_n", 9, "known_goal")
    assert core.on_measured(measured(""), 10) == []  # no command, nothing to infer


def test_at_the_goal_the_result_says_there_is_no_optimal_action() -> None:
    core = inference()
    core.on_state(state(a=""))
    [r] = core.on_measured(measured("Hard Puff"), 1)
    assert (r.inferred, r.optimal_action, r.posterior, r.evidence) == ("", "", [], 0.0)


def test_the_full_form_uses_a_softmax_over_the_states_action_costs() -> None:
    core = inference(("known_goal", "full"))
    core.on_state(state(mode="x", a="mode_r", costs=[9.0, 9.0, 2.0, 4.0]))
    kg, full = core.on_measured(measured("Soft Puff"), 1)
    assert (kg.form, full.form, full.optimal_action) == ("known_goal", "full", "")
    expected = MODEL_TABLES.full("x", "Soft Puff", np.exp(-np.array([7.0, 7.0, 0.0, 2.0])) / np.exp(-np.array([7.0, 7.0, 0.0, 2.0])).sum())
    assert full.inferred == expected.inferred and full.entropy == pytest.approx(expected.entropy)


def test_announcements_switch_the_model_only_for_the_participant() -> None:
    core = inference()
    other = synthetic_model("paper", 0.0, 0.0, participant="q")
    assert (
        core.on_announcement(
            UserModelAnnouncement(participant="q", interface="sip_and_puff", version="1", model_json=other.to_json().decode())
        )
        == []
    )
    assert core.model is MODEL
    mine = synthetic_model("paper", 0.0, 0.0, participant="p")
    core.on_announcement(UserModelAnnouncement(participant="p", interface="sip_and_puff", version="2", model_json=mine.to_json().decode()))
    assert core.model is not None and core.model.ref == "p/sip_and_puff/2"
    with pytest.raises(ModelError):
        core.on_announcement(
            UserModelAnnouncement(participant="p", interface="sip_and_puff", version="3", model_json='{"format": "teleassist.user_model"}')
        )
    assert core.model.ref == "p/sip_and_puff/2"


# --- policy -------------------------------------------------------------------------------------------
def policy(name: str = "filter", **kw: object) -> PolicyCore:
    return PolicyCore(PolicyConfig(policy=name, epsilon=0.9, **kw), mapping=MAPPING)  # type: ignore[arg-type]


def result(m: MeasuredAction, mode: str = "x", a: str = "move_p") -> InferenceResult:
    return MODEL_TABLES.known_goal(mode, a, m.action).to_message(
        interface=m.interface, event_id=m.event_id, measured_seq=m.seq, origin_ns=m.origin_ns
    )


def test_none_passes_measured_commands_without_inference_and_no_command_as_no_command() -> None:
    core = policy("none")
    [(d, c)] = core.on_measured(measured("Hard Puff", seq=0), seq=0, boot_ns=1, now_ns=0)
    assert d is not None and (d.outcome, d.output, c.action, c.outcome) == ("passed", "Hard Puff", "Hard Puff", "passed")
    [(d, c)] = core.on_measured(measured("", seq=1, end=True), seq=1, boot_ns=1, now_ns=0)
    assert d is None and (c.action, c.end, c.magnitude) == ("", True, 0.0)


@pytest.mark.parametrize(("mode", "a", "phi"), list(itertools.product(("x", "t"), ("move_p", "mode_l"), ("Soft Puff", "Hard Sip"))))
def test_filter_waits_for_the_inference_and_decides_as_the_tabulated_assistant(mode: str, a: str, phi: str) -> None:
    core = policy("filter")
    m = measured(phi, seq=4)
    assert core.on_measured(m, seq=4, boot_ns=1, now_ns=0) == []
    [(d, c)] = core.on_inference(result(m, mode, a), now_ns=1000)
    want = Assistant(MODEL, FILTER).decide(mode, a, phi)
    assert (d.outcome, d.output, d.reason) == (want.outcome, want.output, want.reason)
    assert (c.action, c.outcome, c.origin_ns) == (want.output, want.outcome, m.origin_ns)


def test_a_late_inference_means_no_command_and_the_order_of_commands_is_kept() -> None:
    core = policy("filter", inference_timeout_s=0.05)
    first, second = measured("Soft Puff", seq=0), measured("", seq=1, end=True)
    assert core.on_measured(first, seq=0, boot_ns=1, now_ns=0) == []
    assert core.on_measured(second, seq=1, boot_ns=1, now_ns=10 * MS) == []  # held behind the first
    assert core.drain(49 * MS) == []
    (d1, c1), (d2, c2) = core.drain(50 * MS)
    assert d1 is not None and (c1.action, c1.outcome) == ("", "filtered") and d1.reason == "no inference within 50 ms: no command (safety)"
    assert d2 is None and c2.end and core.blocked == {"no_inference": 1}
    assert core.on_inference(result(first), now_ns=60 * MS) == []  # too late: nothing more comes of it


def test_an_inference_that_answers_another_measurement_is_not_taken() -> None:
    core = policy("corrective", inference_timeout_s=0.05)
    m = measured("Soft Puff", seq=2)
    core.on_measured(m, seq=2, boot_ns=1, now_ns=0)
    assert core.on_inference(result(measured("Soft Sip", seq=2)), now_ns=0) == [] and core.mismatched == 1
    [(d, c)] = core.drain(60 * MS)
    assert c.action == "" and d.reason == "no inference within 50 ms: no command (safety)"


def test_each_result_is_judged_on_what_it_says_though_verdicts_are_cached() -> None:
    """A result like a judged one but for its labels or posterior gets its own verdict, never the cached one."""
    core = policy("filter")

    def decide(seq: int, **change: object) -> tuple[object, RobotCommand]:
        m = measured("Soft Puff", seq=seq)
        core.on_measured(m, seq=seq, boot_ns=1, now_ns=0)
        [(d, c)] = core.on_inference(msgspec.structs.replace(result(m), **change), now_ns=0)
        return d, c

    good = result(measured("Soft Puff"))
    d, c = decide(0)
    assert (d.outcome, c.action) == ("passed", "Soft Puff")  # type: ignore[attr-defined]
    d, c = decide(1, labels=list(reversed(good.labels)))  # all else as the judged one: a verdict keyed without labels would pass it
    assert c.action == "" and d.reason == "nothing could be inferred from this measured action: no command (safety)"  # type: ignore[attr-defined]
    sure = [0.97 if label == "Hard Puff" else 0.01 for label in good.labels]
    d, c = decide(2, inferred="Hard Puff", posterior=sure, entropy=0.1)
    assert (d.outcome, c.action) == ("filtered", "")  # type: ignore[attr-defined]
    d, c = decide(3)
    assert (d.outcome, c.action) == ("passed", "Soft Puff")  # type: ignore[attr-defined]


def test_in_lockstep_the_condition_is_the_trials_own_whichever_message_comes_first() -> None:
    core = policy("none")
    m = measured("Soft Puff", seq=0, frame=7)
    assert core.on_measured(m, seq=0, boot_ns=1, now_ns=0) == []
    assert core.on_inference(result(m, "x", "mode_r"), now_ns=0) == []
    assert core.on_control(AssistanceControl(policy="filter", trial_id="t0"), now_ns=0) == []  # another trial's
    assert core.on_state(state(7, trial="t1"), now_ns=0) == []
    [(d, _c)] = core.on_control(AssistanceControl(policy="filter", trial_id="t1"), now_ns=0)
    assert d.policy == "filter" and d.outcome == Assistant(MODEL, FILTER).decide("x", "mode_r", "Soft Puff").outcome


def test_an_uninstalled_policy_blocks_and_a_bad_default_fails_at_start() -> None:
    core = policy("none")
    core.on_control(AssistanceControl(policy="correctve"), now_ns=0)
    [(d, c)] = core.on_measured(measured("Soft Puff"), seq=0, boot_ns=1, now_ns=0)
    assert c.action == "" and "correctve" in d.reason and core.blocked == {"unknown_policy": 1}
    with pytest.raises(PluginError, match="no assistance policy 'nonesuch'"):
        policy("nonesuch")


def test_a_restarted_adapter_flushes_what_waited_from_its_previous_life() -> None:
    core = policy("filter")
    core.on_measured(measured("Soft Puff", seq=3), seq=3, boot_ns=1, now_ns=0)
    out = core.on_measured(measured("", seq=0), seq=0, boot_ns=2, now_ns=0)
    assert [(c.action, d.reason if d else None) for d, c in out] == [
        ("", "the adapter restarted before this was answered: no command (safety)"),
        ("", None),
    ]


def _lockstep_inputs() -> list[tuple[str, object]]:
    msgs: list[tuple[str, object]] = [
        ("control", AssistanceControl(policy="corrective", trial_id="t1")),
        ("state", state(1, trial="t1")),
        ("state", state(2, trial="t1", mode="t", a="mode_l")),
    ]
    for seq, (phi, frame) in enumerate([("Soft Puff", 1), ("", 1), ("Hard Sip", 2), ("Soft Sip", 2)]):
        m = measured(phi, seq=seq, frame=frame, event=seq)
        msgs.append(("measured", m))
        if phi:
            mode, a = ("x", "move_p") if frame == 1 else ("t", "mode_l")
            msgs.append(("inference", result(m, mode, a)))
    return msgs


@settings(max_examples=60, deadline=None)
@given(st.permutations(range(len(_lockstep_inputs()))))
def test_in_lockstep_any_arrival_order_gives_the_same_commands(order: list[int]) -> None:
    """Each stream is ordered (one publisher each), but the streams interleave arbitrarily."""
    inputs = _lockstep_inputs()
    streams = {kind: [m for k, m in inputs if k == kind] for kind in ("control", "state", "measured", "inference")}
    arrival, cursor = [], dict.fromkeys(streams, 0)
    for i in order:  # keep each stream's own order, interleave them as the permutation says
        kind = inputs[i][0]
        arrival.append((kind, streams[kind][cursor[kind]]))
        cursor[kind] += 1
    core, out = policy("none"), []
    for kind, msg in arrival:
        if kind == "measured":
            out += core.on_measured(msg, seq=msg.seq, boot_ns=1, now_ns=0)  # type: ignore[union-attr]
        else:
            out += getattr(core, f"on_{kind}")(msg, now_ns=0)
    reference = policy("none")
    want = []
    for kind, msg in inputs:
        want += (
            reference.on_measured(msg, seq=msg.seq, boot_ns=1, now_ns=0)
            if kind == "measured"
            else getattr(reference, f"on_{kind}")(msg, now_ns=0)
        )  # type: ignore[union-attr]
    assert [(c.action, c.outcome, c.frame, d.reason if d else "") for d, c in out] == [
        (c.action, c.outcome, c.frame, d.reason if d else "") for d, c in want
    ]
    assert len(out) == 4


# --- simulator ------------------------------------------------------------------------------------------
TRIAL = make_trial(turns=3, start_mode="t")  # first segment along x, starting in mode t


def simulator(*trials: ScheduledTrial, inter_trial_s: float = 0.0, **kw: object) -> SimulatorCore:
    schedule = list(trials) or [ScheduledTrial(1, "t1", 0, "filter", TRIAL)]
    return SimulatorCore(
        SimulatorConfig(participant="p", inter_trial_s=inter_trial_s, **kw), interface=SERVED, schedule=schedule, epoch_ns=T0
    )  # type: ignore[arg-type]


def command(
    action: str, event: int, *, end: bool = False, frame: int = 0, origin: int = T0, interface: str = "sip_and_puff"
) -> RobotCommand:
    return RobotCommand(interface=interface, event_id=event, action=action, end=end, frame=frame, origin_ns=origin)


def test_the_lifecycle_sets_the_condition_waits_starts_and_ends_the_session() -> None:
    core = simulator(ScheduledTrial(1, "a", 0, "none", TRIAL), ScheduledTrial(2, "b", 1, "filter", TRIAL), inter_trial_s=0.05)
    first = core.start()
    assert [type(m).__name__ for m in first] == ["SessionEvent", "AssistanceControl"] and (first[1].policy, first[1].trial_id) == (
        "none",
        "a",
    )
    assert core.state().trial_id == "" and core.state().optimal_action == ""
    events = [e for _ in range(5) for e in core.step()]
    assert [(e.kind, e.trial_id, e.condition, e.config) for e in events] == [("start", "a", "none", TRIAL.to_json())]
    assert core.state().trial_id == "a" and core.state().optimal_action == "mode_r"  # t → x is one switch right
    run = core.running
    assert run is not None
    core.robot.state = dataclasses.replace(core.robot.state, location=4, oriented=True, x=7.5, y=15.0)  # at the goal
    final, *done = core.step()
    assert (type(final).__name__, final.trial_id, final.x, final.y) == ("RobotState", "a", 7.5, 15.0)  # the final pose reaches the lake
    assert [type(m).__name__ for m in done] == ["TrialEvent", "TrialEvent", "AssistanceControl"]
    assert (done[0].kind, done[1].kind, done[1].success, done[1].final_distance) == ("success", "end", True, 0.0)
    assert done[0].sim_ns == done[1].sim_ns == core.clock_ns > 0
    assert (done[2].trial_id, done[2].policy) == ("b", "filter")
    assert [e.kind for _ in range(6) for e in core.step()] == ["start"]
    run = core.running
    assert run is not None
    core.robot.state = dataclasses.replace(core.robot.state, elapsed_s=60.0)
    _, *last = core.step()
    assert [(type(m).__name__, m.kind) for m in last] == [("TrialEvent", "timeout"), ("TrialEvent", "end"), ("SessionEvent", "end")]
    assert core.done and not last[1].success


def test_a_repeating_schedule_comes_round_again_with_fresh_trial_ids() -> None:
    core = simulator(ScheduledTrial(1, "a", 0, "none", TRIAL), repeat=True)
    controls = [m for m in core.start() if isinstance(m, AssistanceControl)]
    for _ in range(2):
        core.step()  # the pause (0 s) ends: the trial starts
        assert core.running is not None
        core.robot.state = dataclasses.replace(core.robot.state, location=4, oriented=True, x=7.5, y=15.0)
        controls += [m for m in core.step() if isinstance(m, AssistanceControl)]
    assert [c.trial_id for c in controls] == ["a", "a.1", "a.2"] and not core.done


def test_a_held_hard_puff_switches_once_and_a_soft_puff_moves_while_held() -> None:
    core = simulator()
    core.start()
    core.step()
    for _ in range(3):
        core.apply(command("Hard Puff", 1), t_ns=T0)
        core.step()
    core.apply(command("", 1, end=True), t_ns=T0)
    assert core.state().mode == "x" and core.robot.state.mode_switches == 1
    x0 = core.state().x
    core.apply(command("Soft Sip", 2), t_ns=T0)  # move_n in mode x: towards the goal at x = 7.5
    for _ in range(10):
        core.step()
    assert core.state().x < x0  # the first segment runs from 22.5 towards 15 along x
    core.apply(command("", 2, end=True), t_ns=T0)
    core.step()
    moved = core.state().x
    core.step()
    assert core.state().x == moved and not core.teleop.moving


def test_commands_between_trials_and_a_blow_that_began_before_the_start_do_nothing() -> None:
    core = simulator(inter_trial_s=0.1)
    core.start()
    core.apply(command("Hard Puff", 5), t_ns=T0)  # during the pause before the trial
    for _ in range(12):
        core.step()
    assert core.phase == "running"
    core.apply(command("Hard Puff", 5), t_ns=T0)  # the same blow, still held after the start
    core.step()
    assert core.state().mode == "t"
    core.apply(command("", 5, end=True), t_ns=T0)
    core.apply(command("Hard Puff", 6), t_ns=T0)
    core.step()
    assert core.state().mode == "x"


@pytest.mark.parametrize("bad", [command("Rocket", 1), command("Soft Puff", 1, interface="joystick")])
def test_a_command_outside_the_interface_is_refused_and_stops_the_robot(bad: RobotCommand) -> None:
    core = simulator()
    core.start()
    core.step()
    core.apply(command("Hard Puff", 1), t_ns=T0)
    core.step()
    core.apply(command("Soft Sip", 2), t_ns=T0)
    core.step()
    assert core.teleop.moving
    assert core.apply(bad, t_ns=T0) is False
    assert not core.teleop.moving and core.teleop.rejected == 1


def test_run_frame_applies_a_command_one_frame_after_its_origin() -> None:
    core = simulator()
    core.start()
    core.step()
    core.apply(command("Hard Puff", 1), t_ns=T0)
    core.step()
    core.apply(command("", 1, end=True), t_ns=T0)
    core.step()
    begin = core.clock_ns
    x0 = core.state().x
    # origin 5 ms before the frame: it takes effect 15 ms into the frame, at the start of the physics step that holds that time
    core.run_frame([command("Soft Sip", 2, frame=1, origin=begin - 5 * MS)])
    assert core.state().x == pytest.approx(x0 - 3.9 * 0.01)
    core.run_frame([command("", 2, end=True, frame=2, origin=begin + 5 * MS)])  # ends 5 ms into the next frame's first step
    assert core.state().x == pytest.approx(x0 - 3.9 * 0.01)


def test_the_optimal_action_query_answers_for_the_asked_discrete_state() -> None:
    core = simulator()
    core.start()
    core.step()
    assert core.query(None).optimal_action == "mode_r"
    asked = RobotState(trial_id="t1", x=15.0, y=5.0, theta=0.0, mode="x", location="p1", orientation=0.0)
    assert core.query(asked).optimal_action == "mode_l"  # p1 is the turn corner: x → t is one switch left
    assert core.query(msgspec.structs.replace(asked, location="p9")).optimal_action == ""


# --- schedule -----------------------------------------------------------------------------------------------
def test_the_schedule_is_blocks_of_conditions_with_stable_ids() -> None:
    cfg = ScheduleConfig(conditions=["corrective", "none"], blocks=2, trials_per_block=2, seed=3)
    s = build_schedule(cfg, participant="P1")
    assert [(t.trial_id, t.block, t.condition) for t in s] == [
        ("P1-001", 0, "corrective"),
        ("P1-002", 0, "corrective"),
        ("P1-003", 1, "none"),
        ("P1-004", 1, "none"),
        ("P1-005", 2, "corrective"),
        ("P1-006", 2, "corrective"),
        ("P1-007", 3, "none"),
        ("P1-008", 3, "none"),
    ]
    assert [t.trial for t in s] == [t.trial for t in build_schedule(cfg, participant="P1")]
    assert all(math.isclose(t.trial.time_limit_s, 50.0) for t in s)


# --- overload: stale wall-clock input ------------------------------------------------------------
def test_stale_measured_actions_stop_the_robot_once_then_are_shed_until_fresh_input_comes() -> None:
    core = policy("filter", max_input_age_s=0.25)
    now = T0 + 300 * MS  # every origin at T0 is 300 ms old: stale
    [(d, c)] = core.on_measured(measured("Soft Puff", seq=0), seq=0, boot_ns=1, now_ns=now)
    assert (c.action, c.outcome, c.origin_ns) == ("", "filtered", T0)  # no command; the simulator stops the robot for it (stale)
    assert d is not None and d.reason.startswith("input 300 ms old, over the 250 ms limit")
    for seq in (1, 2, 3):  # the rest of the run: no command at all, no waiting for an inference
        assert core.on_measured(measured("Soft Puff", seq=seq), seq=seq, boot_ns=1, now_ns=now) == []
    assert (core.shed, core.blocked) == (3, {"stale": 1})
    fresh = measured("Soft Puff", seq=4, origin=now - 10 * MS)
    assert core.on_measured(fresh, seq=4, boot_ns=1, now_ns=now) == []  # decided as usual: it waits for its inference
    [(d, c)] = core.on_inference(result(fresh), now_ns=now)
    assert c.origin_ns == fresh.origin_ns and d.outcome in ("passed", "filtered", "corrected")
    assert core.on_measured(measured("", seq=5, end=True), seq=5, boot_ns=1, now_ns=now)[
        0
    ].command.end  # a new stale run starts with a command again


def test_lockstep_input_and_input_without_an_origin_are_never_stale() -> None:
    core = policy("none", max_input_age_s=0.25)
    late = T0 + 3600 * 1000 * MS
    [(_, c)] = core.on_measured(measured("Soft Puff", seq=0, frame=0, origin=0), seq=0, boot_ns=1, now_ns=late)
    assert c.action == "Soft Puff"
    inf = inference()
    inf.on_state(state())
    assert inf.on_measured(measured("Soft Puff", seq=1, frame=3), 1, now_ns=late) == []  # waits for its frame's state, not shed
    assert "stale" not in inf.dropped


def test_the_inference_gives_no_result_for_a_stale_measured_command_and_counts_it() -> None:
    core = inference()
    core.on_state(state())
    assert core.on_measured(measured("Soft Puff", seq=0), 0, now_ns=T0 + 251 * MS) == []
    assert core.dropped == {"stale": 1}
    assert len(core.on_measured(measured("Soft Puff", seq=1), 1, now_ns=T0 + 249 * MS)) == 1
