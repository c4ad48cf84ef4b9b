"""One health verdict: `teleassist health`, `teleassist status` and the study console judge a service by one function."""

from __future__ import annotations

import pytest

from teleassist.cli.status_cmd import ServiceStatus
from teleassist.runtime.health import LATE_FLOOR_S, LATE_INTERVALS, Health, judge, late_after_s
from teleassist.schemas import Heartbeat

CASES = [
    # token, state, age_s, interval_s -> verdict
    (True, "running", 0.01, 0.05, "ok"),
    (True, "running", LATE_FLOOR_S + 0.01, 0.05, "late"),  # 4 intervals is 0.2 s: the floor decides
    (True, "running", 3.9, 1.0, "ok"),
    (True, "running", 4.1, 1.0, "late"),  # a slow beater: 4 of its intervals
    (True, "stopping", 0.01, 0.05, "stopping"),
    (True, None, None, 0.05, "no heartbeat"),
    (False, "running", 0.01, 0.05, "no token"),
]


@pytest.mark.parametrize(("token", "state", "age", "interval", "want"), CASES)
def test_every_watcher_gives_the_same_verdict(token: bool, state: str | None, age: float | None, interval: float, want: str) -> None:
    assert judge(token=token, state=state, age_s=age, interval_s=interval) == want
    # teleassist health
    assert Health("policy", "policy" if token else None, age, state, interval).verdict == want
    # teleassist status, in its own words
    beat = None if state is None else Heartbeat(service="policy", instance="policy", state=state, interval_s=interval)
    words = {"ok": "ok", "late": "stalled", "stopping": "stopping", "no heartbeat": "silent", "no token": "missing"}
    assert ServiceStatus("policy", "policy", True, token, beat, age).verdict == words[want]


def test_late_means_four_intervals_and_never_under_the_floor() -> None:
    assert late_after_s(0.05) == LATE_FLOOR_S and late_after_s(1.0) == LATE_INTERVALS * 1.0
    assert judge(token=True, state=None, age_s=None, interval_s=0.0, kind="router") == "ok"  # a router's token is its health
