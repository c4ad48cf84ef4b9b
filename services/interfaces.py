"""The interface plugin a stage serves: loaded once at setup, with its validated configuration and its control mapping onto the session's robot.

Every stage of one interface instance builds from the same plugin, the same
configuration table and the same robot, so the adapter's discretiser and
synthetic user, the inference's model mapping, the policy's Φ and the robot
service's motion paradigm all agree. The task (modes and task actions) comes
from the robot the deployment's robot service hosts for that instance
(:func:`session_robot`): the point robot unless it names another.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Any

import msgspec

from teleassist.errors import PluginError
from teleassist.model.vocabulary import ControlMapping
from teleassist.plugins import DEFAULT_ROBOT, LoadedInterface, LoadedRobot, load_interface, load_robot
from teleassist.runtime.config import DeploymentConfig, service_config


@dataclass(frozen=True)
class SessionRobot:
    """The robot an interface instance drives: the robot plugin and its validated configuration."""

    plugin: LoadedRobot
    config: msgspec.Struct

    @classmethod
    def load(cls, name: str = DEFAULT_ROBOT, config: dict[str, Any] | None = None) -> SessionRobot:
        plugin = load_robot(name)
        return cls(plugin, plugin.config(config or None))


@dataclass(frozen=True)
class Served:
    """One interface instance as a stage sees it."""

    plugin: LoadedInterface
    config: msgspec.Struct
    instance: str
    robot: SessionRobot = field(default_factory=SessionRobot.load)

    @functools.cached_property
    def mapping(self) -> ControlMapping:
        """The true mapping f of this interface onto the robot's task (the point robot's unless the session's robot is another)."""
        try:
            return self.robot.plugin.mapping(interface=self.plugin, interface_config=self.config, config=self.robot.config)
        except PluginError as exc:
            raise PluginError(f"interface instance {self.instance!r}: {exc}") from None

    @property
    def model_mappings(self) -> dict[tuple[str, str], ControlMapping]:
        """The mapping keyed as model files name it, so a third-party interface's models load."""
        m = self.mapping
        return {(m.interface.name, m.task.name): m}


def served(plugin_name: str, instance: str = "", config: dict[str, Any] | None = None, *, robot: SessionRobot | None = None) -> Served:
    """Load the plugin and validate its configuration; ``instance`` "" is the plugin's own name; ``robot`` None is the point robot."""
    plugin = load_interface(plugin_name)
    return Served(plugin, plugin.config(config or None), instance or plugin.name, robot or SessionRobot.load())


def session_robot(deployment: DeploymentConfig, instance: str) -> SessionRobot:
    """The robot that interface instance ``instance`` drives: the one its enabled robot service (``simulator`` kind) hosts, else the point robot."""
    from teleassist.services.simulator.config import SimulatorConfig

    for name, table in deployment.services.items():
        if deployment.kind_of(name) == "simulator" and table.get("enabled", True):
            cfg = service_config(deployment, name, SimulatorConfig)
            if (cfg.name or cfg.interface) == instance:
                return SessionRobot.load(cfg.robot, cfg.robot_config)
    return SessionRobot.load()


def adapter_table(deployment: DeploymentConfig, instance: str, plugin_name: str) -> dict[str, Any]:
    """The interface ``config`` of the deployment's adapter for interface instance ``instance`` of ``plugin_name`` ({} when there is none)."""
    from teleassist.services.adapter.config import AdapterConfig

    for name, table in deployment.services.items():
        if deployment.kind_of(name) == "adapter" and table.get("enabled", True):
            cfg = service_config(deployment, name, AdapterConfig)
            if cfg.interface == plugin_name and (cfg.name or cfg.interface) == instance:
                return dict(cfg.config)
    return {}
