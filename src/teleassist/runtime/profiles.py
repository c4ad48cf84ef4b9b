"""Topologies of ``teleassist up``: ``local`` (the peer mesh on loopback), ``colocated`` and ``compose``.

``--profile colocated`` is ``local`` with the control stages (adapter,
inference, policy, simulator) as nodes of one process on one Zenoh session
(``teleassist colocate``, :mod:`teleassist.runtime.colocated`): a message
between two of them is handed over as the object itself, without encoding
or a network hop, and still goes out on Zenoh to the logger and every other
process. The other services (logger, study) keep a process each. The
stages decide exactly as in processes of their own (``tests/e2e``), each
keeps its liveliness token and heartbeats (the watchdog and ``teleassist
health`` see each), and the group lives and dies together: a stage that
fails takes the process down and the supervisor restarts all of it.

``--profile compose`` runs what ``deploy/docker-compose.yml`` runs, as local
processes: a router first (``teleassist router``, with the compose router's
own configuration file when given ``--router-config``), then every
configured service in Zenoh *client* mode against it, exactly the command
each compose container runs (``teleassist run KIND --instance NAME``). So a
passing ``up --profile compose`` proves that the router configuration and
client mode work without a Docker engine; ``tests/deploy`` checks that the
compose file lists the same services.

The supervisor joins the bus only once the router is up (a client cannot
connect before), and the router is itself a supervised child: if it dies
it is restarted, and every client reconnects and re-declares its
subscriptions and liveliness tokens on its own.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the CLI imports this module to build `up --help`: the bus loads only when a profile runs
    from teleassist.bus import BusConfig, Node
    from teleassist.runtime.config import DeploymentConfig
    from teleassist.runtime.supervisor import ChildSpec

PROFILES = ("local", "colocated", "compose")

CONTROL_KINDS = ("adapter", "inference", "policy", "simulator")
"""The service kinds the co-located profile runs in one process: the robot's command path."""

COLOCATED = "control"
"""The co-located process's name: its log is ``control.log`` and ``up`` reports it so."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The ``up`` flags of the profiles."""
    parser.add_argument(
        "--profile",
        choices=PROFILES,
        default="local",
        help="local: peer mesh on loopback, a process per service; colocated: local, with adapter, inference, policy and simulator "
        "as nodes of one process that hand messages over in-process; compose: a router plus every service in client mode, as in "
        "deploy/docker-compose.yml (default: local)",
    )
    parser.add_argument(
        "--router-config",
        type=Path,
        metavar="FILE",
        help="compose profile: the router's JSON5 configuration, e.g. deploy/zenoh/router.json5 (default: loopback, no scouting)",
    )
    parser.add_argument(
        "--router-listen",
        metavar="ENDPOINT",
        help="compose profile: where the router listens, replacing the file's endpoints (default: the bus default, tcp/127.0.0.1:7447)",
    )


def colocate(specs: Sequence[ChildSpec], *, config: Path | None, session: str, lake: Path, extra: Sequence[str]) -> list[ChildSpec]:
    """The control stages' children as one, ``teleassist colocate`` of their instances, where the first of them was."""
    from teleassist.runtime.supervisor import ChildSpec, colocated_argv

    control = [s for s in specs if s.kind in CONTROL_KINDS]
    if not control:
        return list(specs)
    instances = [s.instance for s in control]
    merged = ChildSpec(
        COLOCATED,
        "colocated",
        colocated_argv(instances, config=config, session=session, lake=lake, extra=extra),
        stages=tuple((s.kind, s.instance) for s in control),
    )
    first = specs.index(control[0])
    rest = [s for s in specs if s not in control]
    return [*rest[:first], merged, *rest[first:]]


def client_bus(bus: BusConfig, router_endpoint: str) -> BusConfig:
    """The services' bus in the compose profile: client mode against the router (the file's connect list if it has one)."""
    import msgspec

    from teleassist.bus import BusConfig
    from teleassist.errors import UsageError

    connect = list(bus.connect) if bus.mode == "client" and bus.connect else [router_endpoint]
    try:
        return msgspec.convert({**msgspec.to_builtins(bus), "mode": "client", "connect": connect}, BusConfig)
    except msgspec.ValidationError as exc:
        raise UsageError(f"--router-listen: {exc}") from None


def router_spec(session: str, *, config: Path | None, listen: str) -> ChildSpec:
    from teleassist.runtime.router import ROUTER_KIND
    from teleassist.runtime.supervisor import ChildSpec

    argv = [sys.executable, "-m", "teleassist", "router", "--session", session, "--listen", listen]
    if config is not None:
        argv += ["--config", str(config)]
    return ChildSpec(ROUTER_KIND, ROUTER_KIND, argv)


def compose_specs(specs: Sequence[ChildSpec], bus: BusConfig) -> list[ChildSpec]:
    """The services' command lines with the client-mode flags a compose container gets from its environment."""
    from teleassist.runtime.supervisor import ChildSpec

    flags = ["--mode", "client"]
    for endpoint in bus.connect:
        flags += ["--connect", endpoint]
    return [ChildSpec(s.instance, s.kind, [*s.argv, *flags]) for s in specs]


class _ClientProbe:
    """The supervisor's readiness check: joins the bus once the router accepts clients, then asks liveliness."""

    def __init__(self, bus: BusConfig, session: str) -> None:
        self._bus = bus
        self._session = session
        self.node: Node | None = None

    def __call__(self, spec: ChildSpec) -> bool:
        import zenoh

        from teleassist.bus import Node
        from teleassist.schemas import keys

        if self.node is None:
            try:
                self.node = Node(service="supervisor", session=self._session, bus=self._bus).open()
            except zenoh.ZError:
                return False  # the router is not accepting yet
        return bool(self.node.alive(keys.alive_key(self._session, spec.kind, spec.instance), timeout_s=0.5))

    def close(self) -> None:
        if self.node is not None:
            self.node.close()


def run_compose(args: argparse.Namespace, deployment: DeploymentConfig, specs: Sequence[ChildSpec], log_dir: Path) -> int:
    """``teleassist up --profile compose``: router, then the services as clients, supervised until stop."""
    from teleassist.bus import DEFAULT_ENDPOINT
    from teleassist.bus.signals import on_stop_signals
    from teleassist.errors import UsageError
    from teleassist.runtime.supervisor import Supervisor

    if args.mode or args.rendezvous or args.connect:
        raise UsageError(
            "--profile compose hosts its own router and runs every service as its client; drop --mode/--connect/--rendezvous (see --router-listen)"
        )
    listen = args.router_listen or DEFAULT_ENDPOINT
    bus = client_bus(deployment.bus, listen)
    children = [router_spec(deployment.session, config=args.router_config, listen=listen), *compose_specs(specs, bus)]
    probe = _ClientProbe(bus, deployment.session)
    sup = Supervisor(children, log_dir=log_dir, is_alive=probe)
    on_stop_signals(sup.request_stop)
    sup.say(f"session {deployment.session}: router on {listen}, then {len(specs)} services in client mode; logs in {log_dir}")
    try:
        code = sup.run(args.duration)
    finally:
        probe.close()
    sup.say("all services stopped\n" + sup.summary())
    return code
