"""Building the simulator core from ``[services.simulator]``: the interface it drives, the schedule, the session clock."""

from __future__ import annotations

import time

from teleassist.runtime.config import DeploymentConfig
from teleassist.services.interfaces import adapter_table, served
from teleassist.services.simulator.config import SimulatorConfig
from teleassist.services.simulator.core import SimulatorCore
from teleassist.services.simulator.schedule import build_schedule


def build_simulator(cfg: SimulatorConfig, deployment: DeploymentConfig, *, epoch_ns: int | None = None) -> SimulatorCore:
    """The core; the interface configuration is the simulator's own table, else the deployment's adapter's for this instance."""
    instance = cfg.name or cfg.interface
    table = cfg.config if cfg.config is not None else adapter_table(deployment, instance, cfg.interface)
    return SimulatorCore(
        cfg,
        interface=served(cfg.interface, instance, table),
        schedule=build_schedule(cfg.schedule, participant=cfg.participant),
        epoch_ns=time.time_ns() if epoch_ns is None else epoch_ns,
    )
