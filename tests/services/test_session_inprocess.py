"""The in-process composition of the pipeline's cores: whole seeded sessions, deterministic, under none, filter and corrective."""

from __future__ import annotations

from collections import Counter
from pathlib import Path
from typing import Any

import pytest
from pipeline_helpers import deployment

from teleassist.bus import BusConfig
from teleassist.errors import ConfigError
from teleassist.services.inprocess import outcome_rows, run_in_process


def session(tmp_path: Path, *, seed: int = 7, eta_um: float = 0.2, **simulator: Any) -> Any:
    services = {
        "inference": {},
        "policy": {},
        "simulator": {"schedule": {"trials_per_block": 2}, **simulator},
        "adapter": {"synthetic": {"seed": seed, "eta_um": eta_um}},
    }
    return deployment(BusConfig(), "s", tmp_path / "lake", services)


def test_a_seeded_session_completes_every_trial_under_each_condition_and_repeats_exactly(tmp_path: Path) -> None:
    first, again = run_in_process(session(tmp_path)), run_in_process(session(tmp_path))
    ends = [e for e in first.trial_events if e.kind == "end"]
    assert first.finished and [e.condition for e in ends] == ["none", "none", "filter", "filter", "corrective", "corrective"]
    assert all(e.success and e.final_distance <= 0.1 and e.mode_switches >= 5 and e.steps >= 10 for e in ends)
    assert outcome_rows(first.trial_events) == outcome_rows(again.trial_events)
    assert [(c.action, c.outcome, c.frame, c.origin_ns) for c in first.commands] == [
        (c.action, c.outcome, c.frame, c.origin_ns) for c in again.commands
    ]


def test_another_seed_is_another_session(tmp_path: Path) -> None:
    assert outcome_rows(run_in_process(session(tmp_path, seed=7)).trial_events) != outcome_rows(
        run_in_process(session(tmp_path, seed=8)).trial_events
    )


def test_filter_blocks_and_corrective_corrects_only_under_their_own_condition(tmp_path: Path) -> None:
    run = run_in_process(session(tmp_path, eta_um=0.4))
    by_policy = Counter((d.policy, d.outcome) for d in run.decisions if "safety" not in d.reason)
    assert by_policy[("filter", "filtered")] > 0 and by_policy[("corrective", "corrected")] > 0
    assert {p for p, o in by_policy if o == "corrected"} == {"corrective"}
    assert not any(o == "filtered" for p, o in by_policy if p == "none")
    assert not any("safety" in d.reason for d in run.decisions)  # nothing was late or missing; between trials nothing is decided


def test_the_in_process_session_needs_a_synthetic_user_and_the_lockstep_clock(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="adapter source = 'synthetic', simulator clock = 'lockstep'"):
        run_in_process(session(tmp_path, clock="wall"))


@pytest.mark.fixtures
def test_the_studys_own_trial_configurations_under_their_conditions(tmp_path: Path, argallab_pack: Path) -> None:
    run = run_in_process(
        session(tmp_path, schedule={"trials": "argallab-2020", "trials_per_block": 1, "conditions": ["filter", "corrective", "none"]})
    )
    ends = [e for e in run.trial_events if e.kind == "end"]
    assert [(e.condition, e.trial >= 0, e.success) for e in ends] == [
        ("filter", True, True),
        ("corrective", True, True),
        ("none", True, True),
    ]
    assert all('"name":"argallab2020/' in e.config for e in ends)
