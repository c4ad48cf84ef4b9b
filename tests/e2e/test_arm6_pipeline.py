"""The 6-DoF arm through the live pipeline: `teleassist up` with ``robot = "arm6"`` equals its in-process twin, lands in the lake,
and `teleassist analyze` reports its trials with the arm's metrics (grasp success, the six-axis distance, the arm plan's switches)."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import polars as pl
import pytest
from pipeline_helpers import collect, deployment_file, session_done

from teleassist.analysis import views
from teleassist.bus import Node
from teleassist.cli import main
from teleassist.runtime.config import load_deployment
from teleassist.schemas import AssistanceDecision, Stream, TrialEvent
from teleassist.services.inprocess import outcome_rows, run_in_process

SERVICES = """
[services.logger]
rotate_s = 1.0
[services.inference]
[services.policy]
[services.simulator]
robot = "arm6"
robot_config = { moving_axes = [2] }
speed = 0.0
[services.simulator.schedule]
conditions = ["none", "filter", "corrective"]
trials_per_block = 1
time_limit_s = 60.0
seed = 2
[services.adapter]
[services.adapter.synthetic]
seed = 11
"""


@pytest.mark.slow
def test_an_arm_session_over_the_bus_equals_its_twin_and_is_analysed(tmp_path: Path, bus, session_id: str) -> None:  # type: ignore[no-untyped-def]
    config = deployment_file(tmp_path, bus, session_id, SERVICES)
    deployment = load_deployment(config)
    twin = run_in_process(deployment)
    with Node(service="probe", session=session_id, bus=deployment.bus) as probe:
        for stream in (Stream.TRIAL, Stream.SESSION, Stream.DECISION):
            probe.subscribe(stream)
        proc = subprocess.Popen(
            [sys.executable, "-m", "teleassist", "up", "--config", str(config)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
        )
        try:
            got = collect(probe, session_done(len(twin.trial_events), len(twin.decisions)), timeout_s=180.0)
        finally:
            proc.send_signal(signal.SIGINT)
            out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out
    live = [m for m in got if isinstance(m, TrialEvent)]
    assert outcome_rows(live) == outcome_rows(twin.trial_events)
    assert [(d.outcome, d.output) for d in got if isinstance(d, AssistanceDecision)] == [(d.outcome, d.output) for d in twin.decisions]
    ends = [e for e in live if e.kind == "end"]
    assert [e.condition for e in ends] == ["none", "filter", "corrective"] and ends[-1].success

    lake = tmp_path / "lake"
    con = views.connect(lake)
    states = con.sql(
        "select count(*), count(*) filter (where robot = 'arm6' and mode in ('x','y','z','roll','pitch','yaw','gripper')) from robot_states"
    ).fetchall()[0]
    assert states[0] == states[1] > 0  # every state is the arm's, in its modes
    assert main(["analyze", "--lake", str(lake), "--out", str(tmp_path / "report")]) == 0
    trials = pl.read_csv(tmp_path / "report" / "trials.csv").sort("condition")
    reported = {e.condition: e for e in ends}
    assert sorted(trials["condition"].to_list()) == sorted(reported)
    for row in trials.iter_rows(named=True):
        e = reported[row["condition"]]
        assert row["success"] == e.success and abs(row["final_distance"] - e.final_distance) < 1e-6
        assert row["optimal_mode_switches"] is not None and row["optimal_mode_switches"] >= 1
    task = con.sql("select distinct task from trial_metrics").fetchall()
    assert task == [("arm6",)]
