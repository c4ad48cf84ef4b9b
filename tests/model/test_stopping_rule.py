"""The stopping rule of a short calibration: the expected change of one more prompt, and when to stop."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from teleassist.model.fitting import DistortionTrial, FitOptions
from teleassist.model.priors import PoolMember, estimate_prior
from teleassist.model.stopping import DEFAULT_STOP_THRESHOLD, expected_changes, row_change, stopping_check
from teleassist.model.user_model import ModelMetadata, UserModel
from teleassist.model.vocabulary import SIP_AND_PUFF, SNP_POINT_ROBOT

RAW = FitOptions(smoothing=0.0)


@settings(max_examples=50, deadline=None)
@given(counts=st.lists(st.integers(0, 20), min_size=4, max_size=4).filter(lambda c: sum(c) > 0))
def test_without_smoothing_the_expected_change_is_two_one_minus_sum_p_squared_over_n_plus_one(counts: list[int]) -> None:
    c = np.array([counts], dtype=float)
    p, n = c[0] / c.sum(), c.sum()
    assert math.isclose(expected_changes(c, RAW)[0], 2 * (1 - (p**2).sum()) / (n + 1), rel_tol=1e-9, abs_tol=1e-12)


def _prompts(k: int) -> list[DistortionTrial]:
    return [DistortionTrial(x, (x, x, "Zero Band"), (0, 0, 0)) for x in SIP_AND_PUFF.actions for _ in range(k)]


def test_the_rule_waits_for_every_command_then_stops_sooner_with_a_prior() -> None:
    first = stopping_check(_prompts(1)[:3], SIP_AND_PUFF)
    assert first.expected["Soft Sip"] == math.inf and not first.stop and first.next_command == "Soft Sip"
    changes = [max(stopping_check(_prompts(k), SIP_AND_PUFF).expected.values()) for k in (1, 2, 4, 8)]
    assert changes == sorted(changes, reverse=True)
    pool = [np.eye(4) * 0.7 + 0.075, np.eye(4) * 0.85 + 0.0375]
    members = [
        PoolMember(f"M{i}", "", UserModel(f"M{i}", SNP_POINT_ROBOT, np.eye(4)[SNP_POINT_ROBOT.phi_of], um, ModelMetadata(method="t")))
        for i, um in enumerate(pool)
    ]
    prior = estimate_prior(members, SNP_POINT_ROBOT)
    with_prior = stopping_check(_prompts(1), SIP_AND_PUFF, prior=prior)
    assert max(with_prior.expected.values()) < max(
        stopping_check(_prompts(1), SIP_AND_PUFF, FitOptions(smooth_on="counts")).expected.values()
    )
    assert with_prior.stop == (max(with_prior.expected.values()) < DEFAULT_STOP_THRESHOLD)
    assert "threshold 0.1" in with_prior.line()


def test_row_change_is_the_l1_distance_of_each_row() -> None:
    a = np.array([[0.5, 0.5], [1.0, 0.0]])
    assert np.allclose(row_change(a, a[::-1]), [1.0, 1.0]) and np.allclose(row_change(a, a), 0.0)
