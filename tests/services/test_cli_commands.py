"""`teleassist status` against running services, `teleassist demo` end to end, and the demo's summary."""

from __future__ import annotations

import subprocess
import sys
import tomllib
from pathlib import Path

import msgspec
import pytest
from pipeline_helpers import Services, deployment, deployment_file

from teleassist.bus import BusConfig
from teleassist.cli import main
from teleassist.cli.demo_cmd import summary
from teleassist.cli.status_cmd import collect
from teleassist.schemas import Heartbeat, TrialEvent


def test_status_lists_every_expected_service_and_fails_when_one_is_missing(
    tmp_path: Path, bus: BusConfig, session_id: str, services: Services, capsys: pytest.CaptureFixture[str]
) -> None:
    dep = deployment(bus, session_id, tmp_path / "lake", {"policy": {}, "simulator": {"clock": "wall"}})
    services.start(dep, "policy")
    services.start(dep, "simulator")
    both = deployment_file(tmp_path, bus, session_id, "[services.policy]\n[services.simulator]\n")
    assert main(["status", "--config", str(both), "--wait", "0.3"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"session {session_id}"
    rows = {line.split()[0]: line.split() for line in out[2:]}
    assert rows["policy"][1:3] == ["policy", "ok"] and rows["simulator"][1:3] == ["simulator", "ok"] and "ms" in rows["policy"]
    three = deployment_file(tmp_path, bus, session_id, "[services.policy]\n[services.simulator]\n[services.inference]\n")
    assert main(["status", "--config", str(three), "--wait", "0.3"]) == 1
    rows = {line.split()[0]: line.split() for line in capsys.readouterr().out.splitlines()[2:]}
    assert rows["inference"][1:3] == ["inference", "missing"]


def test_status_verdicts_from_tokens_and_heartbeats() -> None:
    beat = Heartbeat(service="policy", instance="policy", interval_s=0.05, pid=7, uptime_s=3.0)
    tokens = ["teleassist/s/alive/policy/policy", "teleassist/s/alive/inference/inference", "teleassist/s/alive/logger/logger"]
    beats = {"policy": (beat, 10.0), "inference": (msgspec.structs.replace(beat, instance="inference"), 9.0)}
    verdicts = {
        s.instance: s.verdict
        for s in collect({"policy": "policy", "inference": "inference", "simulator": "simulator"}, tokens, beats, now=10.05)
    }
    assert verdicts == {"policy": "ok", "inference": "stalled", "simulator": "missing", "logger": "alive"}


def test_the_demo_summarises_per_trial_and_per_condition() -> None:
    def end(trial: str, condition: str, success: bool, time_s: float) -> TrialEvent:
        return TrialEvent(
            kind="end", trial_id=trial, condition=condition, block=0, success=success, time_s=time_s, mode_switches=5, steps=10
        )

    text = summary(
        [
            TrialEvent(kind="start", trial_id="a"),
            end("a", "none", True, 12.0),
            end("b", "none", False, 50.0),
            end("c", "filter", True, 10.0),
        ]
    )
    lines = text.splitlines()
    assert lines[0].split() == ["trial", "block", "condition", "result", "time", "s", "distance", "switches", "steps"]
    assert lines[1].split()[:5] == ["a", "0", "none", "success", "12.00"] and lines[2].split()[3] == "failed"
    per_condition = {line.split()[0]: line.split() for line in lines[5:]}
    assert per_condition["none"][1:4] == ["2", "1/2", "31.00"] and per_condition["filter"][1:3] == ["1", "1/1"]
    assert summary([]) == "no trial finished"


@pytest.mark.slow
def test_teleassist_demo_runs_a_session_and_prints_its_summary(tmp_path: Path, bus: BusConfig, session_id: str) -> None:
    config = deployment_file(
        tmp_path,
        bus,
        session_id,
        (
            "[services.inference]\n[services.policy]\n[services.simulator]\nspeed = 0.0\n"
            "[services.simulator.schedule]\ntrials_per_block = 1\n[services.adapter]\n"
        ),
    )
    done = subprocess.run(
        [sys.executable, "-m", "teleassist", "demo", "--config", str(config), "--duration", "90"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    lines = done.stdout.splitlines()
    start = next(i for i, line in enumerate(lines) if line.startswith("trial ") and "condition" in line) + 1
    end = next(i for i, line in enumerate(lines) if line.startswith("every message of session"))
    table = [row for row in lines[start:end] if row.strip()]
    assert [row.split()[2] for row in table[:3]] == ["none", "filter", "corrective"]
    assert [row.split()[0] for row in table[-3:]] == ["none", "filter", "corrective"]
    lake = tomllib.loads(config.read_text())["lake"]
    assert lines[end] == f"every message of session {session_id} is in {lake}/ (Parquet); next:"
    assert lines[end + 2].strip() == f"teleassist analyze --lake {lake} --out {lake}-report"
