"""`teleassist colocate INSTANCE...`: several services as nodes of one process on one Zenoh session (what `up --profile colocated` runs)."""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from teleassist.cli import Command
from teleassist.cli.run_cmd import add_deployment_arguments, deployment_overrides

PROCESS = "control"
"""The name the process logs under (each stage's own lines name the stage)."""


def _add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "instances",
        nargs="+",
        metavar="INSTANCE",
        help="service instances ([services.NAME] tables), started in this order, stopped in reverse",
    )
    add_deployment_arguments(parser)


def _run(args: argparse.Namespace) -> int:
    from teleassist.runtime import logs
    from teleassist.runtime.colocated import Colocated, Stage
    from teleassist.runtime.config import load_deployment, service_config
    from teleassist.runtime.preflight import check_configs
    from teleassist.runtime.service import PROCESS_LINK_WAIT_S, Context, service_class, take_niceness
    from teleassist.runtime.supervisor import die_with_parent

    die_with_parent()
    deployment = load_deployment(args.config, overrides=deployment_overrides(args))
    stages = []
    for instance in args.instances:
        cls = service_class(deployment.kind_of(instance))
        context = Context(session=deployment.session, instance=instance, lake=Path(deployment.lake), deployment=deployment)
        stages.append(Stage(cls, service_config(deployment, instance, cls.Config), context))
    check_configs(deployment, {s.context.instance: s.config for s in stages})
    levels = ("debug", "info", "warning", "error")
    log = logs.configure(PROCESS, min((s.config.log_level for s in stages), key=levels.index), stages=args.instances)
    for s in stages:  # each stage at its own level, under the process's most verbose one
        logging.getLogger(f"teleassist.{s.context.instance}").setLevel(s.config.log_level.upper())
    take_niceness(min(s.config.nice for s in stages), log)
    return Colocated(stages, deployment.bus, log=log, freeze=True, link_wait_s=PROCESS_LINK_WAIT_S).run()


COMMAND = Command(
    help="run several services as nodes of one process on one Zenoh session, handing messages over in-process; Ctrl-C stops them",
    add_arguments=_add,
    run=_run,
)
