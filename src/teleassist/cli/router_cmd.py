"""`teleassist router`: a Zenoh router for client-mode services on several machines (or in compose)."""

from __future__ import annotations

import argparse
from pathlib import Path

from teleassist.cli import Command


def _add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="router configuration in zenohd's JSON5 format, e.g. deploy/zenoh/onboard-router.json5 (default: loopback tcp/127.0.0.1:7447, no scouting)",
    )
    parser.add_argument(
        "--listen",
        action="append",
        default=[],
        metavar="ENDPOINT",
        help="replace the file's listen endpoints, e.g. tls/0.0.0.0:7447 (repeatable; default: the file's)",
    )
    parser.add_argument(
        "--session", default="default", metavar="ID", help="session under which the router declares its liveliness token (default: default)"
    )
    parser.add_argument("--instance", default="router", metavar="NAME", help="instance name in the liveliness token (default: router)")
    parser.add_argument(
        "--metrics-port",
        type=int,
        default=-1,
        metavar="PORT",
        help="serve /metrics on this TCP port; 0 picks a free one (default: -1, off)",
    )
    parser.add_argument("--metrics-host", default="127.0.0.1", metavar="ADDR", help="address of /metrics (default: 127.0.0.1)")
    parser.add_argument("--log-level", default="info", choices=["debug", "info", "warning", "error"], help="log level (default: info)")


def _run(args: argparse.Namespace) -> int:
    import threading

    from teleassist.bus.signals import on_stop_signals
    from teleassist.errors import UsageError
    from teleassist.runtime import logs
    from teleassist.runtime.router import router_config, run_router
    from teleassist.runtime.supervisor import die_with_parent
    from teleassist.schemas import keys

    die_with_parent()
    for value, what in ((args.session, "session id"), (args.instance, "instance")):
        try:
            keys.check_segment(value, what)
        except ValueError as exc:
            raise UsageError(str(exc)) from None
    conf = router_config(args.config, listen=args.listen)
    log = logs.configure(args.instance, args.log_level)
    stop = threading.Event()
    on_stop_signals(stop.set)
    return run_router(
        conf,
        session=args.session,
        instance=args.instance,
        metrics_host=args.metrics_host,
        metrics_port=args.metrics_port,
        stop=stop,
        log=log,
    )


COMMAND = Command(
    help="run a Zenoh router (zenohd's JSON5 configuration: listen endpoints, TLS, access control)", add_arguments=_add, run=_run
)
