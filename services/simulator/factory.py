"""Building the robot service's core from ``[services.simulator]``: the robot plugin, the interface it is driven by, the schedule, the clock."""

from __future__ import annotations

import time

from teleassist.errors import ConfigError, PluginError
from teleassist.runtime.config import DeploymentConfig
from teleassist.services.interfaces import SessionRobot, adapter_table, served
from teleassist.services.simulator.config import SimulatorConfig
from teleassist.services.simulator.core import SimulatorCore
from teleassist.services.simulator.schedule import STUDY, block_order, build_schedule


def build_simulator(cfg: SimulatorConfig, deployment: DeploymentConfig, *, epoch_ns: int | None = None) -> SimulatorCore:
    """The core; the interface configuration is the service's own table, else the deployment's adapter's for this instance.

    A robot that cannot run on the configured clock, or that cannot say a* (no state input) under a schedule whose
    conditions need it, is a configuration error at start, naming the option.
    """
    instance = cfg.name or cfg.interface
    table = cfg.config if cfg.config is not None else adapter_table(deployment, instance, cfg.interface)
    robot = SessionRobot.load(cfg.robot, cfg.robot_config)
    if cfg.clock not in robot.plugin.clocks:
        raise ConfigError(
            f'simulator: robot {cfg.robot!r} runs on the {" or ".join(robot.plugin.clocks)} clock; set clock = "{robot.plugin.clocks[0]}"'
        )
    if not robot.plugin.knows_task(config=robot.config) and cfg.schedule.trials != STUDY:
        needing = needs_optimal_action(block_order(cfg.schedule))
        if needing:
            raise ConfigError(
                f"simulator: robot {cfg.robot!r} has no state input, so a* is unknown and conditions {', '.join(needing)} cannot assist; "
                f'give it one (its robot_config names the state topic) or use conditions = ["none"]'
            )
    return SimulatorCore(
        cfg,
        interface=served(cfg.interface, instance, table, robot=robot),
        schedule=build_schedule(cfg.schedule, participant=cfg.participant, robot=robot),
        epoch_ns=time.time_ns() if epoch_ns is None else epoch_ns,
    )


def needs_optimal_action(conditions: list[str]) -> list[str]:
    """The conditions whose assistance policy uses the inference (which needs a*), in order, each once."""
    from teleassist.plugins.assistance import load_policy

    out: list[str] = []
    for condition in dict.fromkeys(conditions):
        try:
            if load_policy(condition).uses_inference:
                out.append(condition)
        except PluginError:
            out.append(condition)  # an unknown policy cannot be shown not to need it
    return out
