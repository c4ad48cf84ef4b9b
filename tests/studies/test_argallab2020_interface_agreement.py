"""The interface form over the 2020 assisted trials: every logged decision is compared, causally, with a model that never saw the participant."""

from __future__ import annotations

from pathlib import Path

import pytest

from teleassist.cli import main
from teleassist.schemas import AssistanceDecision, Stream
from teleassist.studies.argallab2020.importer import subject_job, subject_messages
from teleassist.studies.argallab2020.interface_agreement import agreement, intent_models

pytestmark = pytest.mark.fixtures


@pytest.mark.slow
def test_every_logged_decision_is_compared_with_a_model_trained_on_the_other_participant(argallab_pack: Path) -> None:
    models = intent_models(argallab_pack / "calibration", ["003"])
    assert models["003"].training.participants == ("002",)  # never the participant it is evaluated on
    rows = agreement(argallab_pack, "003", models["003"])
    _, messages = subject_messages(subject_job(argallab_pack, "003"))
    logged = [m for _, _, m in messages[Stream.DECISION] if isinstance(m, AssistanceDecision) and m.measured]
    assert {r.policy: r.events for r in rows} == {p: sum(d.policy == p for d in logged) for p in ("filter", "corrective")}
    for r in rows:
        assert r.logged_interventions + r.logged_passes == r.events
        assert 0 <= r.also_intervened <= r.logged_interventions and 0 <= r.also_passed <= r.logged_passes
        assert r.also_intervened + r.also_passed <= r.agree + r.logged_passes  # agreeing on a pass is passing
        assert 0.0 < r.agreement < 1.0 and r.no_result < 0.01 * r.events


@pytest.mark.slow
def test_the_command_writes_the_table(argallab_pack: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["evaluate", "interface-agreement", "--src", str(argallab_pack), "--participants", "002", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "002         filter     003" in out and (tmp_path / "interface_agreement.csv").is_file()
    assert main(["evaluate", "interface-agreement", "--src", str(argallab_pack), "--participants", "009", "--out", str(tmp_path)]) == 2
    assert "no trial logs for participant '009'" in capsys.readouterr().err
