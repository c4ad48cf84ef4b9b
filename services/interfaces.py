"""The interface plugin a stage serves: loaded once at setup, with its validated configuration and control mapping.

Every stage of one interface instance builds from the same plugin and the same
configuration table, so the adapter's discretiser, the inference's model
mapping, the policy's Φ and the simulator's motion paradigm all agree.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import msgspec

from teleassist.model.vocabulary import POINT_ROBOT, ControlMapping
from teleassist.plugins import LoadedInterface, load_interface
from teleassist.runtime.config import DeploymentConfig, service_config


@dataclass(frozen=True)
class Served:
    """One interface instance as a stage sees it."""

    plugin: LoadedInterface
    config: msgspec.Struct
    instance: str

    @property
    def mapping(self) -> ControlMapping:
        """The true mapping f of this interface onto the point robot."""
        return self.plugin.default_mapping(task=POINT_ROBOT, config=self.config)

    @property
    def model_mappings(self) -> dict[tuple[str, str], ControlMapping]:
        """The mapping keyed as model files name it, so a third-party interface's models load."""
        m = self.mapping
        return {(m.interface.name, m.task.name): m}


def served(plugin_name: str, instance: str = "", config: dict[str, Any] | None = None) -> Served:
    """Load the plugin and validate its configuration; ``instance`` "" is the plugin's own name."""
    plugin = load_interface(plugin_name)
    return Served(plugin, plugin.config(config or None), instance or plugin.name)


def adapter_table(deployment: DeploymentConfig, instance: str, plugin_name: str) -> dict[str, Any]:
    """The interface ``config`` of the deployment's adapter for interface instance ``instance`` of ``plugin_name`` ({} when there is none)."""
    from teleassist.services.adapter.config import AdapterConfig

    for name, table in deployment.services.items():
        if deployment.kind_of(name) == "adapter" and table.get("enabled", True):
            cfg = service_config(deployment, name, AdapterConfig)
            if cfg.interface == plugin_name and (cfg.name or cfg.interface) == instance:
                return dict(cfg.config)
    return {}
