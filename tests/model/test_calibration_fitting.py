"""Calibration fitting: recovery of a known model as data grows, counting and deadband options, proficiency, data quality."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from model_strategies import one_hot_model, user_models

from teleassist.model.errors import FitError
from teleassist.model.fitting import (
    DistortionTrial,
    FitOptions,
    MappingTrial,
    fit_distortion,
    fit_internal_model,
    fit_model,
    proficiency,
    trials_from_messages,
)
from teleassist.model.user_model import UserModel
from teleassist.model.vocabulary import SIP_AND_PUFF, SNP_POINT_ROBOT
from teleassist.schemas import CalibrationPrompt, CalibrationResponse

MODES, ACTIONS, LABELS = SNP_POINT_ROBOT.task.modes, SNP_POINT_ROBOT.task.actions, SNP_POINT_ROBOT.interface.actions
RAW = FitOptions(smoothing=0.0)


def simulate(
    model: UserModel, prompts: int, samples: int, rng: np.random.Generator
) -> tuple[list[MappingTrial], list[DistortionTrial], list[DistortionTrial]]:
    """Phase 1 answers and Phase 2 sample windows drawn from ``model``; the last list has blows of three equal samples."""
    internal = [
        MappingTrial(mode, action, LABELS[k])
        for m, mode in enumerate(MODES)
        for a, action in enumerate(ACTIONS)
        for k in rng.choice(4, size=prompts, p=model.p_ui_given_a[m, a])
    ]
    windows, blows = [], []
    for i, intended in enumerate(LABELS):
        for drawn in rng.choice(4, size=(prompts, samples), p=model.p_um_given_ui[i]):
            labels = tuple(LABELS[k] for k in drawn)
            windows.append(DistortionTrial(intended, (*labels, "Zero Band", "input stopped")))
            blows.append(
                DistortionTrial(intended, tuple(x for x in labels[:4] for _ in range(3)), tuple(b for b in range(4) for _ in range(3)))
            )
    return internal, windows, blows


@settings(max_examples=6, deadline=None)
@given(user_models(), st.integers(0, 2**32 - 1))
def test_fitting_data_from_a_known_model_recovers_it_as_the_data_grows(model: UserModel, seed: int) -> None:
    rng = np.random.default_rng(seed)
    errors = []
    for prompts in (30, 2000):
        internal, windows, blows = simulate(model, prompts, samples=8, rng=rng)
        ui, _ = fit_internal_model(internal, SNP_POINT_ROBOT, RAW)
        um_time, _, _ = fit_distortion(windows, SIP_AND_PUFF, RAW)
        um_pooled, _, _ = fit_distortion(windows, SIP_AND_PUFF, FitOptions(counting="pooled", smoothing=0.0))
        um_blow, _, _ = fit_distortion(blows, SIP_AND_PUFF, FitOptions(counting="per-blow", smoothing=0.0))
        errors.append(
            max(
                np.abs(x - y).max()
                for x, y in (
                    (ui, model.p_ui_given_a),
                    (um_time, model.p_um_given_ui),
                    (um_pooled, model.p_um_given_ui),
                    (um_blow, model.p_um_given_ui),
                )
            )
        )
    # Five standard errors of a proportion estimated from the smallest per-row sample of the large run.
    assert errors[1] <= 5 * 0.5 / np.sqrt(2000)
    assert errors[1] <= max(errors[0], 1e-12)


def test_smoothing_on_probabilities_reproduces_the_study_and_on_counts_is_lidstone() -> None:
    internal = [MappingTrial(m, a, SNP_POINT_ROBOT.phi(m, a)) for m in MODES for a in ACTIONS for _ in range(6)]
    ui, _ = fit_internal_model(internal, SNP_POINT_ROBOT)
    assert ui[0, 0, 2] == pytest.approx(1.01 / 1.04) and ui[0, 0, 0] == pytest.approx(0.01 / 1.04)  # the study's 0.97115, 0.0096
    ui, _ = fit_internal_model(internal, SNP_POINT_ROBOT, FitOptions(smooth_on="counts"))
    assert ui[0, 0, 2] == pytest.approx(6.01 / 6.04)


def test_deadband_samples_merged_kept_or_dropped() -> None:
    window = ("Soft Sip", "Soft Sip", "Soft-Hard Sip Deadband", "Hard Sip", "Zero Band")
    trials = [DistortionTrial(label, window, (0,) * len(window), (0.1, 0.2, 0.4, 0.6, 0.0)) for label in LABELS]
    merged, labels, _ = fit_distortion(trials, SIP_AND_PUFF, RAW)
    assert labels == LABELS and merged[0].tolist() == pytest.approx([0, 0.5, 0, 0.5])
    kept, labels, _ = fit_distortion(trials, SIP_AND_PUFF, FitOptions(deadband="class", smoothing=0.0))
    assert labels == LABELS + SIP_AND_PUFF.deadband_labels
    assert kept[0].tolist() == pytest.approx([0, 0.25, 0, 0.5, 0, 0.25])
    dropped, labels, rows = fit_distortion(trials, SIP_AND_PUFF, FitOptions(deadband="drop", smoothing=0.0))
    assert dropped[0].tolist() == pytest.approx([0, 1 / 3, 0, 2 / 3])
    assert (rows[0].samples, rows[0].deadband_samples, rows[0].no_command_samples) == (3, 1, 1)
    per_blow, _, rows = fit_distortion(trials, SIP_AND_PUFF, FitOptions(counting="per-blow", smoothing=0.0))
    assert per_blow[0].tolist() == pytest.approx([0, 1, 0, 0])  # the blow peaked in Hard Sip
    assert rows[0].blows == 1


def test_per_blow_without_magnitudes_takes_the_most_frequent_label_and_needs_blow_ids() -> None:
    trial = DistortionTrial("Soft Puff", ("Soft Puff", "Hard Puff", "Soft Puff", "Hard Puff", "Hard Puff"), (0, 0, 0, 1, 1))
    um, _, _ = fit_distortion(
        [trial] * 1 + [DistortionTrial(x, ("Soft Puff",), (0,)) for x in LABELS if x != "Soft Puff"],
        SIP_AND_PUFF,
        FitOptions(counting="per-blow", smoothing=0.0),
    )
    assert um[2].tolist() == pytest.approx([0.5, 0, 0.5, 0])
    with pytest.raises(FitError, match="per-blow counting needs one blow id"):
        fit_distortion([DistortionTrial("Soft Puff", ("Soft Puff",))], SIP_AND_PUFF, FitOptions(counting="per-blow"))


def test_rows_without_data_unknown_labels_and_bad_options_are_clear_errors() -> None:
    internal = [MappingTrial(m, a, SNP_POINT_ROBOT.phi(m, a)) for m in MODES for a in ACTIONS if (m, a) != ("t", "mode_l")]
    with pytest.raises(FitError, match=r"phase 1 has no answered prompt for t/mode_l"):
        fit_internal_model([*internal, MappingTrial("t", "mode_l", None)], SNP_POINT_ROBOT)
    with pytest.raises(FitError, match=r"phase 1 prompt 1 \(x/move_p\): unknown interface action 'Puff'"):
        fit_internal_model([MappingTrial("x", "move_p", "Puff")], SNP_POINT_ROBOT)
    with pytest.raises(FitError, match=r"phase 2 has no usable sample for Hard Sip, Soft Puff, Soft Sip"):
        fit_distortion([DistortionTrial("Hard Puff", ("Hard Puff",)), DistortionTrial("Soft Sip", ("Zero Band",))], SIP_AND_PUFF)
    with pytest.raises(FitError, match=r"unknown counting 'weighted'; expected one of time-weighted, pooled, per-blow"):
        FitOptions(counting="weighted")  # type: ignore[arg-type]
    with pytest.raises(FitError, match="smoothing must be"):
        FitOptions(smoothing=-1)


def test_proficiency_check_and_data_quality_report() -> None:
    good = [MappingTrial(m, a, SNP_POINT_ROBOT.phi(m, a)) for m in MODES for a in ACTIONS for _ in range(6)]
    windows = [DistortionTrial(x, (x,) * 10) for x in LABELS for _ in range(15)]
    result = fit_model("P01", SNP_POINT_ROBOT, good, [*windows, DistortionTrial("Soft Sip", ("Zero Band",))])
    assert result.proficiency.passed and result.proficiency.max_distance == pytest.approx(0.0333, abs=1e-3)
    assert result.quality.unanswered == 1
    assert result.quality.warnings == ("1 of 16 phase 2 prompts for Soft Sip have no usable sample",)
    assert (
        result.model.metadata.method == "time-weighted"
        and result.model.metadata.quality["proficiency_max_l2"] == result.proficiency.max_distance
    )
    assert any(line.strip().startswith("Soft Sip") and " 16 " in line for line in result.quality.lines())
    # One wrong answer out of six for one action already fails the study's 0.22 criterion.
    one_wrong = [*good[1:], MappingTrial("x", "move_p", "Hard Puff")]
    failed = fit_model("P01", SNP_POINT_ROBOT, one_wrong, windows)
    assert not failed.proficiency.passed and failed.proficiency.worst == ("x", "move_p")
    assert "NOT proficient" in failed.quality.warnings[-1]
    assert proficiency(one_hot_model()).max_distance == 0.0


def test_trials_from_calibration_messages() -> None:
    common = dict(participant="P01", interface="snp")
    messages = [
        CalibrationPrompt(**common, phase=1, prompt_id=1, target="move_p", mode="x", t_ns=1),
        CalibrationResponse(**common, phase=1, prompt_id=1, response="Soft Puff", rt_s=1.5, t_ns=2),
        CalibrationPrompt(**common, phase=1, prompt_id=2, target="mode_l", mode="t", t_ns=3),
        CalibrationPrompt(**common, phase=1, prompt_id=2, target="mode_l", mode="t", kind="end", t_ns=4),
        CalibrationPrompt(**common, phase=2, prompt_id=3, target="Hard Sip", t_ns=5),
        CalibrationResponse(**common, phase=2, prompt_id=3, response="Soft Sip", event_id=7, t_ns=7),
        CalibrationResponse(**common, phase=2, prompt_id=3, response="Hard Sip", event_id=7, t_ns=6),
    ]
    internal, distortion = trials_from_messages(messages)
    assert internal == [MappingTrial("x", "move_p", "Soft Puff", 0, 1.5), MappingTrial("t", "mode_l", None, 0, None)]
    assert distortion == [DistortionTrial("Hard Sip", ("Hard Sip", "Soft Sip"), (7, 7))]
