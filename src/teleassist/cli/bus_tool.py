"""What the bus tools (`spy`, `echo`, `replay`) share: the deployment flags and a node of their own."""

from __future__ import annotations

import argparse
import os
from typing import TYPE_CHECKING

from teleassist.cli.run_cmd import add_deployment_arguments, deployment_overrides
from teleassist.runtime.config import DeploymentConfig, load_deployment

if TYPE_CHECKING:
    from teleassist.bus import Node


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_deployment_arguments(parser)


def deployment(args: argparse.Namespace) -> DeploymentConfig:
    return load_deployment(args.config, overrides=deployment_overrides(args))


def node(args: argparse.Namespace, service: str, dep: DeploymentConfig | None = None) -> Node:
    """An unopened node for a tool; the instance carries the pid so two tools never share a liveliness token."""
    from teleassist.bus import Node  # here: every `teleassist` start builds this verb's parser

    dep = dep or deployment(args)
    return Node(service=service, instance=f"{service}-{os.getpid()}", session=dep.session, bus=dep.bus)
