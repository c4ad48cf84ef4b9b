"""`teleassist up`: start the configured services as supervised processes on the embedded default (see :mod:`teleassist.runtime.profiles`)."""

from __future__ import annotations

import argparse
import threading
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from teleassist.cli import Command
from teleassist.cli.run_cmd import add_deployment_arguments, deployment_overrides
from teleassist.runtime import profiles

if TYPE_CHECKING:
    from teleassist.bus import Node
    from teleassist.runtime.config import DeploymentConfig
    from teleassist.runtime.supervisor import ChildSpec, Supervisor


def add_supervisor_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags shared by `up` and `demo`."""
    add_deployment_arguments(parser)
    parser.add_argument(
        "--only", action="append", metavar="INSTANCE", help="start only these service instances (repeatable; default: all enabled)"
    )
    parser.add_argument(
        "--log-dir", type=Path, metavar="DIR", help="where each service's log goes (default: <lake>/../.teleassist/logs/<session>)"
    )


def _add(parser: argparse.ArgumentParser) -> None:
    add_supervisor_arguments(parser)
    parser.add_argument(
        "--duration", type=float, metavar="SECONDS", help="stop everything after this many seconds (default: run until Ctrl-C)"
    )
    profiles.add_arguments(parser)


def child_specs(args: argparse.Namespace, deployment: DeploymentConfig) -> list[ChildSpec]:
    """One child per enabled service instance (or per ``--only``), with the command line that runs it; in the
    co-located profile the control stages are one child (:func:`~teleassist.runtime.profiles.colocate`)."""
    from teleassist.errors import UsageError
    from teleassist.runtime.service import service_classes
    from teleassist.runtime.supervisor import ChildSpec, child_argv

    installed = service_classes()
    where = {"config": args.config, "session": deployment.session, "lake": Path(deployment.lake), "extra": _flags(args)}
    specs = []
    for instance, table in deployment.services.items():
        if not table.get("enabled", True) or (getattr(args, "only", None) and instance not in args.only):
            continue
        kind = deployment.kind_of(instance)
        if kind not in installed:
            raise UsageError(f"service instance '{instance}' names unknown service {kind!r}; installed: {', '.join(sorted(installed))}")
        specs.append(ChildSpec(instance, kind, child_argv(kind, instance, **where)))
    if not specs:
        raise UsageError("no service to start: the configuration enables none (or --only matched none)")
    if getattr(args, "profile", None) == "colocated":
        specs = profiles.colocate(specs, **where)
    return specs


def _flags(args: argparse.Namespace) -> list[str]:
    """The flags every child gets from ``up``'s own: the session's interface and the bus."""
    flags = []
    if getattr(args, "interface", None):
        flags += ["--interface", args.interface]  # the session's choice, for every stage of it
    if args.mode:
        flags += ["--mode", args.mode]
    for endpoint in args.connect or []:
        flags += ["--connect", endpoint]
    if args.rendezvous:
        flags += ["--rendezvous", args.rendezvous]
    return flags


def log_dir_of(args: argparse.Namespace, deployment: DeploymentConfig) -> Path:
    return args.log_dir or Path(deployment.lake).resolve().parent / ".teleassist" / "logs" / deployment.session


def supervisor(args: argparse.Namespace, deployment: DeploymentConfig, node: Node) -> Supervisor:
    """The supervisor of the deployment's services, its logs in ``--log-dir`` (default: beside the lake)."""
    from teleassist.runtime.supervisor import Supervisor, alive_checker

    log_dir = log_dir_of(args, deployment)
    sup = Supervisor(
        child_specs(args, deployment), log_dir=log_dir, is_alive=alive_checker(lambda k: node.alive(k, timeout_s=0.5), deployment.session)
    )
    sup.say(f"session {deployment.session}: starting {len(sup.children)} services; logs in {log_dir}")
    return sup


class StageWatch:
    """Whether the session's adapters published measured actions and its simulators applied commands: what ``up`` reports at the end.

    A robot state that moves, or that changes the mode, is a command the simulator applied.
    """

    def __init__(self, node: Node, specs: list[ChildSpec]) -> None:
        from teleassist.schemas import Stream

        services = [service for s in specs for service in s.services]
        self.adapters = [instance for kind, instance in services if kind == "adapter"]
        self.simulators = [instance for kind, instance in services if kind == "simulator"]
        if self.adapters:
            node.subscribe(Stream.MEASURED)
        if self.simulators:
            node.subscribe(Stream.STATE)
        self.measured = 0
        self.applied = 0
        self._mode: dict[str, str] = {}

    def see(self, event: object) -> None:
        from teleassist.bus import Received
        from teleassist.schemas import MeasuredAction, RobotState

        if not isinstance(event, Received):
            return
        if isinstance(event.msg, MeasuredAction):
            self.measured += 1
        elif isinstance(event.msg, RobotState):
            state = event.msg
            before = self._mode.get(state.source)
            self._mode[state.source] = state.mode
            if state.moving or (before is not None and before != state.mode):
                self.applied += 1

    def warnings(self) -> list[str]:
        """One line per silent stage."""
        out = []
        if self.adapters and not self.measured:
            out.append(
                f"the adapter ({', '.join(self.adapters)}) published no measured action in this session: no input reached the pipeline"
            )
        if self.simulators and not self.applied:
            out.append(
                f"the simulator ({', '.join(self.simulators)}) applied no command in this session: the robot never moved or switched mode"
            )
        return out


def supervise(
    sup: Supervisor, node: Node, watch: StageWatch, duration_s: float | None, on_event: Callable[[object], bool] | None = None
) -> int:
    """Run the supervisor in a thread while this one watches the bus; returns its exit code.

    ``on_event`` sees every event too and returns True to stop the session (``demo`` stops when the schedule is done).
    """
    codes: list[int] = []
    runner = threading.Thread(target=lambda: codes.append(sup.run(duration_s)), name="supervisor")
    runner.start()
    try:
        for event in node.events(tick_s=0.2):
            watch.see(event)
            if (on_event is not None and on_event(event)) or not runner.is_alive():
                break
    except KeyboardInterrupt:
        sup.say("interrupted")
    finally:
        sup.request_stop()
        runner.join()
    return codes[0] if codes else 1


def report(sup: Supervisor, watch: StageWatch) -> None:
    """The summary table, what did not run through, and the silent stages."""
    sup.say("all services stopped\n" + sup.summary())
    verdict = sup.verdict()
    if verdict:
        sup.say("not every service ran through:\n" + verdict)
    for line in watch.warnings():
        sup.say(f"warning: {line}")


def _run(args: argparse.Namespace) -> int:
    from teleassist.bus import Node
    from teleassist.bus.signals import on_stop_signals
    from teleassist.runtime.config import load_deployment
    from teleassist.runtime.preflight import check_deployment

    deployment = load_deployment(args.config, overrides=deployment_overrides(args))
    specs = child_specs(args, deployment)  # a configuration mistake fails before anything starts
    check_deployment(deployment, [instance for s in specs for _, instance in s.services])
    if args.profile == "compose":
        return profiles.run_compose(args, deployment, specs, log_dir_of(args, deployment))
    with Node(service="supervisor", session=deployment.session, bus=deployment.bus) as node:
        watch = StageWatch(node, specs)
        sup = supervisor(args, deployment, node)
        on_stop_signals(sup.request_stop)
        code = supervise(sup, node, watch, args.duration)
        report(sup, watch)
    return 1 if code == 0 and watch.warnings() else code  # a session in which a stage stayed silent did not work


COMMAND = Command(help="start the configured services as supervised processes; Ctrl-C stops them", add_arguments=_add, run=_run)
