"""`teleassist evaluate calibration|adaptation` and `teleassist model fit --prior` on the 2020 study's fixture pack."""

from __future__ import annotations

import csv
from pathlib import Path

import pytest

from teleassist.cli import main
from teleassist.model.store import ModelStore

pytestmark = pytest.mark.fixtures


def test_evaluate_calibration_writes_the_table_and_the_plot(
    argallab_pack: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    p = argallab_pack
    argv = [
        "evaluate",
        "calibration",
        "--calibration",
        str(p / "calibration"),
        "--trials",
        str(p / "trials"),
        "--models",
        str(p / "models"),
    ]
    assert main([*argv, "--blows", "1,3,15", "--repeats", "3", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    rows = list(csv.DictReader((tmp_path / "calibration.csv").open()))
    assert {r["participant"] for r in rows} == {"002", "003", "004"} and {r["method"] for r in rows} == {"none", "prior"}
    assert len(rows) == 3 * 2 * 3 and all(0.0 <= float(r["agreement_min"]) <= float(r["agreement_mean"]) <= 1.0 for r in rows)
    assert {r["source"] for r in rows if r["participant"] == "004"} == {"model"}  # no recording: blows drawn from the full model
    full = [r for r in rows if r["method"] == "none" and r["blows_per_command"] == "15" and r["source"] == "recording"]
    assert all(float(r["row_tv"]) < 1e-3 for r in full)  # all 15 prompts, the study's counting: the study's model again
    assert "prior: smallest prompts per command reaching 99% mean agreement" in out and "goal (99% mean agreement" in out
    assert (tmp_path / "calibration.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_evaluate_adaptation_replays_every_participant_from_both_starts(
    argallab_pack: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    trials = tmp_path / "trials"
    (trials / "003").mkdir(parents=True)
    for f in sorted((argallab_pack / "trials" / "003").glob("003_*_assistance_0_*.csv.gz"))[:4]:
        (trials / "003" / f.name).symlink_to(f)
    (trials / "004").mkdir()
    for f in sorted((argallab_pack / "trials" / "004").glob("004_filter_assistance_0_*.csv.gz"))[:2]:
        (trials / "004" / f.name).symlink_to(f)
    assert (
        main(["evaluate", "adaptation", "--trials", str(trials), "--models", str(argallab_pack / "models"), "--out", str(tmp_path / "o")])
        == 0
    )
    rows = list(csv.DictReader((tmp_path / "o" / "adaptation.csv").open()))
    assert [(r["participant"], r["start"]) for r in rows] == [("003", "full"), ("003", "prior"), ("004", "full"), ("004", "prior")]
    assert all(float(r["tv_start"]) == 0.0 for r in rows if r["start"] == "full")
    assert all(int(r["updates"]) > 0 and float(r["tv_end"]) > 0 for r in rows)
    assert "agree adapt" in capsys.readouterr().out


def test_model_fit_with_a_prior_is_a_partial_calibration_and_says_so(
    argallab_pack: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    store = tmp_path / "store"
    argv = ["model", "fit", "argallab-2020", str(argallab_pack / "calibration" / "003"), "--participant", "003", "--store", str(store)]
    assert main([*argv, "--prior", str(argallab_pack / "models")]) == 0
    out = capsys.readouterr().out
    assert "prior: 2 model(s) from folder:" in out and "003.json" not in out.split("prior:")[1].split("\n")[0]  # never their own
    model = ModelStore(store).load("003", "sip_and_puff")
    assert model.metadata.method == "time-weighted+prior" and model.metadata.calibration == "partial" and model.metadata.prior is not None
    assert main(["model", "list", "--store", str(store)]) == 0
    assert "partial" in capsys.readouterr().out
    assert main(["model", "show", "003", "--store", str(store)]) == 0
    assert (
        "calibration: partial (prompts per command: Hard Puff 15, Hard Sip 15, Soft Puff 15, Soft Sip 15; prior of 2 model(s)"
        in capsys.readouterr().out
    )
