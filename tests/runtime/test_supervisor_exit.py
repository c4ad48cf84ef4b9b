"""`up` tells the truth: a service that keeps exiting or is given up makes the run exit 1; a silent stage ends with a warning."""

from __future__ import annotations

import io
import sys
from pathlib import Path

import pytest

from teleassist.cli import main
from teleassist.runtime.supervisor import Backoff, ChildSpec, State, Supervisor

FAST = Backoff(initial_s=0.01, maximum_s=0.02, reset_after_s=30.0, max_restarts=2)


def child(name: str, code: str) -> ChildSpec:
    return ChildSpec(name, "probe", [sys.executable, "-c", code])


SLEEPS = "import time; time.sleep(30)"
CRASHES = "import sys; print('teleassist: error: lab.toml: [services.policy] epsilon: Expected `float` <= 1.0, got 7'); sys.exit(2)"


def test_a_child_that_keeps_exiting_is_given_up_and_the_run_exits_1(tmp_path: Path) -> None:
    out = io.StringIO()
    sup = Supervisor([child("fine", SLEEPS), child("policy", CRASHES)], log_dir=tmp_path, backoff=FAST, out=out)
    assert sup.run(20.0) == 1
    text = out.getvalue()
    assert "policy exited with code 2; restarting in 0.0 s" in text and "[services.policy] epsilon: Expected `float` <= 1.0, got 7" in text
    assert "policy exited with code 2 3 times in a row; giving up and stopping the session" in text  # long before the 20 s
    fine, policy = sup.children
    assert policy.state is State.FAILED and policy.restarts == 2 and fine.healthy and not policy.healthy
    assert sup.verdict().startswith("policy was given up (log: ") and sup.verdict().endswith("got 7")
    assert [row.split()[:5] for row in sup.summary().splitlines()[1:]] == [
        ["fine", "probe", "0", "-15", "ok"],
        ["policy", "probe", "2", "2", "failed"],
    ]


def test_one_crash_the_child_recovers_from_is_what_restarts_are_for(tmp_path: Path) -> None:
    once = f"import os, sys, time; p = {str(tmp_path / 'ran')!r}; first = not os.path.exists(p); open(p, 'a').close(); sys.exit(1) if first else time.sleep(30)"
    sup = Supervisor([child("flaky", once)], log_dir=tmp_path, backoff=FAST, out=io.StringIO())
    assert sup.run(2.0) == 0 and sup.children[0].exits == 1 and sup.children[0].restarts == 1


def test_a_child_down_at_the_end_of_a_duration_run_makes_it_exit_1(tmp_path: Path) -> None:
    slow = Backoff(initial_s=30.0, maximum_s=30.0, max_restarts=5)
    sup = Supervisor([child("late", "import sys, time; time.sleep(0.3); sys.exit(3)")], log_dir=tmp_path, backoff=slow, out=io.StringIO())
    assert sup.run(1.5) == 1
    assert sup.children[0].down_at_end and "late exited 1 time, and was not running at the end" in sup.verdict()


@pytest.mark.slow
def test_up_exits_1_with_its_table_when_a_service_keeps_exiting(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "dev").mkdir()
    path = tmp_path / "lab.toml"
    path.write_text(f'lake = "{tmp_path / "lake"}"\n[services.adapter]\nsource = "device"\ndevice = {{ dev_dir = "{tmp_path / "dev"}" }}\n')
    # Given up after its sixth quick exit (~25 s idle, longer loaded), which ends the session long before the duration.
    assert main(["up", "--config", str(path), "--duration", "180"]) == 1
    out = capfd.readouterr().out
    assert "adapter exited with code 1; restarting in 0.5 s" in out and "found no device at all; devices found: none" in out
    assert "adapter exited with code 1 6 times in a row; giving up and stopping the session" in out
    header, row = out.split("[up] all services stopped\n", 1)[1].splitlines()[:2]
    assert header.split() == ["instance", "service", "restarts", "last", "exit", "state", "pids"]
    assert row.split()[:5] == ["adapter", "adapter", "5", "1", "failed"]
    assert "not every service ran through:\nadapter was given up (log: " in out


@pytest.mark.slow
def test_a_session_whose_stages_stayed_silent_warns_and_fails(tmp_path: Path, capfd: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "lab.toml"
    path.write_text(
        f'lake = "{tmp_path / "lake"}"\n[services.adapter]\nsource = "bus"\n[services.simulator]\nclock = "wall"\nschedule = {{ trials = "study" }}\n'
    )
    assert main(["up", "--config", str(path), "--duration", "6"]) == 1  # a session that did nothing is a failure
    out = capfd.readouterr().out
    assert "[up] warning: the adapter (adapter) published no measured action in this session: no input reached the pipeline" in out
    assert "[up] warning: the simulator (simulator) applied no command in this session: the robot never moved or switched mode" in out
