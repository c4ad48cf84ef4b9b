"""Several services as nodes of one process on one Zenoh session: what ``teleassist up --profile colocated`` runs for the control stages.

Each service runs as it would in a process of its own (its
:class:`~teleassist.runtime.service.ServiceRunner`: node, liveliness token,
/metrics, setup, heartbeats, loop, teardown), in a thread of its own, on a
node of one :class:`~teleassist.bus.local.Hub`. So the simulator's watchdog
watches each stage's heartbeats as before, ``teleassist health`` judges each
stage, and the freshness rule is the cores' own; what changes is that a
message between two stages of the process is handed over as the object
itself, with no encoding and no network hop, while the logger and every
other process still receive it over Zenoh.

The stages start one after another in the deployment's order, each once
the previous one's loop runs (consumers first, as the supervisor starts
processes), and stop in reverse order. They live and die together: a stage
that fails (its setup raises, its loop ends on its own) stops every stage
and the process exits with 1, so the supervisor restarts the whole group; a
robot is never driven by half a pipeline. SIGINT and SIGTERM stop them all
and close the session.
"""

from __future__ import annotations

import gc
import logging
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from teleassist.bus import BusConfig, Hub, signals
from teleassist.runtime.config import ServiceConfig
from teleassist.runtime.service import Context, Service, ServiceRunner


@dataclass(frozen=True)
class Stage:
    """One service of the process, as ``teleassist run`` would build it."""

    cls: type[Service[Any]]
    config: ServiceConfig
    context: Context


class Colocated:
    """The services of one process. ``run`` blocks until a stop (``request_stop``, SIGINT/SIGTERM) or a stage's failure.

    ``freeze``: ``gc.freeze()`` once every stage is set up, and ``link_wait_s``: the first stage waits that long at most
    for the links to the services already on the bus (the others share its session), both as ``run_service`` does for
    a process of its own.
    """

    def __init__(
        self, stages: Sequence[Stage], bus: BusConfig, *, log: logging.Logger, freeze: bool = False, link_wait_s: float = 0.0
    ) -> None:
        self.hub = Hub(bus)
        self.log = log
        self.freeze = freeze
        self.runners: list[ServiceRunner[Any]] = [
            ServiceRunner(
                s.cls,
                s.config,
                s.context,
                log=logging.getLogger(f"teleassist.{s.context.instance}"),
                hub=self.hub,
                link_wait_s=link_wait_s if i == 0 else 0.0,
            )
            for i, s in enumerate(stages)
        ]
        self.running = threading.Event()
        """Set once every stage's loop runs."""
        self.failed: list[str] = []
        """The instances that failed (their failure stopped the others)."""
        self._stop = threading.Event()

    def request_stop(self) -> None:
        self._stop.set()

    def run(self) -> int:
        """Start every stage, run until stop, stop them in reverse order; 0 after a clean stop, 1 when a stage failed."""
        if threading.current_thread() is threading.main_thread():
            signals.on_stop_signals(self.request_stop)
        threads: list[threading.Thread] = []
        with self.hub:
            try:
                for runner in self.runners:
                    if self._stop.is_set():
                        break
                    t = threading.Thread(target=self._run_one, args=(runner,), name=f"service:{runner.context.instance}", daemon=True)
                    t.start()
                    threads.append(t)
                    while not runner.running.wait(0.05) and t.is_alive() and not self._stop.is_set():
                        pass
                if not self._stop.is_set():
                    if self.freeze:
                        gc.collect()
                        gc.freeze()
                    self.running.set()
                    self.log.info("running", extra={"fields": {"stages": ",".join(r.context.instance for r in self.runners)}})
                signals.wait(self._stop)
            finally:
                self._stop.set()
                started = list(zip(self.runners, threads))
                for runner, t in reversed(started):  # producers first, as the supervisor stops processes; each torn down before the next
                    runner.request_stop()
                    while not runner.torn_down.wait(0.05) and t.is_alive():
                        pass
                for runner, t in started:  # closing (sessions, /metrics) takes each a while: all at once
                    t.join(10.0)
                    if t.is_alive():
                        self.log.error("a stage did not stop within 10 s", extra={"fields": {"stage": runner.context.instance}})
        return 1 if self.failed else 0

    def _run_one(self, runner: ServiceRunner[Any]) -> None:
        instance = runner.context.instance
        try:
            runner.run()
        except Exception:
            runner.log.exception("the stage failed")
        finally:
            if not self._stop.is_set():  # it ended on its own: the group goes down with it
                self.failed.append(instance)
                self.log.error("a stage ended; stopping every stage of the process", extra={"fields": {"stage": instance}})
                self._stop.set()
