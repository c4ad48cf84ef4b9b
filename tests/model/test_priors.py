"""Population priors: the empty pool is the study's smoothing, posteriors are distributions, the pool is read from store, folder and lake."""

from __future__ import annotations

import hashlib
import math
from dataclasses import replace

import msgspec
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from model_strategies import distributions, one_hot_model

from teleassist.model.calibration_status import calibration_status, require_full
from teleassist.model.errors import FitError, ModelError
from teleassist.model.fitting import DistortionTrial, FitOptions, MappingTrial, fit_model
from teleassist.model.prior_pool import guess_kind, pool_from_folder, pool_from_lake, pool_from_store
from teleassist.model.priors import MIN_STRENGTH, PoolMember, estimate_prior, moment_strength
from teleassist.model.store import ModelStore
from teleassist.model.user_model import ModelMetadata, UserModel
from teleassist.model.vocabulary import SIP_AND_PUFF, SNP_POINT_ROBOT

ACTIONS = SIP_AND_PUFF.actions


def _member(name: str, um: np.ndarray, ui: np.ndarray | None = None) -> PoolMember:
    ui = np.eye(4)[SNP_POINT_ROBOT.phi_of] * 0.9 + 0.025 if ui is None else ui
    model = UserModel(name, SNP_POINT_ROBOT, ui, um, ModelMetadata(method="test"))
    return PoolMember(name, model.digest, model)


def _phase1(answers_per_row: int = 1) -> list[MappingTrial]:
    return [
        MappingTrial(mode, action, SNP_POINT_ROBOT.phi(mode, action))
        for mode in SNP_POINT_ROBOT.task.modes
        for action in SNP_POINT_ROBOT.task.actions
        for _ in range(answers_per_row)
    ]


_LABEL_LISTS = st.lists(st.sampled_from((*ACTIONS, "Zero Band", "Soft-Hard Puff Deadband")), min_size=1, max_size=6)


@st.composite
def _phase2(draw: st.DrawFn) -> list[DistortionTrial]:
    trials = []
    for intended in ACTIONS:
        for _ in range(draw(st.integers(1, 3))):
            labels = [*draw(_LABEL_LISTS), intended]  # every prompt has at least one command sample
            trials.append(DistortionTrial(intended, tuple(labels), tuple(range(len(labels)))))
    return trials


@settings(max_examples=40, deadline=None)
@given(
    trials=_phase2(),
    counting=st.sampled_from(("time-weighted", "per-blow", "pooled")),
    smooth_on=st.sampled_from(("probabilities", "counts")),
)
def test_a_prior_of_no_members_is_the_studys_smoothing_exactly(trials: list[DistortionTrial], counting: str, smooth_on: str) -> None:
    options = FitOptions(counting=counting, smooth_on=smooth_on)  # type: ignore[arg-type]
    empty = estimate_prior([], SNP_POINT_ROBOT)
    plain = fit_model("P01", SNP_POINT_ROBOT, _phase1(), trials, options).model
    with_prior = fit_model("P01", SNP_POINT_ROBOT, _phase1(), trials, options, prior=empty).model
    assert np.array_equal(plain.p_um_given_ui, with_prior.p_um_given_ui)
    assert np.array_equal(plain.p_ui_given_a, with_prior.p_ui_given_a)
    assert msgspec.structs.replace(plain.metadata, fitted_at="") == msgspec.structs.replace(with_prior.metadata, fitted_at="")
    assert empty.empty and empty.distortion.strength == 0.0 and calibration_status(with_prior).full


@settings(max_examples=40, deadline=None)
@given(trials=_phase2(), pool=st.lists(distributions(4, 4), min_size=1, max_size=4), smoothing=st.sampled_from((0.01, 0.001)))
def test_posterior_rows_sum_to_one_and_are_positive(trials: list[DistortionTrial], pool: list[np.ndarray], smoothing: float) -> None:
    prior = estimate_prior([_member(f"M{i}", um) for i, um in enumerate(pool)], SNP_POINT_ROBOT, source="test")
    model = fit_model("P01", SNP_POINT_ROBOT, _phase1(), trials, FitOptions(smoothing=smoothing), prior=prior).model
    for table in (model.p_um_given_ui, model.p_ui_given_a):
        assert np.allclose(table.sum(axis=-1), 1.0, atol=1e-12) and table.min() > 0
    assert MIN_STRENGTH <= prior.distortion.strength <= 15
    assert model.metadata.method == "time-weighted+prior" and model.metadata.calibration == "partial"
    assert model.metadata.prior is not None and model.metadata.prior.members == {m.ref: m.digest for m in prior.members}


def test_the_posterior_mean_is_alpha_m_plus_counts_over_alpha_plus_n_before_smoothing() -> None:
    a = np.array([[0.7, 0.1, 0.1, 0.1], [0.1, 0.7, 0.1, 0.1], [0.1, 0.1, 0.7, 0.1], [0.1, 0.1, 0.1, 0.7]])
    b = np.array([[0.5, 0.1, 0.3, 0.1], [0.1, 0.5, 0.1, 0.3], [0.3, 0.1, 0.5, 0.1], [0.1, 0.3, 0.1, 0.5]])
    prior = estimate_prior([_member("A", a), _member("B", b)], SNP_POINT_ROBOT)
    mean = (a + b) / 2
    spread = np.stack([a, b]).var(axis=0, ddof=1).sum()
    assert prior.distortion.estimate == pytest.approx((mean * (1 - mean)).sum() / spread - 1)
    alpha = prior.distortion.strength
    trials = [DistortionTrial(x, (x,), (0,)) for x in ACTIONS] + [DistortionTrial("Soft Puff", ("Hard Puff",), (0,))]
    model = fit_model("P01", SNP_POINT_ROBOT, _phase1(), trials, FitOptions(smoothing=0.0), prior=prior).model
    counts = np.eye(4)
    counts[2, 0] += 1
    expected = (alpha * mean + counts) / (alpha + counts.sum(axis=1, keepdims=True))
    assert np.allclose(model.p_um_given_ui, expected, atol=1e-12)


def test_strength_is_shared_per_table_nan_for_one_member_and_inf_without_spread() -> None:
    row = np.array([[0.8, 0.1, 0.05, 0.05]] * 4)
    assert math.isnan(moment_strength(row[None]))
    assert moment_strength(np.stack([row, row])) == math.inf
    one = estimate_prior([_member("A", row)], SNP_POINT_ROBOT)
    same = estimate_prior([_member("A", row), _member("B", row)], SNP_POINT_ROBOT)
    assert one.distortion.strength == MIN_STRENGTH and same.distortion.strength == 15  # bounded by the members' prompts


def test_a_row_without_data_rests_on_the_prior_and_pooled_counting_is_refused() -> None:
    prior = estimate_prior([_member("A", np.eye(4) * 0.6 + 0.1), _member("B", np.eye(4) * 0.8 + 0.05)], SNP_POINT_ROBOT)
    result = fit_model("P01", SNP_POINT_ROBOT, _phase1(), [DistortionTrial("Soft Puff", ("Soft Puff",), (0,))], prior=prior)
    assert any("Hard Puff has no data: it rests on the prior alone" in w for w in result.quality.warnings)
    with pytest.raises(FitError, match="per-blow or time-weighted"):
        fit_model("P01", SNP_POINT_ROBOT, _phase1(), [], FitOptions(counting="pooled"), prior=prior)


def test_a_prior_from_other_measured_labels_is_refused() -> None:
    labels = (*ACTIONS, *SIP_AND_PUFF.deadband_labels)
    model = UserModel(
        "A", SNP_POINT_ROBOT, np.eye(4)[SNP_POINT_ROBOT.phi_of], np.full((4, 6), 1 / 6), ModelMetadata(method="t"), measured_labels=labels
    )
    member = PoolMember("A", model.digest, model)
    with pytest.raises(ModelError, match="measured labels"):
        estimate_prior([member], SNP_POINT_ROBOT)


def test_partial_models_are_visible_and_refused_where_a_full_calibration_is_needed() -> None:
    prior = estimate_prior([_member("A", np.eye(4) * 0.6 + 0.1), _member("B", np.eye(4) * 0.8 + 0.05)], SNP_POINT_ROBOT, source="folder:x")
    trials = [DistortionTrial(x, (x,), (0,)) for x in ACTIONS]
    model = fit_model("P01", SNP_POINT_ROBOT, _phase1(), trials, prior=prior).model
    status = calibration_status(model)
    assert not status.full and status.prompts == dict.fromkeys(ACTIONS, 1) and status.prior_members == 2
    assert status.line().startswith(
        "calibration: partial (prompts per command: Hard Puff 1, Hard Sip 1, Soft Puff 1, Soft Sip 1; prior of 2"
    )
    with pytest.raises(ModelError, match="not a full calibration"):
        require_full(model)
    require_full(one_hot_model())
    back = UserModel.from_json(model.to_json())
    assert back.metadata == model.metadata


def _lake_with(lake, models: list[tuple[str, UserModel]]) -> None:
    import pyarrow.parquet as pq

    from teleassist.lake import layout
    from teleassist.lake.arrow import to_table
    from teleassist.schemas import Stream, UserModelAnnouncement

    for n, (session, model) in enumerate(models):
        data = model.to_json()
        ann = UserModelAnnouncement(
            participant=model.participant,
            interface=model.interface,
            version="1",
            digest=hashlib.sha256(data).hexdigest(),
            model_json=data.decode(),
            session=session,
            seq=0,
            t_ns=1000 + n,
        )
        table = to_table(Stream.MODEL, [(f"teleassist/{session}/model/sip_and_puff", 1000 + n, ann)])
        path = layout.partition_dir(lake, Stream.MODEL, session) / layout.part_name(1000 + n, "test", 0)
        layout.write_atomic(path, lambda tmp, table=table: pq.write_table(table, tmp))


def test_the_pool_reads_from_a_store_a_folder_and_a_lake_and_leaves_out_the_participant(tmp_path) -> None:
    a, b = one_hot_model("A"), replace(one_hot_model("B"), p_um_given_ui=np.full((4, 4), 0.25))
    store = ModelStore(tmp_path / "store")
    for m in (a, b):
        store.save(m)
    folder = tmp_path / "folder"
    folder.mkdir()
    for m in (a, b):
        (folder / f"{m.participant}.json").write_bytes(m.to_json())
    lake = tmp_path / "lake"
    _lake_with(lake, [("s1", a), ("s2", b)])
    for reader, where, kind in (
        (pool_from_store, store.root, "store"),
        (pool_from_folder, folder, "folder"),
        (pool_from_lake, lake, "lake"),
    ):
        members = reader(where, "sip_and_puff", exclude={"B"})
        assert [m.model.participant for m in members] == ["A"] and members[0].digest == a.digest
        assert guess_kind(where) == kind
    partial = fit_model(
        "C",
        SNP_POINT_ROBOT,
        _phase1(),
        [DistortionTrial(x, (x,), (0,)) for x in ACTIONS],
        prior=estimate_prior(pool_from_folder(folder, "sip_and_puff"), SNP_POINT_ROBOT),
    ).model
    (folder / "C.json").write_bytes(partial.to_json())
    assert sorted(m.model.participant for m in pool_from_folder(folder, "sip_and_puff")) == ["A", "B"]  # a partial model is never pooled
