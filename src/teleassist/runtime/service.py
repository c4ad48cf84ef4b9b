"""The service base class and the runner behind ``teleassist run SERVICE``.

A service is a short loop over events (dora-rs style)::

    class Echo(Service[EchoConfig]):
        kind = "echo"
        Config = EchoConfig

        def setup(self) -> None:
            self.node.subscribe(Stream.MEASURED)

        def handle(self, event: Event) -> None:
            ...

The runner owns the lifecycle: open the node (liveliness token), start the
/metrics endpoint, ``setup``, heartbeats and the loop, and on SIGINT/SIGTERM
``teardown`` and close the session, so the process always exits.
Services are found by entry point (group ``teleassist.services``), built-ins
included.
"""

from __future__ import annotations

import contextlib
import gc
import logging
import os
import threading
import time
from dataclasses import dataclass
from importlib.metadata import entry_points
from pathlib import Path
from typing import ClassVar, Generic, TypeVar

from prometheus_client import CollectorRegistry, Counter, start_http_server

from teleassist.bus import Event, Hub, Node, Tick
from teleassist.errors import PluginError
from teleassist.runtime.config import DeploymentConfig, ServiceConfig
from teleassist.schemas import Heartbeat, Stream

C = TypeVar("C", bound=ServiceConfig)

SERVICE_GROUP = "teleassist.services"


@dataclass(frozen=True)
class Context:
    """What a service knows about the deployment it runs in."""

    session: str
    instance: str
    lake: Path
    deployment: DeploymentConfig


class Service(Generic[C]):
    """Base of every service. Subclasses set ``kind`` and ``Config`` and implement ``setup``/``handle``."""

    kind: ClassVar[str]
    Config: ClassVar[type[ServiceConfig]]
    tick_s: float | None = None
    """Extra timer period for ``handle(Tick)``, seconds (a class default; ``setup`` may set it from the config); heartbeats tick anyway."""

    def __init__(self, node: Node, config: C, context: Context) -> None:
        self.node = node
        self.config = config
        self.context = context
        self.log = node.log
        self.error_count = 0
        """Failures so far, as the heartbeats report them (what health verdicts read); change it only through ``record_error``."""
        self._error_lock = threading.Lock()
        self.errors = Counter(
            "teleassist_service_errors_total",
            "Events whose handling raised (the event was dropped), or work the service failed and retries.",
            registry=node.metrics.registry,
        )

    def record_error(self) -> None:
        """Count one failure in /metrics and in the heartbeats alike (two counts kept by hand drifted apart)."""
        with self._error_lock:  # the loop and a service's own threads (the logger's lander) both record
            self.error_count += 1
        self.errors.inc()

    def setup(self) -> None:
        """Declare subscriptions and publishers."""

    def handle(self, event: Event) -> None:
        """React to one message, query or tick."""

    def teardown(self) -> None:
        """Flush what must not be lost; the session is still open."""


class CountMirror:
    """Mirrors a core's plain ``reason -> count`` dict into a labelled Prometheus counter, so the cores stay free of metrics."""

    def __init__(self, counter: Counter, counts: dict[str, int]) -> None:
        self.counter, self.counts = counter, counts
        self._seen: dict[str, int] = {}

    def sync(self) -> None:
        for reason, n in self.counts.items():
            delta = n - self._seen.get(reason, 0)
            if delta:
                self.counter.labels(reason).inc(delta)
                self._seen[reason] = n


def service_classes() -> dict[str, type[Service[ServiceConfig]]]:
    """Every installed service kind by name (entry points, validated)."""
    found: dict[str, type[Service[ServiceConfig]]] = {}
    for ep in entry_points(group=SERVICE_GROUP):
        try:
            cls = ep.load()
        except Exception as exc:
            raise PluginError(f"service '{ep.name}' ({ep.value}) failed to load: {exc}") from exc
        if not (isinstance(cls, type) and issubclass(cls, Service) and issubclass(getattr(cls, "Config", object), ServiceConfig)):
            raise PluginError(f"service '{ep.name}' ({ep.value}) is not a teleassist Service with a ServiceConfig")
        found[ep.name] = cls
    return found


def service_class(kind: str) -> type[Service[ServiceConfig]]:
    classes = service_classes()
    try:
        return classes[kind]
    except KeyError:
        raise PluginError(f"unknown service {kind!r}; installed: {', '.join(sorted(classes)) or 'none'}") from None


class ServiceRunner(Generic[C]):
    """One service's whole life: node, /metrics, setup, heartbeats, the loop, teardown. ``run`` blocks; ``request_stop`` ends it from anywhere.

    ``teleassist run`` uses it in the main thread (SIGINT/SIGTERM stop it);
    tests and embedders may run it in a thread and inspect ``service`` and
    ``node`` while it runs.
    """

    def __init__(
        self,
        cls: type[Service[C]],
        config: C,
        context: Context,
        *,
        log: logging.Logger,
        freeze: bool = False,
        hub: Hub | None = None,
        link_wait_s: float = 0.0,
    ) -> None:
        self.cls, self.config, self.context, self.log = cls, config, context, log
        self.link_wait_s = link_wait_s
        """Before setup, wait at most this long for the links to the services already on the bus (a process of its own, which
        a supervisor restarts into a running session): a put made before a subscriber's link is up reaches nobody, and no
        history query comes for it (a restarted service's first heartbeat once went missing from the lake so)."""
        self.freeze = freeze
        """``gc.freeze()`` after setup: for a process of its own (a full collection of a service's start-up objects
        is a latency stall); never in a shared process such as a test's, whose garbage it would pin.
        ``hub``: a node on the process's shared session (:mod:`teleassist.runtime.colocated`)."""
        self.registry = CollectorRegistry()
        self.node = Node(
            service=cls.kind,
            instance=context.instance,
            session=context.session,
            bus=context.deployment.bus,
            registry=self.registry,
            log=log,
            hub=hub,
        )
        self.service: Service[C] | None = None
        self.running = threading.Event()
        """Set once ``setup`` is done and the loop runs."""
        self.torn_down = threading.Event()
        """Set once the loop ended and ``teardown`` ran (the session is still open: the rest is closing)."""

    def request_stop(self) -> None:
        self.node.request_stop()

    def run(self) -> int:
        cls, config, context, log, node = self.cls, self.config, self.context, self.log, self.node
        node.install_signal_handlers()
        started = time.monotonic()
        server = None
        with node:
            if config.metrics_port >= 0:
                server, _ = start_http_server(config.metrics_port, addr=config.metrics_host, registry=self.registry)
                log.info("metrics endpoint up", extra={"fields": {"url": f"http://{config.metrics_host}:{server.server_port}/metrics"}})
            try:
                if self.link_wait_s:
                    node.wait_linked(self.link_wait_s)
                service = self.service = cls(node, config, context)
                service.setup()
                beats = node.publisher(Stream.HEARTBEAT, context.instance)
                interval = config.heartbeat_interval_s
                tick = min(interval, service.tick_s) if service.tick_s else interval
                next_beat = 0.0

                def handle(event: Event) -> None:
                    nonlocal next_beat
                    if isinstance(event, Tick) and time.monotonic() >= next_beat:
                        next_beat = time.monotonic() + interval
                        beats.publish(
                            Heartbeat(
                                service=cls.kind,
                                instance=context.instance,
                                pid=os.getpid(),
                                uptime_s=time.monotonic() - started,
                                interval_s=interval,
                                errors=service.error_count,
                            )
                        )
                    try:
                        service.handle(event)
                    except Exception:
                        service.record_error()
                        log.exception("event handling failed; event dropped")

                log.info("running", extra={"fields": {"session": context.session, "pid": os.getpid()}})
                if self.freeze:  # what setup built (imports, models, tables) lives to the end: no collection rescans it
                    gc.collect()
                    gc.freeze()
                self.running.set()
                node.run(handle, tick_s=tick)
                log.info("stopping")
                service.teardown()
                beats.publish(
                    Heartbeat(service=cls.kind, instance=context.instance, state="stopping", pid=os.getpid(), interval_s=interval)
                )
                self.torn_down.set()
            finally:
                if server is not None:
                    server.shutdown()
                    server.server_close()
        return 0


PROCESS_LINK_WAIT_S = 1.0
"""How long a service process (or a co-located group) waits at most for its links before its first put, s."""


def take_niceness(nice: int, log: logging.Logger) -> None:
    """Add ``nice`` to this process's niceness: on Linux each thread has its own, so every thread's (imports start some),
    and the threads started later inherit it."""
    if not nice:
        return
    tasks = Path("/proc/self/task")
    try:
        if not tasks.is_dir():
            os.nice(nice)
            return
        for task in tasks.iterdir():
            tid = int(task.name)
            with contextlib.suppress(ProcessLookupError):  # a thread that ended meanwhile
                os.setpriority(os.PRIO_PROCESS, tid, max(-20, min(19, os.getpriority(os.PRIO_PROCESS, tid) + nice)))
    except PermissionError:
        log.warning("niceness not changed: lowering it needs CAP_SYS_NICE", extra={"fields": {"nice": nice}})


def run_service(cls: type[Service[C]], config: C, context: Context, *, log: logging.Logger) -> int:
    """Run one service until SIGINT/SIGTERM; returns the exit code."""
    take_niceness(config.nice, log)
    return ServiceRunner(cls, config, context, log=log, freeze=True, link_wait_s=PROCESS_LINK_WAIT_S).run()
