"""`teleassist up`: start the configured services as supervised processes on the embedded default."""

from __future__ import annotations

import argparse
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
    """One child per enabled service instance (or per ``--only``), with the command line that runs it."""
    from teleassist.errors import UsageError
    from teleassist.runtime.service import service_classes
    from teleassist.runtime.supervisor import ChildSpec, child_argv

    installed = service_classes()
    specs = []
    for instance, table in deployment.services.items():
        if not table.get("enabled", True) or (getattr(args, "only", None) and instance not in args.only):
            continue
        kind = deployment.kind_of(instance)
        if kind not in installed:
            raise UsageError(f"service instance '{instance}' names unknown service {kind!r}; installed: {', '.join(sorted(installed))}")
        argv = child_argv(kind, instance, config=args.config, session=deployment.session, lake=Path(deployment.lake))
        if args.mode:
            argv += ["--mode", args.mode]
        for endpoint in args.connect or []:
            argv += ["--connect", endpoint]
        if args.rendezvous:
            argv += ["--rendezvous", args.rendezvous]
        specs.append(ChildSpec(instance, kind, argv))
    if not specs:
        raise UsageError("no service to start: the configuration enables none (or --only matched none)")
    return specs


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


def _run(args: argparse.Namespace) -> int:
    from teleassist.bus import Node
    from teleassist.bus.signals import on_stop_signals
    from teleassist.runtime.config import load_deployment

    deployment = load_deployment(args.config, overrides=deployment_overrides(args))
    specs = child_specs(args, deployment)  # a configuration mistake fails before anything starts
    if args.profile == "compose":
        return profiles.run_compose(args, deployment, specs, log_dir_of(args, deployment))
    with Node(service="supervisor", session=deployment.session, bus=deployment.bus) as node:
        sup = supervisor(args, deployment, node)
        on_stop_signals(sup.request_stop)
        code = sup.run(args.duration)
        sup.say("all services stopped\n" + sup.summary())
    return code


COMMAND = Command(help="start the configured services as supervised processes; Ctrl-C stops them", add_arguments=_add, run=_run)
