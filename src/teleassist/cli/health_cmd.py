"""`teleassist health INSTANCE...`: exit 0 when every instance is alive and beating, 1 otherwise (healthchecks, probes)."""

from __future__ import annotations

import argparse

from teleassist.cli import Command
from teleassist.cli.run_cmd import add_deployment_arguments, deployment_overrides


def _add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("instances", nargs="+", metavar="INSTANCE", help="service instance names, e.g. policy simulator (or router)")
    parser.add_argument(
        "--timeout", type=float, default=2.0, metavar="SECONDS", help="how long to wait for each instance's heartbeat (default: 2.0)"
    )
    parser.add_argument("--quiet", action="store_true", help="print nothing; the exit code says it all")
    add_deployment_arguments(parser)


def _run(args: argparse.Namespace) -> int:
    from teleassist.errors import UsageError
    from teleassist.runtime.config import load_deployment
    from teleassist.runtime.health import check

    deployment = load_deployment(args.config, overrides=deployment_overrides(args))
    try:
        results = check(deployment.bus, deployment.session, args.instances, timeout_s=args.timeout)
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if not args.quiet:
        for r in results:
            print(r.describe())
    return 0 if all(r.healthy for r in results) else 1


COMMAND = Command(
    help="check that service instances are alive (liveliness token and a fresh heartbeat); exit 1 if not", add_arguments=_add, run=_run
)
