"""`teleassist model`: the verbs a lab uses to manage personalised models, run in process."""

from __future__ import annotations

import json
from pathlib import Path

import msgspec
import pytest
from model_strategies import one_hot_model

from teleassist.cli import main
from teleassist.model.store import ModelStore
from teleassist.model.vocabulary import SNP_POINT_ROBOT
from teleassist.schemas import CalibrationPrompt, CalibrationResponse

LABELS = SNP_POINT_ROBOT.interface.actions


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def study_file(path: Path, subject: str = "007") -> Path:
    """A model in the 2020 study's JSON format (keys in its own order)."""
    doc = json.loads(one_hot_model().to_json())
    path.write_text(
        json.dumps(
            {
                "subject": subject,
                "interface": "sip_and_puff",
                "p_um_given_ui": doc["p_um_given_ui"],
                "p_ui_given_a": doc["p_ui_given_a"],
                "source": {"repo": "r"},
            }
        )
    )
    return path


def calibration_jsonl(path: Path, wrong_answers: int = 0) -> Path:
    common = dict(participant="P09", interface="snp")
    messages: list[object] = []
    pid = 0
    for mode in SNP_POINT_ROBOT.task.modes:
        for action in SNP_POINT_ROBOT.task.actions:
            for k in range(6):
                pid += 1
                answer = SNP_POINT_ROBOT.phi(mode, action)
                if wrong_answers and (mode, action, k) == ("x", "move_p", 0):
                    answer = "Hard Puff"
                messages += [
                    CalibrationPrompt(**common, phase=1, prompt_id=pid, target=action, mode=mode, t_ns=pid),
                    CalibrationResponse(**common, phase=1, prompt_id=pid, response=answer, t_ns=pid),
                ]
    for label in LABELS:
        for _ in range(15):
            pid += 1
            messages.append(CalibrationPrompt(**common, phase=2, prompt_id=pid, target=label, t_ns=pid))
            messages += [
                CalibrationResponse(**common, phase=2, prompt_id=pid, response=x, event_id=pid, t_ns=pid)
                for x in (label, label, label, "Zero Band")
            ]
    path.write_bytes(b"\n".join(msgspec.json.encode(m) for m in messages) + b"\n")
    return path


def test_import_list_show_diff_use_check(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = str(tmp_path / "store")
    src = study_file(tmp_path / "007.json")
    code, out, _ = run(capsys, "model", "import", "argallab-2020", str(src), "--store", store)
    assert code == 0 and out.startswith("007: stored as 007/sip_and_puff/1 ")
    code, out, _ = run(capsys, "model", "import", "argallab-2020", str(src), "--store", store)
    assert "unchanged, already stored as 007/sip_and_puff/1" in out
    code, out, _ = run(capsys, "model", "synth", "paper", "--eta-ui", "0.3", "--eta-um", "0.3", "--participant", "007", "--store", store)
    assert "stored as 007/sip_and_puff/2" in out
    code, out, _ = run(capsys, "model", "list", "--store", store)
    assert out.splitlines()[1].split()[:5] == ["007", "sip_and_puff", "2", "2", "synthetic:paper"]
    code, out, _ = run(capsys, "model", "show", "007/sip_and_puff/1", "--store", store)
    assert "method import:argallab-2020, smoothing 0.01" in out and "proficiency: max L2 distance 0.000" in out
    assert "  t move_p" in out and "p(φm | φi)" in out
    code, out, _ = run(capsys, "model", "show", "007", "--json", "--store", store)
    assert json.loads(out)["metadata"]["method"] == "synthetic:paper"
    code, out, _ = run(capsys, "model", "diff", "007/sip_and_puff/1", "007/sip_and_puff/2", "--store", store)
    assert "p(φi | a, mode): max |Δ| 2.250e-01" in out
    code, out, _ = run(capsys, "model", "use", "007/sip_and_puff/1", "--store", store)
    assert out.strip() == "007/sip_and_puff: now using version 1"
    assert ModelStore(store).current("007", "sip_and_puff").version == 1
    code, out, _ = run(capsys, "model", "export", str(tmp_path / "out"), "--store", store)
    assert out.strip() == f"007/sip_and_puff/1 -> {tmp_path / 'out' / '007.json'}"
    run(capsys, "model", "use", "007/sip_and_puff/2", "--store", store)
    code, _, err = run(capsys, "model", "export", str(tmp_path / "out"), "--store", store)
    assert code == 2 and "exists and differs from 007/sip_and_puff/2; use --force" in err
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "teleassist.user_model", "format_version": 1}')
    code, out, _ = run(capsys, "model", "check", str(src), str(Path(store) / "007/sip_and_puff/v0002.json"), str(bad))
    assert code == 1
    lines = out.splitlines()
    assert lines[0].endswith("ok (007, sip_and_puff/point_robot, import:argallab-2020)") and lines[1].endswith(
        "ok (007, sip_and_puff/point_robot, synthetic:paper)"
    )
    assert lines[2].startswith(f"{bad}: ") and "missing required field" in lines[2]


def test_fit_from_calibration_messages(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = str(tmp_path / "store")
    code, out, _ = run(
        capsys,
        "model",
        "fit",
        "messages",
        str(calibration_jsonl(tmp_path / "cal.jsonl")),
        "--participant",
        "P09",
        "--store",
        store,
        "--counting",
        "per-blow",
    )
    assert code == 0
    assert "proficiency: max L2 distance 0.033" in out and out.rstrip().splitlines()[-1].startswith("P09: stored as P09/sip_and_puff/1")
    model = ModelStore(store).load("P09", "sip_and_puff")
    assert model.metadata.options["counting"] == "per-blow" and model.distortion("Soft Sip")["Soft Sip"] == pytest.approx(1.01 / 1.04)
    code, out, _ = run(
        capsys,
        "model",
        "fit",
        "messages",
        str(calibration_jsonl(tmp_path / "cal2.jsonl", wrong_answers=1)),
        "--participant",
        "P09",
        "--store",
        store,
        "--compare",
        "P09",
    )
    assert "NOT proficient" in out and "compared with P09/sip_and_puff/1: max |Δ| p(φi|a) 1.6" in out
    assert out.rstrip().endswith("not made current")
    assert ModelStore(store).current("P09", "sip_and_puff").version == 1


def test_a_failed_first_fit_is_stored_but_not_in_use(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = str(tmp_path / "store")
    code, out, _ = run(
        capsys,
        "model",
        "fit",
        "messages",
        str(calibration_jsonl(tmp_path / "cal.jsonl", wrong_answers=1)),
        "--participant",
        "P09",
        "--store",
        store,
    )
    assert code == 0 and "NOT proficient" in out and out.rstrip().endswith("not made current")
    code, out, _ = run(capsys, "model", "list", "--store", store)
    assert out.splitlines()[1].split()[:4] == ["P09", "sip_and_puff", "1", "none"]
    code, _, err = run(capsys, "model", "show", "P09", "--store", store)
    assert code == 1 and "no version of P09/sip_and_puff" in err and "is in use" in err
    code, _, err = run(capsys, "model", "export", str(tmp_path / "out"), "--store", store)
    assert code == 2 and "skipped P09/sip_and_puff" in err and not (tmp_path / "out" / "P09.json").exists()


def test_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, _out, err = run(capsys, "model", "show", "nobody", "--store", str(tmp_path))
    assert code == 1 and err.count("\n") == 1 and err.startswith("teleassist: error: no model for participant 'nobody'")
    (tmp_path / "x.jsonl").write_text('{"type": "calibration_prompt"}\n')
    code, _out, err = run(capsys, "model", "fit", "messages", str(tmp_path / "x.jsonl"), "--participant", "P1", "--store", str(tmp_path))
    assert code == 1 and f"{tmp_path / 'x.jsonl'}:1: Object missing required field" in err
    code, _out, err = run(capsys, "model", "fit", "messages", str(tmp_path / "x.jsonl"), "--participant", "P1", "--counting", "sometimes")
    assert code == 2 and "invalid choice: 'sometimes'" in err
