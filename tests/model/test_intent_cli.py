"""`teleassist model train-interface` and `teleassist evaluate interface-inference` on synthetic recordings in the 2020 layout."""

from __future__ import annotations

import csv
import hashlib
import importlib.util
from pathlib import Path

import pytest
from intent_data import recording, write_phase2

from teleassist.cli import main
from teleassist.model.intent.storage import IntentStore, load_intent_model


@pytest.fixture(scope="module")
def calibration(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("calibration")
    write_phase2(root, recording("p1", 12, seed=1))
    write_phase2(root, recording("p2", 12, seed=2, distortion=0.5))
    return root


def test_train_interface_writes_a_model_file_with_its_sources(calibration: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "p1.json"
    args = ["model", "train-interface", "--calibration", str(calibration), "--participants", "p1", "--mode", "personal"]
    assert main([*args, "--kind", "logistic", "--out", str(out)]) == 0
    assert f"wrote {out}" in capsys.readouterr().out
    model = load_intent_model(out)
    assert (model.kind, model.participant, model.training.mode, model.training.blows) == ("logistic", "p1", "personal", {"p1": 12})
    raw = calibration / "p1" / "p_um_given_ui" / "_joy.csv.gz"
    assert model.training.sources["p1/p_um_given_ui/_joy.csv.gz"] == hashlib.sha256(raw.read_bytes()).hexdigest()


def test_train_interface_stores_a_pooled_model_in_the_store(calibration: Path, tmp_path: Path) -> None:
    store = tmp_path / "store"
    args = ["model", "train-interface", "--calibration", str(calibration), "--kind", "logistic", "--store", str(store)]
    assert main(args) == 0
    stored = IntentStore(store).current("pooled", "sip_and_puff")
    assert stored.path == store / "pooled" / "sip_and_puff" / "intent-v0001.json"
    assert IntentStore(store).load("pooled", "sip_and_puff").training.blows == {"p1": 12, "p2": 12}


def test_train_interface_fine_tunes_on_the_first_k_blows(calibration: Path, tmp_path: Path) -> None:
    out = tmp_path / "p2.json"
    args = ["model", "train-interface", "--calibration", str(calibration), "--kind", "logistic", "--mode", "finetune"]
    assert main([*args, "--finetune-participant", "p2", "--blows", "3", "--out", str(out)]) == 0
    model = load_intent_model(out)
    assert model.participant == "p2" and model.training.blows == {"p1": 12, "p2": 3} and model.training.base


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--mode", "personal"], "--mode personal trains one participant"),
        (["--mode", "finetune"], "--mode finetune needs --finetune-participant, one of p1, p2"),
        (["--participants", "p7"], "no raw phase-2 recording for participant 'p7'; have p1, p2"),
    ],
)
def test_train_interface_mistakes_are_one_line(calibration: Path, tmp_path: Path, capsys, extra: list[str], message: str) -> None:
    code = main(["model", "train-interface", "--calibration", str(calibration), "--kind", "logistic", "--out", str(tmp_path / "m"), *extra])
    err = capsys.readouterr().err
    assert code in (1, 2) and message in err and len(err.strip().splitlines()) == 1


def test_evaluate_interface_inference_writes_the_table_and_a_figure_per_method(calibration: Path, tmp_path: Path, capsys) -> None:
    out = tmp_path / "eval"
    args = ["evaluate", "interface-inference", "--calibration", str(calibration), "--out", str(out)]
    assert main([*args, "--blows", "1,2", "--folds", "2", "--epochs", "3", "--hidden", "3", "--models", str(tmp_path / "none")]) == 0
    printed = capsys.readouterr()
    rows = list(csv.DictReader((out / "interface_inference.csv").open()))
    assert list(rows[0])[:7] == ["participant", "method", "blows", "accuracy", "accuracy_hard", "accuracy_soft", "macro_f1"]
    methods = {r["method"] for r in rows}
    expected = {"discretiser", "logistic_pooled", "logistic_personal_cv"}
    if importlib.util.find_spec("torch"):
        expected |= {"gru_pooled", "gru_pooled_finetuned_1", "gru_pooled_finetuned_2", "gru_personal_cv"}
    assert methods == expected  # no fitted models given: no distortion_posterior
    for r in rows:
        assert 0.0 <= float(r["accuracy"]) <= 1.0 and r["participant"] in ("p1", "p2")
        if r["method"].startswith("gru_pooled_finetuned_"):
            k = int(r["method"].rsplit("_", 1)[1])
            assert int(r["blows"]) == k and int(r["test_blows"]) == 12 - k
        elif r["method"].endswith("_personal_cv"):
            assert int(r["blows"]) == 6 and int(r["test_blows"]) == 12  # two folds of six prompts
        else:
            assert int(r["blows"]) == 0 and int(r["test_blows"]) == 12
    for m in methods:
        assert (out / f"confusion_{m}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"{m} " in printed.out
    assert "p1: 12 labelled blows (Hard Puff 3, Hard Sip 3, Soft Puff 3, Soft Sip 3); 1 unlabelled" in printed.out
