"""`teleassist run SERVICE`: one service in the foreground (what the supervisor and each compose container run)."""

from __future__ import annotations

import argparse
from pathlib import Path

from teleassist.cli import Command


def add_deployment_arguments(parser: argparse.ArgumentParser) -> None:
    """Flags shared by `run` and `up`: which file, which session, which bus."""
    parser.add_argument("--config", type=Path, metavar="FILE", help="deployment TOML (default: the embedded loopback configuration)")
    parser.add_argument("--session", metavar="ID", help="session id (default: from the file, else 'default')")
    parser.add_argument("--lake", type=Path, metavar="DIR", help="lake folder (default: from the file, else ./lake)")
    parser.add_argument(
        "--interface",
        metavar="NAME",
        help="the session's interface plugin, for every stage that does not name its own (default: from the file, else sip_and_puff)",
    )
    parser.add_argument("--mode", choices=["peer", "client"], help="bus mode (default: peer on loopback)")
    parser.add_argument("--connect", action="append", metavar="ENDPOINT", help="router/peer endpoint, e.g. tcp/127.0.0.1:7447 (repeatable)")
    parser.add_argument("--rendezvous", metavar="ENDPOINT", help="peer mode: the rendezvous endpoint (default tcp/127.0.0.1:7447)")


def deployment_overrides(args: argparse.Namespace) -> dict[str, object]:
    out: dict[str, object] = {}
    if args.session:
        out["session"] = args.session
    if args.lake:
        out["lake"] = str(args.lake)
    if getattr(args, "interface", None):
        out["interface"] = args.interface
    if args.mode:
        out["bus.mode"] = args.mode
    if args.connect:
        out["bus.connect"] = args.connect
    if args.rendezvous:
        out["bus.rendezvous"] = args.rendezvous
    return out


def _add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("service", metavar="SERVICE", help="service kind, e.g. policy (see `teleassist plugins list`)")
    parser.add_argument("--instance", metavar="NAME", help="instance name: its [services.NAME] table and liveliness key (default: SERVICE)")
    parser.add_argument(
        "--set", action="append", default=[], metavar="FIELD=VALUE", help="override one config field of this service (repeatable)"
    )
    parser.add_argument(
        "--port",
        type=int,
        metavar="PORT",
        help="TCP port of a service that serves one, e.g. the study web app (same as --set port=PORT; default: its config)",
    )
    add_deployment_arguments(parser)


def _run(args: argparse.Namespace) -> int:
    from teleassist.runtime import logs
    from teleassist.runtime.config import load_deployment, service_config
    from teleassist.runtime.preflight import check_configs
    from teleassist.runtime.service import Context, run_service, service_class
    from teleassist.runtime.supervisor import die_with_parent

    die_with_parent()
    cls = service_class(args.service)
    instance = args.instance or args.service
    deployment = load_deployment(args.config, overrides=deployment_overrides(args))
    settings = [*args.set, *([f"port={args.port}"] if args.port is not None else [])]
    config = service_config(deployment, instance, cls.Config, settings=settings)
    check_configs(deployment, {instance: config})
    log = logs.configure(instance, config.log_level)
    context = Context(session=deployment.session, instance=instance, lake=Path(deployment.lake), deployment=deployment)
    return run_service(cls, config, context, log=log)


COMMAND = Command(help="run one service in the foreground until SIGINT/SIGTERM", add_arguments=_add, run=_run)
