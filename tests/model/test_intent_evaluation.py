"""The goal-free baselines of the interface-inference evaluation and its scores."""

from __future__ import annotations

import numpy as np
import pytest

from teleassist.model.intent.blows import Blow
from teleassist.model.intent.evaluation import NONE, discretiser_answers, distortion_answers, macro_f1, prompt_folds, score
from teleassist.schemas import MeasuredAction, SipPuffSample

LABELS = ("Hard Puff", "Hard Sip", "Soft Puff", "Soft Sip")


def _blow(commands: list[tuple[str, int]], label: str = "Soft Sip", prompt: int = 0) -> Blow:
    """A blow whose samples carry ``command`` for ``ms`` each ("" = no command)."""
    samples, actions, t = [], [], 1_000_000
    for command, ms in commands:
        samples.append(SipPuffSample(interface="s", pressure=0.1, buttons=[0, 1], origin_ns=t))
        actions.append((MeasuredAction(interface="s", action=command, event_id=1),))
        t += ms * 1_000_000
    return Blow("p", "sip_and_puff", 1, tuple(samples), tuple(actions), 0.0, label, prompt)


def test_the_discretisers_answer_is_the_command_held_longest_so_far() -> None:
    blow = _blow([("", 5), ("Soft Sip", 10), ("Hard Sip", 4), ("Hard Sip", 4), ("Hard Sip", 4), ("Soft Sip", 1)])
    answers = discretiser_answers(blow, LABELS)
    # nothing yet; Soft Sip; Soft Sip held 10 ms vs Hard Sip 0; 10 vs 4; 10 vs 8; 10 vs 12 ms: Hard Sip
    assert answers.tolist() == [NONE, 3, 3, 3, 3, 1]


def test_the_distortion_posterior_maps_the_measured_command_through_the_flat_prior_argmax() -> None:
    p_um_given_ui = np.array(  # rows φi, columns φm: a measured hard sip is more likely an intended soft sip
        [[0.9, 0.0, 0.1, 0.0], [0.0, 0.3, 0.0, 0.7], [0.1, 0.0, 0.9, 0.0], [0.0, 0.6, 0.0, 0.4]]
    )
    blow = _blow([("", 1), ("Hard Sip", 10), ("Soft Sip", 1)])
    measured = discretiser_answers(blow, LABELS)
    assert measured.tolist() == [NONE, 1, 1]
    assert distortion_answers(blow, LABELS, p_um_given_ui).tolist() == [NONE, 3, 3]


def test_scores_count_the_end_of_blow_answer_and_every_sample() -> None:
    blows = [_blow([("", 1)] * 4, "Soft Sip"), _blow([("", 1)] * 2, "Hard Puff")]
    answers = [np.array([NONE, 3, 3, 3]), np.array([0, 2])]
    s = score("p", "m", 0, blows, answers, LABELS)
    assert (s.accuracy, s.accuracy_soft, s.accuracy_hard) == (0.5, 1.0, 0.0)
    assert s.sample_accuracy == pytest.approx((0.75 + 0.5) / 2) and s.test_blows == 2
    assert s.macro_f1 == pytest.approx(np.mean([0.0, 0.0, 1.0]))  # Hard Puff missed, Soft Puff wrongly named, Soft Sip right
    assert macro_f1(np.array([0, 1]), np.array([0, 1]), 4) == 1.0


def test_folds_split_the_prompts_not_the_blows() -> None:
    blows = [_blow([("", 1)], prompt=p) for p in (0, 0, 1, 2, 3, 4, 5, 5)]
    folds = prompt_folds(blows, 3, np.random.default_rng(0))
    assert len(folds) == 3 and set().union(*folds) == set(range(6))
    assert all(not (a & b) for i, a in enumerate(folds) for b in folds[i + 1 :])
