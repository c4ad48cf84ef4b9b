"""A failure a service records shows in /metrics and in its heartbeats alike (health views read the heartbeats)."""

from __future__ import annotations

import logging
import threading
from pathlib import Path

from pipeline_helpers import collect, deployment, metric

from teleassist.bus import BusConfig, Event, Injected, Node
from teleassist.runtime.config import ServiceConfig
from teleassist.runtime.service import Context, Service, ServiceRunner
from teleassist.schemas import Heartbeat, Stream


class Fragile(Service[ServiceConfig]):
    """Fails on every injected event, and records one failure of its own work at setup."""

    kind = "fragile"
    Config = ServiceConfig

    def setup(self) -> None:
        self.record_error()

    def handle(self, event: Event) -> None:
        if isinstance(event, Injected):
            raise RuntimeError("boom")


def test_handler_failures_and_recorded_errors_are_counted_in_both_places(tmp_path: Path, bus: BusConfig, session_id: str) -> None:
    dep = deployment(bus, session_id, tmp_path / "lake", {})
    runner = ServiceRunner(
        Fragile,
        ServiceConfig(metrics_port=-1),
        Context(session=session_id, instance="fragile", lake=tmp_path, deployment=dep),
        log=logging.getLogger("teleassist.test.fragile"),
    )
    thread = threading.Thread(target=runner.run, daemon=True)
    thread.start()
    try:
        assert runner.running.wait(20.0)
        assert runner.node.inject(Injected("x")) and runner.node.inject(Injected("y"))
        with Node(service="probe", session=session_id, bus=bus) as probe:
            probe.subscribe(Stream.HEARTBEAT, name="fragile")
            beats = collect(probe, lambda got: isinstance(got[-1], Heartbeat) and got[-1].errors == 3)
        assert beats[-1].errors == 3
        assert metric(runner, "teleassist_service_errors_total") == 3
    finally:
        runner.request_stop()
        thread.join(10.0)
