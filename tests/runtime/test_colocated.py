"""The co-located stages keep every safety rule of their own processes: per-stage tokens and heartbeats, the watchdog
over a wedged stage, and the group stops together (a failed stage takes the others down; a stop closes the session)."""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
from pipeline_helpers import deployment, metric

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.runtime.colocated import Colocated, Stage
from teleassist.runtime.config import DeploymentConfig, service_config
from teleassist.runtime.health import check
from teleassist.runtime.service import Context, service_class
from teleassist.schemas import keys

STAGES = ("inference", "policy", "simulator", "adapter")
WALL_CLOCK = {
    "inference": {"participant": "synthetic"},
    "policy": {"policy": "none"},
    "simulator": {
        "clock": "wall",
        "participant": "synthetic",
        "watch": ["adapter", "inference", "policy"],
        "repeat": True,
        "inter_trial_s": 0.2,
        "schedule": {"conditions": ["none"], "trials_per_block": 50},
    },
    "adapter": {"source": "synthetic", "synthetic": {"participant": "synthetic", "seed": 11}},
}
"""A wall-clock synthetic session, the simulator's watchdog on every upstream stage (its default 200 ms)."""


def colocated(dep: DeploymentConfig, instances: tuple[str, ...] = STAGES) -> Colocated:
    stages = []
    for instance in instances:
        cls = service_class(dep.kind_of(instance))
        config = service_config(dep, instance, cls.Config, environ={}, settings=["metrics_port=-1"])
        stages.append(Stage(cls, config, Context(session=dep.session, instance=instance, lake=Path(dep.lake), deployment=dep)))
    return Colocated(stages, dep.bus, log=logging.getLogger("teleassist.test.control"))


def others_alive(bus: BusConfig, session_id: str) -> list[str]:
    """The liveliness tokens of the session, but the asker's own."""
    with Node(service="probe", session=session_id, bus=bus) as probe:
        return [k for k in probe.alive() if not k.endswith("/probe/probe")]


class Group:
    """A :class:`Colocated` running in a thread of the test; its exit code once it ended."""

    def __init__(self, group: Colocated) -> None:
        self.group = group
        self.code: list[int] = []
        self.thread = threading.Thread(target=lambda: self.code.append(group.run()), daemon=True)
        self.thread.start()

    def runner(self, instance: str) -> Any:
        return next(r for r in self.group.runners if r.context.instance == instance)

    def stop(self) -> int:
        self.group.request_stop()
        self.thread.join(30.0)
        assert not self.thread.is_alive(), "the stages did not stop"
        return self.code[0]


@pytest.fixture
def group(tmp_path: Path, bus: BusConfig, session_id: str) -> Iterator[Group]:
    g = Group(colocated(deployment(bus, session_id, tmp_path / "lake", WALL_CLOCK)))
    try:
        assert wait_until(lambda: g.group.running.is_set() or not g.thread.is_alive(), 60.0), "the stages did not start"
        assert g.thread.is_alive(), g.group.failed
        yield g
    finally:
        if g.thread.is_alive():
            g.stop()


def test_a_wedged_stage_stops_the_robot_as_a_stalled_process_does(group: Group, bus: BusConfig, session_id: str) -> None:
    sim = group.runner("simulator")
    core = sim.service.core
    assert wait_until(lambda: all(r.healthy for r in check(bus, session_id, list(STAGES), timeout_s=1.0)), 30.0, 0.2)
    assert others_alive(bus, session_id) == sorted(keys.alive_key(session_id, s, s) for s in STAGES)  # one token per stage
    assert wait_until(lambda: core.teleop.moving, 60.0, 0.005), "the robot never moved"
    stops = metric(sim, "teleassist_simulator_watchdog_stops_total")
    inference = group.runner("inference").node
    inference._turn.take()  # the inference is stuck in a handler: its heartbeats stop, messages to it queue
    try:
        assert wait_until(lambda: metric(sim, "teleassist_simulator_watchdog_stops_total") > stops, 5.0)
        assert not core.teleop.moving
        (health,) = check(bus, session_id, ["inference"], timeout_s=1.0)
        assert not health.healthy, health.describe()  # `teleassist health` sees the one stage stalled
    finally:
        inference._turn.give(None)
    assert wait_until(lambda: all(r.healthy for r in check(bus, session_id, list(STAGES), timeout_s=1.0)), 30.0, 0.2)
    assert wait_until(lambda: core.teleop.moving, 60.0, 0.005), "the session did not carry on"
    assert group.stop() == 0
    assert others_alive(bus, session_id) == []  # every stage closed


def test_a_stage_that_fails_stops_every_stage_of_the_process(tmp_path: Path, bus: BusConfig, session_id: str) -> None:
    broken = {**WALL_CLOCK, "policy": {"policy": "no_such_policy"}}  # its setup raises: the policy is not installed
    g = Group(colocated(deployment(bus, session_id, tmp_path / "lake", broken)))
    g.thread.join(60.0)
    assert not g.thread.is_alive() and g.code == [1]
    assert g.group.failed == ["policy"]
    assert not g.runner("simulator").running.is_set()  # never started after the failure
    inference = g.runner("inference")
    assert inference.running.is_set() and inference.torn_down.is_set()  # started before it, stopped with it
    assert others_alive(bus, session_id) == []
