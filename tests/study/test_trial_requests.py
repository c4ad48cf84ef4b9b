"""The simulator's external schedule: trials start and stop on the study's TrialControl requests."""

from __future__ import annotations

import msgspec

from teleassist.runtime.config import DeploymentConfig
from teleassist.schemas import RobotState, SessionEvent, TrialControl, TrialEvent
from teleassist.services.simulator.config import SimulatorConfig
from teleassist.services.simulator.factory import build_simulator
from teleassist.task.trial import make_trial

T0 = 1_800_000_000_000_000_000


def core():
    cfg = msgspec.convert({"clock": "wall", "inter_trial_s": 0.1, "schedule": {"trials": "study"}}, SimulatorConfig)
    return build_simulator(cfg, DeploymentConfig(), epoch_ns=T0)


def run(sim, seconds: float) -> list:
    out = []
    for _ in range(round(seconds / sim.dt_s)):
        out += sim.step()
    return out


def start(trial_id: str, **over: object) -> TrialControl:
    fields = dict(
        action="start",
        trial_id=trial_id,
        participant="P01",
        condition="filter",
        block=0,
        trial=-1,
        config=make_trial(turns=3, time_limit_s=1.0).to_json(),
    )
    fields.update(over)
    return TrialControl(**fields)  # type: ignore[arg-type]


def kinds(out: list) -> list[str]:
    return [m.kind for m in out if isinstance(m, TrialEvent)]


def test_no_schedule_of_its_own_and_no_session_events() -> None:
    sim = core()
    assert sim.external and sim.start() == [] and run(sim, 1.0) == [] and sim.control is None


def test_a_requested_trial_starts_after_the_pause_and_times_out() -> None:
    sim = core()
    assert sim.request(start("P01.b1.t1.r1")) == []
    out = run(sim, 0.2)
    assert kinds(out) == ["start"] and out[0].trial_id == "P01.b1.t1.r1" and out[0].participant == "P01" and out[0].condition == "filter"
    out = run(sim, 1.2)
    assert kinds(out) == ["timeout", "end"] and not out[-1].success
    assert not any(isinstance(m, SessionEvent) for m in out) and sim.phase == "idle" and not sim.done


def test_stop_ends_the_running_trial_and_a_new_start_replaces_an_active_one() -> None:
    sim = core()
    sim.request(start("a"))
    run(sim, 0.2)
    assert sim.request(TrialControl(action="stop", trial_id="someone-else")) == []
    out = sim.request(TrialControl(action="stop", trial_id="a", reason="test"))
    assert [type(m) for m in out] == [RobotState, TrialEvent] and out[-1].kind == "end" and out[-1].trial_id == "a" and not out[-1].success
    assert sim.phase == "idle"
    sim.request(start("b"))
    out = sim.request(start("c"))  # b was still in its pause: it gets both markers, then c is active
    assert [(m.kind, m.trial_id) for m in out if isinstance(m, TrialEvent)] == [("start", "b"), ("end", "b")]
    assert kinds(run(sim, 0.2)) == ["start"]


def test_a_request_that_does_not_decode_changes_nothing() -> None:
    sim = core()
    assert sim.request(start("x", config="{not a trial")) == [] and sim.phase == "idle"
    assert sim.request(start("x", config='{"turns": 0}')) == [] and sim.phase == "idle"
