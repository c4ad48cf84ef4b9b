"""The decision checker on folders in the study's trial-log format: synthetic logs, tampered logs, and the real fixtures."""

from __future__ import annotations

import csv
import gzip
import io
import json
import math
from pathlib import Path

import numpy as np
import pytest

from teleassist.cli import main
from teleassist.model.noise import synthetic_model
from teleassist.model.vocabulary import SNP_POINT_ROBOT
from teleassist.studies.argallab2020 import fixture_pack
from teleassist.studies.argallab2020.trials import (
    BASE_COLUMNS,
    INFERENCE_COLUMNS,
    TrialFile,
    button_label,
    find_trials,
    logged_inferences,
    read_trial,
)
from teleassist.studies.argallab2020.verify import verify_decisions

PACK = fixture_pack()
needs_pack = pytest.mark.skipif(PACK is None, reason="argallab-2020 fixture pack not found (set TELEASSIST_ARGALLAB_2020)")
HEADER = list(BASE_COLUMNS[:14]) + list(INFERENCE_COLUMNS) + list(BASE_COLUMNS[14:])
LABELS = SNP_POINT_ROBOT.interface.actions
MODEL = synthetic_model("paper", 0.4, 0.5, seed=1, participant="S1")


def study_decision(mode: str, a_star: str, measured: str, policy: str, epsilon: float = 0.9) -> dict[str, str]:
    """The logged inference columns, computed here by hand (independently of teleassist's tables)."""
    m, a, j = SNP_POINT_ROBOT.task.mode_index(mode), SNP_POINT_ROBOT.task.action_index(a_star), LABELS.index(measured)
    w = [MODEL.p_um_given_ui[i, j] * MODEL.p_ui_given_a[m, a, i] for i in range(4)]
    p = [x / sum(w) for x in w]
    best = LABELS[p.index(max(p))]
    h = -sum(x * math.log2(x + 1e-300) for x in p) / 2
    change = best != measured and h <= epsilon
    out = ("Zero Band" if policy == "filter" else best) if change else measured
    return {
        "optimal_a": a_star,
        "u_intended": best,
        "normalized_h": f"{h:.12g}",
        "u_corrected": out,
        "is_corrected_or_filtered": str(change),
        "is_u_intended_equals_um": str(best == measured),
    }


def trial_rows(policy: str, seed: int, *, race: bool = False, cut_off: bool = False) -> list[dict[str, str]]:
    rng = np.random.default_rng(seed)
    rows = [{"time": "0.0", "trial_marker": "start"}]
    t = 0.0
    mode = "x"
    for k in range(40):
        t += 0.01
        if k % 10 == 0:
            mode = SNP_POINT_ROBOT.task.modes[k // 10 % 3]
            rows.append(
                {
                    "time": f"{t:.6f}",
                    "robot_state_mode": mode,
                    "discrete_location": f"p{k // 10}",
                    "robot_continuous_position": "[22.5, 5.0]",
                }
            )
        measured = LABELS[rng.integers(4)]
        a_star = SNP_POINT_ROBOT.task.actions[rng.integers(4)]
        before = {"time": f"{t + 0.001:.6f}", "sip_puff_before_frame_id": measured}
        inference = {"time": f"{t + 0.004:.6f}", **study_decision(mode, a_star, measured, policy)}
        after = {"time": f"{t + 0.005:.6f}", "sip_puff_frame_id": inference["u_corrected"], "sip_puff_axes": "[-0.1]"}
        if race and k == 5:  # the next sample's before-row arrives before this inference row
            rows += [before]
            rows += [{"time": f"{t + 0.002:.6f}", "sip_puff_before_frame_id": "Zero Band"}]
            rows += [inference, after]
        else:
            rows += [before, inference, after]
    if cut_off:
        rows.append({"time": f"{t + 0.02:.6f}", "sip_puff_before_frame_id": "Soft Puff"})
    rows.append({"time": f"{t + 0.03:.6f}", "trial_marker": "end"})
    return rows


def write_log(path: Path, rows: list[dict[str, str]], header: list[str] = HEADER) -> Path:
    buf = io.StringIO()
    writer = csv.DictWriter(buf, header, restval="", lineterminator="\n")
    writer.writeheader()
    writer.writerows({k: v for k, v in r.items() if k in header} for r in rows)
    data = buf.getvalue().encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(gzip.compress(data) if path.suffix == ".gz" else data)
    return path


def study_folder(root: Path) -> tuple[Path, Path]:
    trials, models = root / "trials", root / "models"
    write_log(trials / "S1" / "S1_filter_assistance_0_3.csv.gz", trial_rows("filter", 1, race=True))
    write_log(trials / "S1" / "S1_corrective_assistance_1_4.csv", trial_rows("corrective", 2, cut_off=True))
    write_log(trials / "S1" / "S1_no_assistance_0_5.csv", trial_rows("filter", 3), header=list(BASE_COLUMNS))
    write_log(trials / "S2" / "S2_corrective_assistance_0_1.csv", trial_rows("corrective", 4))
    models.mkdir()
    (models / "S1.json").write_bytes(MODEL.to_json())
    return trials, models


def test_every_decision_of_a_synthetic_study_matches(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trials, models = study_folder(tmp_path)
    code = main(["verify-decisions", "--trials", str(trials), "--models", str(models)])
    out = capsys.readouterr().out.splitlines()
    assert code == 0
    assert out[-1] == "matched 80 of 80 decisions (100%)"
    assert out[1].split()[:4] == ["S1", "2", "80", "80"]
    assert out[2].startswith("S2") and f"skipped: no model {models / 'S2.json'}" in out[2]
    assert "  S1: 1 at p3, cut off by the end marker" in out


def test_a_tampered_log_is_caught_field_by_field(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trials, models = study_folder(tmp_path)
    path = trials / "S1" / "S1_corrective_assistance_1_4.csv"
    rows = list(csv.DictReader(path.open()))
    target = next(r for r in rows if r["u_corrected"])
    target["u_corrected"] = next(x for x in LABELS if x != target["u_corrected"])
    target["normalized_h"] = str(float(target["normalized_h"]) + 0.01)
    write_log(path, rows)
    code = main(["verify-decisions", "--trials", str(trials), "--models", str(models)])
    out = capsys.readouterr().out
    assert code == 1
    assert out.splitlines()[-1] == "matched 79 of 80 decisions (98.75%)"
    assert "[normalized_h, u_corrected]" in out and "S1_corrective_assistance_1_4.csv" in out


def test_pairing_is_first_in_first_out(tmp_path: Path) -> None:
    trials, _ = study_folder(tmp_path)
    trial = TrialFile.parse(trials / "S1" / "S1_filter_assistance_0_3.csv.gz")
    assert trial is not None and (trial.subject, trial.policy, trial.block, trial.trial) == ("S1", "filter", 0, 3)
    log = logged_inferences(trial)
    assert len(log) == 40 and all(log.measured) and not log.unanswered
    assert sorted(find_trials(trials)) == ["S1", "S2"]


def test_bad_logs_give_one_clear_error(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    trials, models = study_folder(tmp_path)
    write_log(
        trials / "S1" / "S1_filter_assistance_0_3.csv.gz", trial_rows("filter", 1), header=[h for h in HEADER if h != "robot_state_mode"]
    )
    code = main(["verify-decisions", "--trials", str(trials), "--models", str(models)])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1
    assert "S1_filter_assistance_0_3.csv.gz: missing column 'robot_state_mode'" in err
    code = main(["verify-decisions", "--trials", str(tmp_path / "nothing"), "--models", str(models)])
    assert code == 1 and "not a folder of trial logs" in capsys.readouterr().err
    (models / "S1.json").write_text(json.dumps({"subject": "S1"}))
    code = main(["verify-decisions", "--trials", str(trials), "--models", str(models)])
    assert code == 1 and "S1.json: not a 2020-study model file" in capsys.readouterr().err


@pytest.mark.fixtures
@needs_pack
def test_fixture_subjects_match_every_logged_decision(capsys: pytest.CaptureFixture[str]) -> None:
    assert PACK is not None
    report = verify_decisions(PACK / "trials", PACK / "models")
    assert [(s.subject, s.trials) for s in report.subjects] == [("002", 24), ("003", 24), ("004", 24)]
    assert report.decisions == 129_688 and report.matched == report.decisions
    assert report.summary() == "matched 129688 of 129688 decisions (100%)"
    # Every measured command without an inference event is at the goal (p4) or cut off by the end marker.
    for s in report.subjects:
        assert all(k.startswith("at p4") or k.endswith("cut off by the end marker") for k in s.unanswered)
    code = main(["verify-decisions", "--trials", str(PACK / "trials"), "--models", str(PACK / "models")])
    assert code == 0 and capsys.readouterr().out.splitlines()[-1] == "matched 129688 of 129688 decisions (100%)"


def test_button_order_is_not_the_canonical_order() -> None:
    assert (
        button_label("[0, 0, 0, 1]") == "Hard Sip" and button_label("[0, 1, 0, 0]") == "Soft Puff" and button_label("[0, 0, 0, 0]") is None
    )
    with pytest.raises(Exception, match="not a one-hot list of 4"):
        button_label("[1, 1, 0, 0]")


@pytest.mark.fixtures
@needs_pack
def test_fixture_buttons_agree_with_the_after_labels() -> None:
    assert PACK is not None
    frame = read_trial(PACK / "trials" / "002" / "002_corrective_assistance_0_5.csv.gz")
    rows = frame.filter(frame["sip_puff_buttons"].is_not_null()).select("sip_puff_frame_id", "sip_puff_buttons").rows()
    assert len(rows) > 1000
    for label, buttons in rows:
        assert button_label(buttons) == (label if label in LABELS else None)
