"""The study's calibration recordings and fitted models: readers, and fitting on the real recordings against the study's own fit."""

from __future__ import annotations

import gzip
from pathlib import Path

import pytest

from teleassist.model.errors import DataError, ModelError
from teleassist.model.fitting import FitOptions, fit_model
from teleassist.model.user_model import compare_models
from teleassist.model.vocabulary import SNP_POINT_ROBOT
from teleassist.studies.argallab2020 import fixture_pack
from teleassist.studies.argallab2020.calibration import read_calibration
from teleassist.studies.argallab2020.models import read_any_model, read_study_model

PACK = fixture_pack()
needs_pack = pytest.mark.skipif(PACK is None, reason="argallab-2020 fixture pack not found (set TELEASSIST_ARGALLAB_2020)")
COMMON = "rosbagTimestamp,header,seq,stamp,secs,nsecs,frame_id,"


def q(text: str) -> str:
    """The exporter's quoting: a label is written with literal quotes inside the field."""
    return f'"""{text}"""' if text else "''"


def write_recording(root: Path, *, skip_answer: bool = False) -> Path:
    """A tiny recording in the study's export format: one Phase 1 prompt per (mode, action), one Phase 2 prompt per command."""
    ui, um = root / "p_ui_given_a", root / "p_um_given_ui"
    ui.mkdir(parents=True)
    um.mkdir()
    graphics = ["up", "down", "left", "right", "clockwise", "counterclockwise"] + [
        f"mode_switch_{d}_{k}" for d in ("right", "left") for k in (1, 2, 3)
    ]
    answers = {"up": "3", "down": "4", "left": "4", "right": "3", "clockwise": "3", "counterclockwise": "4"}
    prompts, responses, t = [], [], 1.0
    for n, g in enumerate(graphics):
        prompts.append(f"{t},,{n},,0,0,'',{q(g)}")
        if not (skip_answer and g == "down"):
            responses.append(f"{t + 0.5},,{n},,0,0,'',{q(answers.get(g, '1' if 'right' in g else '2'))}")
        prompts.append(f"{t + 1},,{n},,0,0,'',''" if n != 5 else f"{t + 1},,{n},,0,0,'',{q('hard_puff_training')}")
        t += 2
    (ui / "_action_prompt.csv").write_text(COMMON + "command\n" + "\n".join(prompts) + "\n")
    (ui / "_user_response.csv").write_text(COMMON + "command\n" + "\n".join(responses) + "\n")
    rows, samples, t = [], [], 100.0
    for n, label in enumerate(("Hard Puff", "Hard Sip", "Soft Puff", "Soft Sip")):
        rows += [f"{t},,{2 * n},,0,0,'',{q(label)}", f"{t + 4},,{2 * n + 1},,0,0,'',''"]
        sign = -1 if "Puff" in label else 1
        ramp = [
            ("Zero Band", 0.001),
            ("Soft " + label.split()[1], 0.2),
            (f"Soft-Hard {label.split()[1]} Deadband", 0.4),
            (label, 0.7 if "Hard" in label else 0.25),
        ]
        for k, (lab, p) in enumerate(ramp):
            samples.append(f'{t + 0.1 * (k + 1)},,{k},,0,0,{q(lab)},[{sign * p}],"[0, 0, 0, 0]"')
        samples.append(f'{t + 0.6},,9,,0,0,{q("input stopped")},[-0.0],"[0, 0, 0, 0]"')
        t += 10
    (um / "_command_prompt.csv").write_text(COMMON + "command\n" + "\n".join(rows) + "\n")
    (um / "_joy_sip_puff.csv.gz").write_bytes(gzip.compress((COMMON + "axes,buttons\n" + "\n".join(samples) + "\n").encode()))
    return root


def test_a_recording_in_the_export_format_is_read_and_fitted(tmp_path: Path) -> None:
    recording = read_calibration(write_recording(tmp_path / "S9"))
    assert len(recording.internal) == 12 and {t.block for t in recording.internal} == {0, 1}
    assert all(t.response == SNP_POINT_ROBOT.phi(t.mode, t.action) for t in recording.internal)
    soft_puff = recording.distortion[2]
    assert soft_puff.labels == ("Zero Band", "Soft Puff", "Soft-Hard Puff Deadband", "Soft Puff", "input stopped")
    assert soft_puff.magnitudes[2] == pytest.approx(0.4) and len(set(soft_puff.events)) == 1
    assert set(recording.files) == {
        "p_ui_given_a/_action_prompt.csv",
        "p_ui_given_a/_user_response.csv",
        "p_um_given_ui/_command_prompt.csv",
        "p_um_given_ui/_joy_sip_puff.csv.gz",
    }
    fitted = fit_model("S9", SNP_POINT_ROBOT, recording.internal, recording.distortion, FitOptions(smoothing=0.0)).model
    assert fitted.distortion("Soft Puff") == pytest.approx({"Hard Puff": 1 / 3, "Hard Sip": 0.0, "Soft Puff": 2 / 3, "Soft Sip": 0.0})
    per_blow = fit_model(
        "S9", SNP_POINT_ROBOT, recording.internal, recording.distortion, FitOptions(counting="per-blow", smoothing=0.0)
    ).model
    assert per_blow.distortion("Soft Puff")["Hard Puff"] == 1.0  # the blow peaked in the deadband


def test_unanswered_prompts_and_bad_recordings(tmp_path: Path) -> None:
    recording = read_calibration(write_recording(tmp_path / "S9", skip_answer=True))
    assert [t.response for t in recording.internal if (t.mode, t.action) == ("y", "move_n")] == [None]
    with pytest.raises(DataError, match=r"S8: missing folder p_ui_given_a/"):
        read_calibration(tmp_path / "S8")
    bad = write_recording(tmp_path / "S7")
    (bad / "p_ui_given_a" / "_user_response.csv").write_text(COMMON + 'command\n1.5,,1,,0,0,\'\',"""7"""\n')
    with pytest.raises(DataError, match=r"_user_response.csv:2: unknown answer '7'"):
        read_calibration(bad)


def test_study_model_files_are_validated(tmp_path: Path) -> None:
    (tmp_path / "x.json").write_text('{"subject": "x", "interface": "sip_and_puff", "p_um_given_ui": {}, "p_ui_given_a": {}}')
    with pytest.raises(ModelError, match=r"x.json: p_ui_given_a: missing mode 'x'"):
        read_study_model(tmp_path / "x.json")
    with pytest.raises(ModelError, match=r"y.json: cannot read"):
        read_any_model(tmp_path / "y.json")


@pytest.mark.fixtures
@needs_pack
@pytest.mark.parametrize("subject", ["002", "003", "004"])
def test_the_study_models_import_with_their_provenance(subject: str) -> None:
    assert PACK is not None
    model = read_study_model(PACK / "models" / f"{subject}.json")
    assert model.participant == subject and model.metadata.method == "import:argallab-2020"
    assert model.metadata.source["study_commit"] == "e75d55aa7ad52be2893dcececaeec20e252cb528"
    assert max(model.internal_model(m, a)[SNP_POINT_ROBOT.phi(m, a)] for m in "xyt" for a in SNP_POINT_ROBOT.task.actions) == pytest.approx(
        1.01 / 1.04
    )


@pytest.mark.fixtures
@needs_pack
@pytest.mark.parametrize("subject", ["002", "003"])
def test_fitting_the_real_recordings_reproduces_the_study_fit(subject: str) -> None:
    """Time-weighted counting, deadbands merged into Hard, 0.01 on probabilities: the study's method, within 3e-4."""
    assert PACK is not None
    recording = read_calibration(PACK / "calibration" / subject)
    assert len(recording.internal) == 72 and len(recording.distortion) == 60
    result = fit_model(subject, SNP_POINT_ROBOT, recording.internal, recording.distortion)
    c = compare_models(result.model, read_study_model(PACK / "models" / f"{subject}.json"))
    assert c.max_abs_ui == 0.0
    assert c.max_abs_um < 3.5e-4
    assert result.proficiency.passed and result.quality.unanswered == 0
    pooled = fit_model(subject, SNP_POINT_ROBOT, recording.internal, recording.distortion, FitOptions(counting="pooled"))
    assert compare_models(pooled.model, result.model).max_abs_um > 0.05  # pooling samples is not what the study did


def test_rows_out_of_time_order_are_read_as_if_sorted(tmp_path: Path) -> None:
    """Windows and the bisection of answers into them assume time order; an export need not be in it."""
    ordered = read_calibration(write_recording(tmp_path / "S9"))
    shuffled = write_recording(tmp_path / "S6")
    for name in ("p_ui_given_a/_action_prompt.csv", "p_ui_given_a/_user_response.csv", "p_um_given_ui/_command_prompt.csv"):
        header, *rows = (shuffled / name).read_text().splitlines()
        (shuffled / name).write_text("\n".join([header, *reversed(rows)]) + "\n")
    again = read_calibration(shuffled)
    assert again.internal == ordered.internal and again.distortion == ordered.distortion
