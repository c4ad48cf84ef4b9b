"""Phase 2 with a population prior: k prompts per command, then the stopping rule; the model is a partial calibration; adaptation freezes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from teleassist.model.calibration_status import calibration_status
from teleassist.model.noise import synthetic_model
from teleassist.model.store import ModelStore
from teleassist.model.user_model import ModelMetadata, UserModel
from teleassist.model.vocabulary import SNP_POINT_ROBOT
from teleassist.schemas import AdaptationControl
from teleassist.services.study import requests
from teleassist.services.study.questionnaires import SubmissionError

from .test_session import Clock, answer_phase1, do_phase2, new_session, nonce


def pool(store: Path, n: int = 3) -> None:
    """Other participants' full calibrations in the study's own model store (what the prior is estimated from)."""
    for k in range(n):
        m = synthetic_model("paper", 0.05, 0.2, seed=k, participant=f"Q{k}", mapping=SNP_POINT_ROBOT)
        meta = ModelMetadata(method="time-weighted", smoothing=0.01, prompts=dict.fromkeys(SNP_POINT_ROBOT.interface.actions, 15))
        ModelStore(store).save(UserModel(m.participant, m.mapping, m.p_ui_given_a, m.p_um_given_ui, meta))


def to_phase2(tmp_path: Path, *, use_prior: bool, **over: object):
    s, _ = new_session(tmp_path, **over)
    clock = Clock()
    s.handle(requests.Advance(step="phase1"), clock.now)
    answer_phase1(s, clock)
    s.handle(requests.Advance(step="phase2", prior=use_prior), clock.now)
    return s, clock


def test_with_the_prior_phase2_asks_k_per_command_then_follows_the_stopping_rule_to_a_partial_model(tmp_path: Path) -> None:
    pool(tmp_path / "models")
    s, clock = to_phase2(tmp_path, use_prior=True, prior="store", prior_prompts=2, phase2_repeats=15, stop_threshold=0.2)
    assert [p.target for p in s.state.queue].count("Soft Puff") == 2 and len(s.state.queue) == 8
    view = s.view(clock.now)
    assert view["prior"] and view["stopping"]["expected"]["Soft Puff"] > 0  # the prior alone already gives every row a value
    do_phase2(s, clock)
    assert s.state.stage == "review"
    check = s.stopping()
    assert check is not None and check.stop  # phase 2 ended because the rule said stop, not because prompts ran out
    asked = sum(check.prompts.values())
    assert 8 <= asked < 15 * 4
    review = s.review_view()
    assert review["ok"] and review["calibration"]["kind"] == "partial" and "prior of 3 model(s)" in review["calibration"]["line"]
    s.handle(requests.SaveModel(nonce=nonce()), clock.now)
    saved = ModelStore(tmp_path / "models").load("P01", "sip_and_puff")
    status = calibration_status(saved)
    assert (
        not status.full
        and status.prior_members == 3
        and sorted(saved.metadata.prior.members) == ["Q0/sip_and_puff/1", "Q1/sip_and_puff/1", "Q2/sip_and_puff/1"]
    )


def test_the_stopping_rule_prompts_the_command_whose_row_would_move_most(tmp_path: Path) -> None:
    pool(tmp_path / "models")
    s, clock = to_phase2(tmp_path, use_prior=True, prior="store", prior_prompts=1, phase2_repeats=15, stop_threshold=0.01)
    do_phase2(s, clock, skip=set())  # with a strict threshold the rule keeps asking, and each extra prompt is its verdict's command
    assert s.state.stage == "review"
    check = s.stopping()
    assert check is not None and max(check.prompts.values()) == 15  # the cap: phase2_repeats prompts per command at most


def test_the_experimenter_can_end_phase2_with_the_prior_but_not_the_full_calibration(tmp_path: Path) -> None:
    pool(tmp_path / "models")
    s, clock = to_phase2(tmp_path, use_prior=False, prior="store")
    with pytest.raises(SubmissionError, match="full calibration"):
        s.handle(requests.Advance(step="stop_phase2"), clock.now)
    s2, clock2 = to_phase2(tmp_path / "b", use_prior=True, prior=str(tmp_path / "models"))
    clock2.run_until_prompt(s2)
    s2.handle(requests.Advance(step="stop_phase2"), clock2.now)
    assert s2.state.stage == "phase2" and s2.state.queue == []  # the prompt on screen finishes first
    clock2.now = s2.deadline()
    s2.tick(clock2.now)
    assert s2.state.stage == "review" and s2.review_view()["calibration"]["kind"] == "partial"


def test_without_a_configured_prior_or_other_participants_the_prior_is_refused(tmp_path: Path) -> None:
    s, _ = new_session(tmp_path)
    clock = Clock()
    s.handle(requests.Advance(step="phase1"), clock.now)
    answer_phase1(s, clock)
    with pytest.raises(SubmissionError, match="no population prior is configured"):
        s.handle(requests.Advance(step="phase2", prior=True), clock.now)
    assert s.state.stage == "phase1_done"
    (tmp_path / "b" / "models").mkdir(parents=True)  # a model store, but of nobody else
    s2, _ = new_session(tmp_path / "b", prior="store")
    s2.handle(requests.Advance(step="phase1"), clock.now)
    answer_phase1(s2, clock)
    with pytest.raises(SubmissionError, match="no model of another participant"):
        s2.handle(requests.Advance(step="phase2", prior=True), clock.now)


def test_a_full_calibration_stays_full_and_the_console_freezes_adaptation(tmp_path: Path) -> None:
    s, clock = to_phase2(tmp_path, use_prior=False)
    do_phase2(s, clock)
    assert s.review_view()["calibration"]["kind"] == "full" and s.view(clock.now)["stopping"] is None
    with pytest.raises(SubmissionError, match="during the evaluation"):
        s.handle(requests.Adaptation(frozen=True), clock.now)
    s.handle(requests.SaveModel(nonce=nonce()), clock.now)
    s.handle(requests.Advance(step="evaluation"), clock.now)
    (msg,) = s.handle(requests.Adaptation(frozen=True), clock.now)
    assert isinstance(msg, AdaptationControl) and (msg.participant, msg.interface, msg.frozen) == ("P01", "sip_and_puff", True)
    assert s.view(clock.now)["adaptation_frozen"]
    (msg,) = s.handle(requests.Adaptation(frozen=False), clock.now)
    assert not msg.frozen and not s.state.adaptation_frozen
    assert np.isfinite(s.review_view()["p_um_given_ui"]).all()
