"""The study protocol as a state machine, without bus or browser: phases, re-queueing, fitting, trials, questionnaires, resume."""

from __future__ import annotations

import dataclasses
import itertools
import json
from collections import Counter
from pathlib import Path

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teleassist.errors import ConfigError
from teleassist.model.store import ModelStore
from teleassist.model.user_model import UserModel
from teleassist.schemas import (
    AssistanceControl,
    CalibrationPrompt,
    CalibrationResponse,
    MeasuredAction,
    QuestionnaireResponse,
    SessionEvent,
    TrialControl,
    TrialEvent,
    UserModelAnnouncement,
)
from teleassist.services.study import requests
from teleassist.services.study.config import StudyConfig
from teleassist.services.study.core import NS, Session, check_participant_id
from teleassist.services.study.factory import build_environment
from teleassist.services.study.plan import block_order
from teleassist.services.study.questionnaires import SubmissionError
from teleassist.services.study.state import StateStore

T0 = 1_800_000_000 * NS
_n = itertools.count()


def nonce() -> str:
    return f"nonce{next(_n):08d}"


def small(tmp_path: Path, **over: object) -> StudyConfig:
    data = dict(
        state_dir=str(tmp_path / "state"),
        model_store=str(tmp_path / "models"),
        phase1_blocks=1,
        phase2_repeats=1,
        phase2_window_s=1.0,
        trials_per_block=2,
        blocks_per_condition=1,
        pause_s=0.5,
        inter_trial_s=1.0,
        grace_s=0.2,
    )
    data.update(over)
    return msgspec.convert(data, StudyConfig)


def new_session(tmp_path: Path, **over: object) -> tuple[Session, list]:
    env = build_environment(small(tmp_path, **over), "sip_and_puff", bus_session="test")
    req = requests.CreateParticipant(participant="P01", interface="sip_and_puff", nonce=nonce())
    return Session.create(env, req, index=0, instance="snp", now_ns=T0)


class Clock:
    def __init__(self) -> None:
        self.now = T0

    def run_until_prompt(self, s: Session, limit_s: float = 30.0) -> list:
        """Advance to the session's deadlines until a prompt is on screen."""
        out = []
        end = self.now + int(limit_s * NS)
        while s.state.open is None and self.now < end:
            due = s.deadline()
            assert due is not None, f"no deadline at {s.state.stage}"
            self.now = max(self.now, due)
            out += s.tick(self.now)
        return out


def answer_phase1(s: Session, clock: Clock, *, correct: bool = True) -> list:
    out = []
    f = s.env.mapping
    while s.state.stage == "phase1":
        out += clock.run_until_prompt(s)
        p = s.state.open.prompt
        truth = f.phi(p.mode, p.target)
        wrong = next(a for a in f.interface.actions if a != truth)
        clock.now += int(0.8 * NS)
        out += s.handle(requests.Answer(prompt_id=p.prompt_id, response=truth if correct else wrong, rt_s=0.8, nonce=nonce()), clock.now)
    return out


def measured(s: Session, label: str, t: int, event: int) -> MeasuredAction:
    return MeasuredAction(
        interface=s.state.instance,
        action=label if "Deadband" not in label else "",
        label=label,
        event_id=event,
        magnitude=0.2,
        origin_ns=t,
        t_ns=t,
    )


def do_phase2(s: Session, clock: Clock, *, skip: set[int] = frozenset()) -> list:
    """Issue the asked command twice in each window, except for prompts whose index is in ``skip``."""
    out, k = [], 0
    while s.state.stage == "phase2":
        out += clock.run_until_prompt(s)
        p = s.state.open
        if k not in skip:
            for i in range(2):
                out += s.on_measured(measured(s, p.prompt.target, p.shown_ns + int((0.2 + 0.1 * i) * NS), 100 + k))
        k += 1
        clock.now = s.deadline()
        out += s.tick(clock.now)
    return out


def first_prompt(tmp_path: Path) -> tuple[Session, Clock]:
    """A new session with the first phase 1 prompt on screen."""
    s, _ = new_session(tmp_path)
    clock = Clock()
    s.handle(requests.Advance(step="phase1"), clock.now)
    clock.run_until_prompt(s)
    return s, clock


def snapshot(s: Session) -> bytes:
    return msgspec.json.encode(s.state)


def to_review(tmp_path: Path, **over: object) -> tuple[Session, Clock]:
    s, _ = new_session(tmp_path, **over)
    clock = Clock()
    s.handle(requests.Advance(step="phase1"), clock.now)
    answer_phase1(s, clock)
    s.handle(requests.Advance(step="phase2"), clock.now)
    do_phase2(s, clock)
    return s, clock


# --- participant ids ---------------------------------------------------------------------


@pytest.mark.parametrize("bad", ["../P01", "P01/x", "a\\b", ".P01", "", "John Smith", "Alice", "P 01", "P01\n", "x" * 40 + "1"])
def test_participant_ids_with_path_characters_or_names_are_refused(bad: str) -> None:
    with pytest.raises(SubmissionError, match="pseudonymous code"):
        check_participant_id(bad, StudyConfig().participant_pattern)


@pytest.mark.parametrize("good", ["P01", "sub-003", "S12_b", "2024.07"])
def test_pseudonymous_codes_are_accepted(good: str) -> None:
    assert check_participant_id(good, StudyConfig().participant_pattern) == good


# --- phase 1 ------------------------------------------------------------------------------


def test_creation_announces_the_session_with_its_counterbalanced_block_order(tmp_path: Path) -> None:
    s, out = new_session(tmp_path, blocks_per_condition=2)
    assert [type(m) for m in out] == [SessionEvent]
    assert out[0].kind == "start" and out[0].participant == "P01" and out[0].block_order == s.state.block_order
    assert Counter(s.state.block_order) == {"none": 2, "filter": 2, "corrective": 2}
    assert s.state.block_order[:3] == s.state.block_order[3:][::-1]


def test_phase1_shows_every_action_in_every_mode_and_passes_with_correct_answers(tmp_path: Path) -> None:
    s, _ = new_session(tmp_path)
    clock = Clock()
    assert s.handle(requests.Advance(step="phase1"), clock.now) == []
    out = answer_phase1(s, clock)
    shows = [m for m in out if isinstance(m, CalibrationPrompt) and m.kind == "show"]
    ends = [m for m in out if isinstance(m, CalibrationPrompt) and m.kind == "end"]
    answers = [m for m in out if isinstance(m, CalibrationResponse)]
    assert {(p.mode, p.target) for p in shows} == set(itertools.product(("x", "y", "t"), ("move_p", "move_n", "mode_r", "mode_l")))
    assert len(shows) == len(ends) == len(answers) == 12 and len({p.prompt_id for p in shows}) == 12
    assert all(a.phase == 1 and a.interface == "snp" and a.rt_s == pytest.approx(0.8) for a in answers)
    assert s.state.stage == "phase1_done" and s.view()["phase1_check"]["passed"]
    hit, miss = 1.01 / 1.04, 0.01 / 1.04  # one answer per row, 0.01 added to the normalised row
    assert s.state.phase1_max_l2 == pytest.approx(((1 - hit) ** 2 + 3 * miss**2) ** 0.5)


def test_a_failed_phase1_needs_a_repeat_or_an_explicit_override(tmp_path: Path) -> None:
    s, _ = new_session(tmp_path)
    clock = Clock()
    s.handle(requests.Advance(step="phase1"), clock.now)
    answer_phase1(s, clock, correct=False)
    assert s.state.stage == "phase1_done" and not s.view()["phase1_check"]["passed"]
    before = snapshot(s)
    with pytest.raises(SubmissionError, match="not passed"):
        s.handle(requests.Advance(step="phase2"), clock.now)
    assert snapshot(s) == before
    s.handle(requests.Advance(step="phase1"), clock.now)  # repeat: a second attempt with fresh prompt ids
    assert s.state.phase1_attempt == 2 and s.state.stage == "phase1"
    answer_phase1(s, clock, correct=True)
    assert s.view()["phase1_check"]["passed"], "the check uses the latest attempt only"


def test_phase1_rejects_late_foreign_and_invalid_answers_and_changes_nothing(tmp_path: Path) -> None:
    s, clock = first_prompt(tmp_path)
    p = s.state.open
    truth = s.env.mapping.phi(p.prompt.mode, p.prompt.target)
    before = snapshot(s)
    journal = s.env.store.journal_path("P01")
    cases = [
        (requests.Answer(prompt_id=p.prompt.prompt_id + 1, response=truth, rt_s=1.0, nonce=nonce()), clock.now, "not the one on screen"),
        (requests.Answer(prompt_id=p.prompt.prompt_id, response="Gentle Puff", rt_s=1.0, nonce=nonce()), clock.now, "not an action"),
        (requests.Answer(prompt_id=p.prompt.prompt_id, response=truth, rt_s=9.0, nonce=nonce()), clock.now, "had closed"),
        (requests.Answer(prompt_id=p.prompt.prompt_id, response=truth, rt_s=1.0, nonce=nonce()), p.closes_ns + int(0.5 * NS), "had closed"),
        (requests.Submit(instrument="nasa_tlx", block=0, values=[50.0] * 6, nonce=nonce()), clock.now, "cannot take a NASA-TLX"),
    ]
    for request, at, why in cases:
        with pytest.raises(SubmissionError, match=why):
            s.handle(request, at)
        assert snapshot(s) == before
    assert not journal.exists()
    ok = requests.Answer(prompt_id=p.prompt.prompt_id, response=truth, rt_s=1.0, nonce=nonce())
    assert any(isinstance(m, CalibrationResponse) for m in s.handle(ok, clock.now + NS))
    after = snapshot(s)
    with pytest.raises(SubmissionError, match="already received"):
        s.handle(ok, clock.now + NS)  # the same submission replayed
    assert snapshot(s) == after


def test_an_unanswered_phase1_prompt_ends_with_its_window(tmp_path: Path) -> None:
    s, _clock = first_prompt(tmp_path)
    p = s.state.open
    assert s.deadline() == p.closes_ns + int(0.2 * NS)
    out = s.tick(s.deadline())
    assert [(type(m), m.kind) for m in out] == [(CalibrationPrompt, "end")]
    entry = s.env.store.journal("P01")[-1]
    assert entry.prompt.prompt_id == p.prompt.prompt_id and entry.response is None


# --- phase 2 ------------------------------------------------------------------------------


def test_phase2_labels_samples_inside_the_window_and_requeues_unanswered_prompts(tmp_path: Path) -> None:
    s, _ = new_session(tmp_path, phase2_max_requeues=1)
    clock = Clock()
    s.handle(requests.Advance(step="phase1"), clock.now)
    answer_phase1(s, clock)
    s.handle(requests.Advance(step="phase2"), clock.now)
    out = clock.run_until_prompt(s)
    first = s.state.open
    # outside the window (before it opened, after it closed) and of another interface: not counted
    assert s.on_measured(measured(s, "Soft Puff", first.shown_ns - NS, 1)) == []
    assert s.on_measured(measured(s, "Soft Puff", first.closes_ns + 1, 1)) == []
    other = MeasuredAction(interface="joystick", action="Soft Puff", label="Soft Puff", event_id=1, origin_ns=first.shown_ns + 1)
    assert s.on_measured(other) == []
    out += do_phase2(s, clock, skip={0})
    prompts = [m for m in out if isinstance(m, CalibrationPrompt) and m.kind == "show"]
    assert len(prompts) == 5, "4 prompts and one re-queued"
    assert prompts[-1].target == first.prompt.target and prompts[-1].prompt_id not in {p.prompt_id for p in prompts[:-1]} | {
        first.prompt.prompt_id
    }
    responses = [m for m in out if isinstance(m, CalibrationResponse)]
    assert len(responses) == 8 and all(r.phase == 2 and 0 < r.rt_s < 1 for r in responses)
    assert s.state.stage == "review" and s.review is not None and s.review.proficiency.passed


def test_a_prompt_unanswered_too_often_is_dropped(tmp_path: Path) -> None:
    s, _ = new_session(tmp_path, phase2_max_requeues=1)
    clock = Clock()
    s.handle(requests.Advance(step="phase1"), clock.now)
    answer_phase1(s, clock)
    s.handle(requests.Advance(step="phase2"), clock.now)
    do_phase2(s, clock, skip={0, 4})  # the first prompt and its re-queued copy get nothing
    assert "dropped" in s.notice
    assert s.state.stage == "review" and s.review is None and "no usable sample" in s.review_error


def test_a_recipe_that_does_not_requeue_drops_an_unanswered_prompt_at_once(tmp_path: Path) -> None:
    env = build_environment(small(tmp_path, phase2_max_requeues=3), "sip_and_puff", bus_session="test")
    env = dataclasses.replace(env, recipe=dataclasses.replace(env.recipe, requeue_unanswered=False))
    req = requests.CreateParticipant(participant="P01", interface="sip_and_puff", nonce=nonce())
    s, _ = Session.create(env, req, index=0, instance="snp", now_ns=T0)
    clock = Clock()
    s.handle(requests.Advance(step="phase1"), clock.now)
    answer_phase1(s, clock)
    s.handle(requests.Advance(step="phase2"), clock.now)
    out = do_phase2(s, clock, skip={0})
    prompts = [m for m in out if isinstance(m, CalibrationPrompt) and m.kind == "show"]
    assert len(prompts) == 4, "the four prompts, none asked again"
    assert s.state.stage == "review"


# --- review --------------------------------------------------------------------------------


def test_review_fits_saves_and_announces_the_model(tmp_path: Path) -> None:
    s, clock = to_review(tmp_path)
    view = s.review_view()
    assert view["ok"] and len(view["p_ui_given_a"]) == 3 and len(view["p_um_given_ui"]) == 4 and view["proficiency"]["passed"]
    with pytest.raises(SubmissionError, match="save the personalised model"):
        s.handle(requests.Advance(step="evaluation"), clock.now)
    s.handle(requests.Fit(counting="per-blow"), clock.now)
    assert s.review.model.metadata.method == "per-blow" and s.state.fit.counting == "per-blow"
    out = s.handle(requests.SaveModel(notes="pilot", nonce=nonce()), clock.now)
    (ann,) = out
    assert isinstance(ann, UserModelAnnouncement) and ann.version == "1" and ann.interface == "sip_and_puff"
    stored = ModelStore(tmp_path / "models").load("P01", "sip_and_puff")
    assert stored.digest == ann.digest == UserModel.from_json(ann.model_json).digest
    assert "pilot" in stored.metadata.notes and s.state.model_ref == "P01/sip_and_puff/1"


# --- evaluation ---------------------------------------------------------------------------


def start_evaluation(tmp_path: Path, **over: object) -> tuple[Session, Clock]:
    s, clock = to_review(tmp_path, **over)
    s.handle(requests.SaveModel(nonce=nonce()), clock.now)
    s.handle(requests.Advance(step="evaluation"), clock.now)
    return s, clock


def test_a_block_sets_the_condition_then_starts_each_trial_and_ends_with_the_tlx(tmp_path: Path) -> None:
    s, clock = start_evaluation(tmp_path)
    out = s.handle(requests.Advance(step="block"), clock.now)
    control, start = out
    assert isinstance(control, AssistanceControl) and isinstance(start, TrialControl) and start.action == "start"
    assert control.policy == start.condition == s.state.block_order[0] and control.trial_id == start.trial_id and control.epsilon == 0.9
    assert json.loads(start.config)["turns"] == 3
    assert s.on_trial_event(TrialEvent(kind="start", trial_id="someone-else"), clock.now) == [] and not s.state.running.confirmed
    s.on_trial_event(TrialEvent(kind="start", trial_id=start.trial_id), clock.now)
    s.on_trial_event(TrialEvent(kind="end", trial_id=start.trial_id, success=True, time_s=21.0, mode_switches=5), clock.now)
    assert s.state.slot == 1 and s.state.running is None
    clock.now = s.deadline()
    assert clock.now - T0 > 0
    second = s.tick(clock.now)[1]
    assert second.trial_id != start.trial_id and second.config != start.config
    s.on_trial_event(TrialEvent(kind="end", trial_id=second.trial_id, success=False, time_s=50.0), clock.now)
    assert s.state.stage == "tlx" and [r.success for r in s.state.results] == [True, False]


def test_an_unconfirmed_start_is_reported_and_can_be_retried(tmp_path: Path) -> None:
    s, clock = start_evaluation(tmp_path)
    first = s.handle(requests.Advance(step="block"), clock.now)[1]
    clock.now = s.deadline()
    assert clock.now == first.t_ns or clock.now - (s.state.running.sent_ns) == 5 * NS
    assert s.tick(clock.now) == [] and "has not confirmed" in s.state.stalled
    assert s.deadline() is None
    stop, _control, again = s.handle(requests.Advance(step="retry_start"), clock.now)
    assert stop.action == "stop" and stop.trial_id == first.trial_id and again.action == "start" and again.trial_id != first.trial_id
    assert again.config == first.config and not s.state.stalled


def test_a_trial_stopped_for_a_rerun_is_recorded_as_discarded_and_run_again(tmp_path: Path) -> None:
    s, clock = start_evaluation(tmp_path)
    first = s.handle(requests.Advance(step="block"), clock.now)[1]
    s.on_trial_event(TrialEvent(kind="start", trial_id=first.trial_id), clock.now)
    (stop,) = s.handle(requests.Advance(step="rerun_trial"), clock.now)
    assert stop.action == "stop" and s.state.paused
    with pytest.raises(SubmissionError, match="no trial is running"):
        s.handle(requests.Advance(step="stop_trial"), clock.now)
    s.on_trial_event(TrialEvent(kind="end", trial_id=first.trial_id, time_s=3.0), clock.now)
    assert s.state.results[-1].discarded and s.state.slot == 0 and s.deadline() is None
    s.handle(requests.Advance(step="continue"), clock.now)
    clock.now = s.deadline()
    again = s.tick(clock.now)[1]
    assert again.config == first.config and again.trial_id != first.trial_id


# --- questionnaires -----------------------------------------------------------------------


def finish_block(s: Session, clock: Clock) -> None:
    for _ in range(s.view()["trials_per_block"]):
        while s.state.running is None:
            clock.now = s.deadline()
            s.tick(clock.now)
        tid = s.state.running.trial_id
        s.on_trial_event(TrialEvent(kind="end", trial_id=tid, success=True, time_s=20.0), clock.now)


def test_tlx_keeps_blanks_as_none_refuses_bad_values_and_duplicates(tmp_path: Path) -> None:
    s, clock = start_evaluation(tmp_path)
    s.handle(requests.Advance(step="block"), clock.now)
    finish_block(s, clock)
    assert s.state.stage == "tlx"
    before = snapshot(s)
    for values, why in [
        ([50.0] * 5, "needs 6 values"),
        ([50, 101, 0, 0, 0, 0], "not a number from 0 to 100"),
        ([-5, 0, 0, 0, 0, 0], "not a number"),
    ]:
        with pytest.raises(SubmissionError, match=why):
            s.handle(requests.Submit(instrument="nasa_tlx", block=0, values=values, nonce=nonce()), clock.now)
        assert snapshot(s) == before
    with pytest.raises(SubmissionError, match="for block 1, not block 2"):
        s.handle(requests.Submit(instrument="nasa_tlx", block=1, values=[0.0] * 6, nonce=nonce()), clock.now)
    (msg,) = s.handle(requests.Submit(instrument="nasa_tlx", block=0, values=[40, None, 55, 0, 100, None], nonce=nonce()), clock.now)
    assert isinstance(msg, QuestionnaireResponse) and msg.values == [40.0, None, 55.0, 0.0, 100.0, None]
    assert msg.condition == s.state.block_order[0] and msg.block == 0
    assert s.state.stage == "evaluation" and s.state.block == 1
    with pytest.raises(SubmissionError):
        s.handle(requests.Submit(instrument="nasa_tlx", block=0, values=[1.0] * 6, nonce=nonce()), clock.now)


def test_the_whole_evaluation_ends_with_ranking_and_likert(tmp_path: Path) -> None:
    s, clock = start_evaluation(tmp_path, tlx_weights=True)
    for block in range(3):
        s.handle(requests.Advance(step="block"), clock.now)
        finish_block(s, clock)
        s.handle(requests.Submit(instrument="nasa_tlx", block=block, values=[10.0] * 6, nonce=nonce()), clock.now)
    assert s.state.stage == "tlx_weights"
    with pytest.raises(SubmissionError, match="neither of the two"):
        s.handle(requests.Submit(instrument="nasa_tlx_weights", answers=["effort"] * 15, nonce=nonce()), clock.now)
    pairs = s.view()["questionnaire"]["pairs"]
    (w,) = s.handle(requests.Submit(instrument="nasa_tlx_weights", answers=[a["id"] for a, _ in pairs], nonce=nonce()), clock.now)
    assert w.instrument == "nasa_tlx_weights" and len(w.answers) == 15
    conditions = ["corrective", "filter", "none"]
    with pytest.raises(SubmissionError, match="exactly once"):
        s.handle(
            requests.Submit(instrument="ranking", orders=[["corrective", "corrective", "none"]] + [conditions] * 3, nonce=nonce()),
            clock.now,
        )
    (rank,) = s.handle(
        requests.Submit(instrument="ranking", orders=[conditions, [], conditions, conditions[::-1]], nonce=nonce()), clock.now
    )
    assert rank.answers == ["corrective>filter>none", "", "corrective>filter>none", "none>filter>corrective"]
    n = len(s.view()["questionnaire"]["likert_items"])
    with pytest.raises(SubmissionError, match="whole number from 1 to 7"):
        s.handle(requests.Submit(instrument="likert", values=[8.0] + [4.0] * (n - 1), nonce=nonce()), clock.now)
    with pytest.raises(SubmissionError, match="whole number"):
        s.handle(requests.Submit(instrument="likert", values=[2.5] + [4.0] * (n - 1), nonce=nonce()), clock.now)
    likert, end = s.handle(requests.Submit(instrument="likert", values=[None] + [7.0] * (n - 1), nonce=nonce()), clock.now)
    assert likert.values[0] is None and likert.values[1] == 7.0 and isinstance(end, SessionEvent) and end.kind == "end"
    assert s.state.stage == "done"


# --- resume -------------------------------------------------------------------------------


def test_resume_reasks_an_interrupted_prompt_under_a_new_id(tmp_path: Path) -> None:
    s, clock = first_prompt(tmp_path)
    s.env.store.save(s.state)
    interrupted = s.state.open.prompt
    queued = len(s.state.queue)
    restored = Session(StateStore(tmp_path / "state").load("P01"), s.env)
    out = restored.resume(clock.now + 10 * NS)
    assert [(type(m).__name__, getattr(m, "kind", "")) for m in out] == [("CalibrationPrompt", "end"), ("SessionEvent", "resume")]
    assert out[0].prompt_id == interrupted.prompt_id
    head = restored.state.queue[0]
    assert (head.mode, head.target) == (interrupted.mode, interrupted.target) and head.prompt_id > interrupted.prompt_id
    assert len(restored.state.queue) == queued + 1 and restored.state.paused and restored.deadline() is None
    restored.handle(requests.Advance(step="continue"), clock.now)
    assert restored.deadline() is not None


def test_resume_stops_an_interrupted_trial_and_runs_its_slot_again(tmp_path: Path) -> None:
    s, clock = start_evaluation(tmp_path)
    first = s.handle(requests.Advance(step="block"), clock.now)[1]
    s.env.store.save(s.state)
    restored = Session(StateStore(tmp_path / "state").load("P01"), s.env)
    stop, event = restored.resume(clock.now)
    assert isinstance(stop, TrialControl) and stop.action == "stop" and stop.trial_id == first.trial_id and event.kind == "resume"
    assert not restored.state.block_running and restored.state.slot == 0 and restored.state.resumes == 1
    again = restored.handle(requests.Advance(step="block"), clock.now)[1]
    assert again.config == first.config and again.trial_id != first.trial_id


def test_resume_in_review_refits_from_the_journal(tmp_path: Path) -> None:
    s, _ = to_review(tmp_path)
    s.env.store.save(s.state)
    restored = Session(StateStore(tmp_path / "state").load("P01"), s.env)
    restored.resume(T0)
    assert restored.review is not None and restored.review.model.digest == s.review.model.digest


def test_a_torn_journal_line_is_skipped_and_the_next_append_is_intact(tmp_path: Path) -> None:
    s, clock = first_prompt(tmp_path)
    s.tick(s.deadline())
    path = s.env.store.journal_path("P01")
    path.write_bytes(path.read_bytes() + b'{"prompt": {"prompt_id"')  # a crash mid-write
    clock.run_until_prompt(s)
    s.tick(s.deadline())
    assert len(s.env.store.journal("P01")) == 2


# --- counterbalancing -------------------------------------------------------------------


@settings(max_examples=30, deadline=None)
@given(first=st.integers(min_value=0, max_value=1000), blocks=st.integers(min_value=1, max_value=3))
def test_six_consecutive_participants_see_every_condition_in_every_position_equally(first: int, blocks: int) -> None:
    conditions = ["none", "filter", "corrective"]
    orders = [block_order(conditions, first + i, blocks_per_condition=blocks) for i in range(6)]
    for position in range(3 * blocks):
        assert Counter(o[position] for o in orders) == {c: 2 for c in conditions}
    for o in orders:
        assert Counter(o) == {c: blocks for c in conditions}


@pytest.mark.fixtures
def test_the_2020_configurations_fill_each_condition_s_blocks_in_index_order(argallab_pack) -> None:
    from teleassist.services.study.plan import plan_blocks
    from teleassist.studies.argallab2020.trial_configs import trial_configs

    order = block_order(["none", "filter", "corrective"], 4)
    blocks = plan_blocks(order, trials_per_block=6, source="argallab-2020", seed=0, participant_index=4, time_limit_s=50.0)
    recorded = {int(c.index): c.condition for c in trial_configs(argallab_pack)}
    assert [b.condition for b in blocks] == order
    used = [t.index for b in blocks for t in b.trials]
    assert sorted(used) == list(range(36)), "every configuration once"
    for b in blocks:
        assert all(recorded[t.index] == b.condition for t in b.trials)
        assert [t.index for t in b.trials] == sorted(t.index for t in b.trials)
    with pytest.raises(ConfigError, match="the blocks need"):
        plan_blocks(order, trials_per_block=7, source="argallab-2020", seed=0, participant_index=0)


def test_the_study_asks_the_tlx_subscales_of_the_schema_in_order() -> None:
    """The analysis scores :data:`TLX_SUBSCALES`; a subscale the app asked under another id would go unscored."""
    from teleassist.schemas.study import TLX_SUBSCALES
    from teleassist.services.study.questionnaires import TLX_ITEMS

    assert tuple(i.id for i in TLX_ITEMS) == TLX_SUBSCALES
