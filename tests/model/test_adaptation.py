"""Online adaptation: unchanged without evidence, never below the floor, rows normalised, corrected samples refused."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from model_strategies import distributions, one_hot_model

from teleassist.model.adaptation import Adapter, AdaptOptions, update_rows
from teleassist.model.calibration_status import calibration_status
from teleassist.model.inference import InferenceTables
from teleassist.model.user_model import ModelMetadata, UserModel
from teleassist.model.vocabulary import SIP_AND_PUFF, SNP_POINT_ROBOT

ACTIONS = SIP_AND_PUFF.actions


def _model(um: np.ndarray | None = None) -> UserModel:
    um = np.eye(4) * 0.8 + 0.05 if um is None else um
    ui = np.eye(4)[SNP_POINT_ROBOT.phi_of] * 0.96 + 0.01
    return UserModel("P01", SNP_POINT_ROBOT, ui, um, ModelMetadata(method="time-weighted", smoothing=0.01)).with_ref("P01/sip_and_puff/1")


_EVIDENCE = st.lists(
    st.tuples(st.integers(0, 3), distributions(4), st.sampled_from(("passed", "filtered", "corrected")), st.integers(0, 5)), max_size=30
)


@settings(max_examples=60, deadline=None)
@given(
    um=distributions(4, 4),
    evidence=_EVIDENCE,
    forgetting=st.sampled_from((1.0, 0.99, 0.5)),
    floor=st.sampled_from((0.0, 0.01, 0.2)),
    blows=st.booleans(),
)
def test_no_update_takes_a_probability_below_the_floor_and_rows_stay_normalised(um, evidence, forgetting, floor, blows) -> None:
    if np.any(um.sum(axis=-1) == 0):
        return
    adapter = Adapter(_model(um), AdaptOptions(forgetting=forgetting, floor=floor, max_step=0.5))
    for j, posterior, outcome, event in evidence:
        if posterior.sum() <= 0:
            continue
        before = adapter.p_um_given_ui
        adapter.observe(ACTIONS[j], posterior, outcome, event_id=event if blows else None)
        after = adapter.p_um_given_ui
        assert np.all(after >= np.minimum(before, floor) - 1e-12)
        assert np.allclose(after.sum(axis=-1), 1.0, atol=1e-9)
    adapter.flush()
    UserModel.from_json(adapter.model().to_json())  # still a valid model file


@settings(max_examples=30, deadline=None)
@given(um=distributions(4, 4), n=st.floats(0.0, 100.0))
def test_with_lambda_one_and_no_evidence_the_model_is_unchanged(um, n) -> None:
    if np.any(um.sum(axis=-1) == 0):
        return
    p, stats = update_rows(um, np.full(4, n), np.eye(4), np.zeros(4), forgetting=1.0, floor=0.01, max_step=0.05)
    assert np.array_equal(p, um) and np.array_equal(stats, np.full(4, n))
    adapter = Adapter(_model(um), AdaptOptions(forgetting=1.0))
    adapter.flush()
    assert np.array_equal(adapter.model().p_um_given_ui, um) and adapter.updates == 0 and not adapter.should_announce()


def test_corrected_samples_are_refused_and_the_outcome_is_required() -> None:
    adapter = Adapter(_model())
    assert adapter.observe("Hard Puff", [0, 0, 1, 0], "corrected") is False
    assert adapter.refused == 1 and adapter.updates == 0
    with pytest.raises(TypeError):
        adapter.observe("Hard Puff", [0, 0, 1, 0])  # type: ignore[call-arg]
    with pytest.raises(ValueError, match="never learns from corrected"):
        AdaptOptions(learn_from=("passed", "corrected"))
    assert adapter.observe("Hard Puff", [0, 0, 1, 0], "passed") is True
    assert adapter.p_um_given_ui[2, 0] > _model().p_um_given_ui[2, 0]  # Soft Puff's row moved towards Hard Puff


def test_a_blows_samples_count_as_one_piece_of_evidence() -> None:
    per_sample, per_blow = Adapter(_model(), AdaptOptions(max_step=1.0)), Adapter(_model(), AdaptOptions(max_step=1.0))
    for _ in range(40):
        per_sample.observe("Hard Puff", [0, 0, 1, 0], "passed")
        per_blow.observe("Hard Puff", [0, 0, 1, 0], "passed", event_id=7)
    assert per_blow.updates == 0 and per_blow.flush() and per_blow.updates == 1
    assert per_sample.p_um_given_ui[2, 0] > per_blow.p_um_given_ui[2, 0] > _model().p_um_given_ui[2, 0]
    n0 = 15.0
    assert per_blow.p_um_given_ui[2, 0] == pytest.approx(
        (1 - 1 / (n0 * 0.99 + 1)) * 0.05 + 1 / (n0 * 0.99 + 1) * (0.01 / 1.04 + (1 - 4 * 0.01 / 1.04))
    )


def test_drift_is_followed_and_a_new_version_is_announced_with_what_it_came_from() -> None:
    base = _model()
    tables = InferenceTables.from_model(base)
    adapter = Adapter(base)
    announced = []
    rng = np.random.default_rng(0)
    truth = base.p_um_given_ui.copy()
    truth[2] = [0.5, 0.0, 0.5, 0.0]  # soft puffs now register as hard puffs half the time
    for blow in range(300):
        j = int(rng.choice(4, p=truth[2]))
        posterior = np.array(tables.posterior(0, 0, j))  # mode x, a* = move_p (Soft Puff)
        adapter.observe(ACTIONS[j], posterior, "passed", event_id=blow)
        if adapter.should_announce():
            announced.append(adapter.announce(fitted_at=""))
    final = adapter.freeze()
    assert final.p_um_given_ui[2, 0] > 0.3 and len(announced) >= 1 and adapter.pending_change() < adapter.options.announce_change
    record = final.metadata.adaptation
    assert record is not None and record.adapted_from == "P01/sip_and_puff/1" and record.adapted_from_digest == base.digest
    assert final.metadata.method == "time-weighted+adapted" and calibration_status(final).adapted
    assert adapter.observe("Hard Puff", [0, 0, 1, 0], "passed") is False  # frozen


def test_the_initial_strength_comes_from_the_models_prompts() -> None:
    model = one_hot_model()
    assert np.array_equal(Adapter(model).strength, np.full(4, 15.0))
