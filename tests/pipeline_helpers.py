"""Shared by the pipeline tests: services in threads on a private loopback bus (real Zenoh), deployments, metrics, collecting messages."""

from __future__ import annotations

import logging
import threading
import time
from pathlib import Path
from typing import Any

import msgspec

from teleassist.bus import BusConfig, Node, Received
from teleassist.runtime.config import DeploymentConfig, service_config
from teleassist.runtime.service import Context, ServiceRunner, service_class


def deployment(bus: BusConfig, session: str, lake: Path, services: dict[str, dict[str, Any]]) -> DeploymentConfig:
    return msgspec.convert({"session": session, "lake": str(lake), "bus": msgspec.to_builtins(bus), "services": services}, DeploymentConfig)


class Services:
    """Start services of a deployment in threads; everything is stopped and joined at the end of the test."""

    def __init__(self) -> None:
        self.runners: list[tuple[ServiceRunner[Any], threading.Thread]] = []

    def start(self, dep: DeploymentConfig, instance: str) -> ServiceRunner[Any]:
        cls = service_class(dep.kind_of(instance))
        config = service_config(dep, instance, cls.Config, environ={}, settings=["metrics_port=-1"])
        runner = ServiceRunner(
            cls,
            config,
            Context(session=dep.session, instance=instance, lake=Path(dep.lake), deployment=dep),
            log=logging.getLogger(f"teleassist.test.{instance}"),
        )
        thread = threading.Thread(target=runner.run, name=f"service:{instance}", daemon=True)
        thread.start()
        assert runner.running.wait(20.0), f"{instance} did not start"
        self.runners.append((runner, thread))
        return runner

    def stop(self) -> None:
        for runner, _ in reversed(self.runners):
            runner.request_stop()
        for _, thread in self.runners:
            thread.join(10.0)
            assert not thread.is_alive(), f"{thread.name} did not stop"
        self.runners.clear()


def metric(runner: ServiceRunner[Any], name: str, labels: dict[str, str] | None = None) -> float:
    return runner.registry.get_sample_value(name, labels or {}) or 0.0


def collect(node: Node, predicate: Any, *, timeout_s: float = 10.0) -> list[Any]:
    """Messages received by ``node`` until ``predicate(messages)`` is true (or the timeout: then the assertion fails)."""
    got: list[Any] = []
    deadline = time.monotonic() + timeout_s
    for ev in node.events(tick_s=0.05):
        if isinstance(ev, Received):
            got.append(ev.msg)
            if predicate(got):  # asked once per message, so a predicate may look at the newest one only
                return got
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout_s} s with {len(got)} messages")
    return got


def deployment_file(tmp_path: Path, bus: BusConfig, session: str, body: str) -> Path:
    """A deployment TOML on the private bus: the session, a lake in ``tmp_path``, and ``body`` (the service tables)."""
    path = tmp_path / "deployment.toml"
    path.write_text(f'session = "{session}"\nlake = "{tmp_path / "lake"}"\n[bus]\nrendezvous = "{bus.rendezvous}"\n{body}')
    return path


def session_done(markers: int, decisions: int = 0) -> Any:
    """A ``collect`` predicate: the session's end, ``markers`` trial markers and ``decisions`` decisions arrived (other streams: any may come first)."""
    from teleassist.schemas import AssistanceDecision, SessionEvent, TrialEvent

    seen = {"markers": 0, "decisions": 0, "ended": False}

    def done(ms: list[Any]) -> bool:
        seen["markers"] += isinstance(ms[-1], TrialEvent)
        seen["decisions"] += isinstance(ms[-1], AssistanceDecision)
        seen["ended"] |= isinstance(ms[-1], SessionEvent) and ms[-1].kind == "end"
        return bool(seen["ended"]) and seen["markers"] >= markers and seen["decisions"] >= decisions

    return done
