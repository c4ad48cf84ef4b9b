"""A Zenoh router hosted by teleassist (``teleassist router``).

The router's configuration is Zenoh's own JSON5 file, the one ``zenohd``
reads, so the same file runs the ``eclipse/zenoh`` container of
``deploy/docker-compose.yml``, a lab server's ``teleassist router`` and the
router of ``teleassist up --profile compose``: whatever works here works
there. TLS, usrpwd authentication and access control are sections of that
file (``transport/link/tls``, ``transport/auth/usrpwd``, ``access_control``;
see ``deploy/README.md``). Without a file the router listens on loopback
only and never scouts.

The router is a Zenoh session in ``router`` mode. It declares the liveliness
token ``teleassist/<session>/alive/router/<instance>`` (so ``teleassist
health`` and the supervisor see it like any service), logs every session
that connects or leaves, and can serve a /metrics endpoint with the number
of connected sessions.
"""

from __future__ import annotations

import json
import logging
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import zenoh
from prometheus_client import CollectorRegistry, Counter, Gauge, start_http_server

from teleassist.bus import signals
from teleassist.bus.config import DEFAULT_ENDPOINT
from teleassist.errors import ConfigError
from teleassist.schemas import keys

ROUTER_KIND = "router"


def router_config(path: Path | None = None, *, listen: Sequence[str] = ()) -> zenoh.Config:
    """The zenoh.Config of a router: ``path`` (zenohd's JSON5 format) or loopback defaults, ``listen`` replacing its endpoints."""
    if path is None:
        conf = zenoh.Config()
        _put(conf, "listen/endpoints", [DEFAULT_ENDPOINT])
        _put(conf, "scouting/multicast/enabled", False)
    else:
        try:
            conf = zenoh.Config.from_file(str(path))
        except Exception as exc:  # zenoh raises ZError for a missing file and for bad JSON5 alike
            raise ConfigError(f"router configuration {path}: {zenoh_reason(exc)}") from None
        mode = json.loads(conf.get_json("mode") or "null")
        if mode not in (None, ROUTER_KIND):
            raise ConfigError(f'router configuration {path}: mode is {mode!r}; a router configuration needs mode "router"')
    _put(conf, "mode", ROUTER_KIND)
    if listen:
        _put(conf, "listen/endpoints", list(listen))
    return conf


def listen_endpoints(conf: zenoh.Config) -> list[str]:
    return list(json.loads(conf.get_json("listen/endpoints") or "[]"))


def zenoh_reason(exc: BaseException) -> str:
    """A Zenoh error without the Rust source location it ends with."""
    return str(exc).split(" at /", 1)[0].rstrip(". ") + "."


def _put(conf: zenoh.Config, path: str, value: Any) -> None:
    conf.insert_json5(path, json.dumps(value))


class _Transports:
    """Connected sessions by kind (client, peer, router), kept from Zenoh's transport events."""

    def __init__(self, session: zenoh.Session, log: logging.Logger, registry: CollectorRegistry) -> None:
        self._log = log
        self._kinds: dict[str, str] = {}
        self._lock = threading.Lock()
        self._events = Counter("teleassist_router_transport_events_total", "Sessions that connected or left.", ["event"], registry=registry)
        gauge = Gauge("teleassist_router_sessions", "Sessions connected to this router, by kind.", ["whatami"], registry=registry)
        for kind in ("client", "peer", "router"):
            gauge.labels(kind).set_function(lambda kind=kind: self.count(kind))
        self._listener = session.info.declare_transport_events_listener(zenoh.handlers.FifoChannel(256), history=True)
        self._thread = threading.Thread(target=self._read, name="router-transports", daemon=True)
        self._thread.start()

    def count(self, kind: str) -> int:
        with self._lock:
            return sum(1 for k in self._kinds.values() if k == kind)

    def _read(self) -> None:
        for event in self._listener.handler:
            zid, kind = str(event.transport.zid), str(event.transport.whatami).lower()
            connected = event.kind == zenoh.SampleKind.PUT
            with self._lock:
                if connected:
                    self._kinds[zid] = kind
                else:
                    self._kinds.pop(zid, None)
            self._events.labels("connected" if connected else "left").inc()
            self._log.info("session connected" if connected else "session left", extra={"fields": {"zid": zid, "whatami": kind}})

    def close(self) -> None:
        self._listener.undeclare()
        self._thread.join(2.0)


def run_router(
    conf: zenoh.Config,
    *,
    session: str,
    instance: str = ROUTER_KIND,
    metrics_host: str = "127.0.0.1",
    metrics_port: int = -1,
    stop: threading.Event,
    log: logging.Logger,
) -> int:
    """Serve as a router until ``stop`` is set; returns the exit code."""
    registry = CollectorRegistry()
    try:
        zs = zenoh.open(conf)
    except zenoh.ZError as exc:
        raise ConfigError(f"the router could not start on {', '.join(listen_endpoints(conf))}: {zenoh_reason(exc)}") from None
    server = None
    try:
        token = zs.liveliness().declare_token(keys.alive_key(session, ROUTER_KIND, instance))
        transports = _Transports(zs, log, registry)
        if metrics_port >= 0:
            server, _ = start_http_server(metrics_port, addr=metrics_host, registry=registry)
            log.info("metrics endpoint up", extra={"fields": {"url": f"http://{metrics_host}:{server.server_port}/metrics"}})
        log.info("router up", extra={"fields": {"zid": str(zs.zid()), "listen": ",".join(listen_endpoints(conf)), "session": session}})
        signals.wait(stop)  # never one unbounded wait: it could sleep through SIGTERM (teleassist.bus.signals)
        log.info("stopping")
        transports.close()
        token.undeclare()
    finally:
        if server is not None:
            server.shutdown()
            server.server_close()
        zs.close()
    return 0
