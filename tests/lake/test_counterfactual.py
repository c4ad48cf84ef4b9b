"""Counterfactual replay: a no-assistance session's measured inputs, re-run through the corrective policy, yield its decisions.

Needs the pipeline services (adapter, inference, policy, simulator); skips where they are not installed.
"""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import polars as pl
import pytest
from lake_helpers import read_all
from pipeline_helpers import collect

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.runtime.service import service_classes
from teleassist.schemas import SessionEvent, Stream

pytestmark = pytest.mark.skipif(
    not {"adapter", "inference", "policy", "simulator"} <= set(service_classes()), reason="the pipeline services are not installed"
)

COMMON = """
lake = "{lake}"
[bus]
rendezvous = "{rendezvous}"
[services.logger]
rotate_s = 0.5
[services.inference]
[services.policy]
"""

LOGGED = (
    'session = "orig"'
    + COMMON
    + """
policy = "none"
[services.simulator]
speed = 0.0
[services.simulator.schedule]
conditions = ["none"]
trials_per_block = 2
[services.adapter]
[services.adapter.synthetic]
seed = 11
eta_um = 0.3
"""
)

COUNTERFACTUAL = 'session = "cf"' + COMMON


def up(tmp_path: Path, name: str, text: str, bus: BusConfig) -> subprocess.Popen[str]:
    config = tmp_path / f"{name}.toml"
    config.write_text(text.format(lake=tmp_path / "lake", rendezvous=bus.rendezvous))
    return subprocess.Popen(
        [sys.executable, "-m", "teleassist", "up", "--config", str(config)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )


def stop(proc: subprocess.Popen[str]) -> None:
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=60)
    assert proc.returncode == 0, out


@pytest.mark.slow
def test_a_no_assistance_session_replayed_through_the_corrective_policy_yields_its_decisions(tmp_path: Path, bus: BusConfig) -> None:
    lake = tmp_path / "lake"
    with Node(service="probe", session="orig", bus=bus) as probe:
        probe.subscribe(Stream.SESSION)
        proc = up(tmp_path, "logged", LOGGED, bus)
        try:
            collect(probe, lambda ms: isinstance(ms[-1], SessionEvent) and ms[-1].kind == "end", timeout_s=120.0)
        finally:
            stop(proc)
    logged = read_all(lake, Stream.DECISION).filter(pl.col("session") == "orig").sort("recv_ns")
    assert logged.height > 0 and set(logged["policy"]) == {"none"}

    with Node(service="probe", session="cf", bus=bus) as probe:
        probe.subscribe(Stream.DECISION)
        proc = up(tmp_path, "counterfactual", COUNTERFACTUAL, bus)
        try:
            assert wait_until(lambda: {"inference", "policy", "logger"} <= {k.split("/")[3] for k in probe.alive()}, 60.0)
            replay = subprocess.run(
                [
                    sys.executable,
                    "-m",
                    "teleassist",
                    "replay",
                    "--lake",
                    str(lake),
                    "--session",
                    "orig",
                    "--as-session",
                    "cf",
                    "--streams",
                    "measured,state,control",
                    "--override",
                    "control.policy=corrective",
                    "--config",
                    str(tmp_path / "counterfactual.toml"),
                ],
                capture_output=True,
                text=True,
                timeout=120,
            )
            assert replay.returncode == 0, replay.stderr
            collect(probe, lambda ms: len(ms) >= logged.height, timeout_s=120.0)  # every logged decision has its counterfactual twin
        finally:
            stop(proc)
    cf = read_all(lake, Stream.DECISION).filter(pl.col("session") == "cf").sort("recv_ns")
    assert cf.height == logged.height
    assert set(cf["policy"]) == {"corrective"}
    assert cf["measured"].to_list() == logged["measured"].to_list()  # the same inputs, decided by another policy
    corrected = cf.filter(pl.col("outcome") == "corrected")
    assert corrected.height > 0 and (corrected["output"] != corrected["measured"]).all()
    passed = cf.filter(pl.col("outcome") == "passed")
    assert passed.height > 0 and (passed["output"] == passed["measured"]).all()
    # the inputs really were the logged ones: inference on a replayed measured action gives the logged result again
    inference = read_all(lake, Stream.INFERENCE).select("session", "measured_seq", "measured", "inferred", "posterior", "entropy")
    orig, again = (inference.filter(pl.col("session") == s).drop("session") for s in ("orig", "cf"))
    both = orig.join(again, on="measured_seq", suffix="_cf")
    assert both.height > 0.9 * orig.height
    for column in ("measured", "inferred", "posterior", "entropy"):
        assert both[column].equals(both[f"{column}_cf"], check_names=False), column
