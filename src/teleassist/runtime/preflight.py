"""What is checked before anything starts: every configuration, every plugin it names, and who serves each stage.

``teleassist up`` and ``teleassist demo`` check every service instance they are
about to start, ``teleassist run`` the one it runs, so a bad value is one line
naming the file, the table and the field (exit 2) instead of a service that
restarts in a loop with the reason in its log:

- each instance's table validates against its service's Config Struct
  (:func:`~teleassist.runtime.config.service_config`);
- each plugin it names loads: the interface plugin (``interface``) and its
  configuration table (``config``), the assistance policy (``policy``) and
  the conditions (``conditions``, ``schedule.conditions``), the trial schedule
  (``schedule``: its trial set), the replay source (``replay``);
- an adapter with ``source = "synthetic"`` names an interface with a generative
  model (the synthetic participant drives it through that);
- every stage that serves an interface instance (inference, policy, simulator:
  a configuration with ``interface`` and ``name``) is served by an enabled
  adapter of the deployment with the same interface and instance, when the
  deployment has adapters at all; and every adapter checked is served by at
  least one such stage, when the deployment has stages at all (``teleassist
  run adapter --set interface=joystick`` beside stages of the sip-and-puff
  would drive nothing). Each error names both sides.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from typing import Any

from teleassist.errors import ConfigError, PluginError, TeleassistError
from teleassist.runtime.config import DeploymentConfig, ServiceConfig, service_config

ADAPTER = "adapter"


def check_deployment(
    deployment: DeploymentConfig, instances: Sequence[str], *, environ: Mapping[str, str] | None = None
) -> dict[str, ServiceConfig]:
    """Validate ``instances`` (and the adapters they depend on) before any starts; returns their configurations."""
    from teleassist.plugins import load_interface
    from teleassist.runtime.service import service_class

    environ = os.environ if environ is None else environ
    try:
        load_interface(deployment.interface)
    except PluginError as exc:
        raise ConfigError(f"{deployment.origin}: interface (the session's, for every stage): {exc}") from None
    configs = {i: service_config(deployment, i, service_class(deployment.kind_of(i)).Config, environ=environ) for i in instances}
    check_configs(deployment, configs, environ=environ)
    return configs


def check_configs(deployment: DeploymentConfig, configs: Mapping[str, ServiceConfig], *, environ: Mapping[str, str] | None = None) -> None:
    """The plugin and adapter checks of already validated configurations (``teleassist run`` passes its one, flags applied)."""
    for instance, cfg in configs.items():
        check_plugins(deployment, instance, cfg)
    environ = os.environ if environ is None else environ
    adapters, stages = _served(deployment, configs, environ=environ, adapters=True), _served(deployment, configs, environ=environ)
    for checked, others, what in ((stages, adapters, "adapter"), (adapters, stages, "stage")):
        if not others:
            continue
        for instance, served in checked.items():
            if instance in configs and served not in others.values():
                offered = "; ".join(f"[services.{a}] serves {i!r} (instance {n})" for a, (i, n) in others.items())
                hint = next(iter(others.values()))[0] if what == "adapter" else served[0]
                raise ConfigError(
                    f"{deployment.origin}: [services.{instance}] interface: {served[0]!r} (instance {served[1]}) is served by no {what} "
                    f'of the session: {offered}; name the session\'s interface once (interface = "{hint}" at the top of the file, or --interface {hint})'
                )


def _served(
    deployment: DeploymentConfig, configs: Mapping[str, ServiceConfig], *, environ: Mapping[str, str], adapters: bool = False
) -> dict[str, tuple[str, str]]:
    """Every enabled adapter (``adapters``) or stage of the deployment → the (interface, instance) it serves.

    A stage is a service whose configuration names an interface instance (``interface`` and ``name``) and is not an adapter;
    the checked configurations are used where given (their flags applied), the file's otherwise.
    """
    from teleassist.runtime.service import service_classes

    classes = service_classes()
    out = {}
    for name, table in deployment.services.items():
        kind = deployment.kind_of(name)
        if (kind == ADAPTER) != adapters or not table.get("enabled", True) or kind not in classes:
            continue
        fields = classes[kind].Config.__struct_fields__
        if "interface" not in fields or "name" not in fields:
            continue
        cfg = configs.get(name) or service_config(deployment, name, classes[kind].Config, environ=environ)
        out[name] = (cfg.interface, cfg.name or cfg.interface)  # type: ignore[attr-defined]
    return out


def check_plugins(deployment: DeploymentConfig, instance: str, cfg: ServiceConfig) -> None:
    """Every plugin ``cfg`` names loads and its own configuration validates; ConfigError names the file, table and field."""
    from teleassist.plugins import load_interface, load_replay_source, validated_config
    from teleassist.plugins.assistance import load_policy

    def fail(field: str, exc: Exception) -> ConfigError:
        table, _, name = f"{instance}.{field}".rpartition(".")
        return ConfigError(f"{deployment.origin}: [services.{table}] {name}: {exc}")

    plugin = None
    if isinstance(getattr(cfg, "interface", None), str):
        try:
            plugin = load_interface(cfg.interface)  # type: ignore[attr-defined]
        except PluginError as exc:
            raise fail("interface", exc) from None
        table = getattr(cfg, "config", None)
        if isinstance(table, dict):
            try:
                plugin.config(table or None)
            except ConfigError as exc:
                raise fail("config", exc) from None
    for field, names in _policies(cfg):
        for name in names:
            try:
                load_policy(name)
            except PluginError as exc:
                raise fail(field, exc) from None
    schedule = getattr(cfg, "schedule", None)
    if schedule is not None:
        from teleassist.services.simulator.schedule import build_schedule

        try:
            build_schedule(schedule, participant=getattr(cfg, "participant", "check"))
        except (TeleassistError, ValueError) as exc:
            raise fail("schedule.trials", exc) from None
    source = getattr(cfg, "source", None)
    if deployment.kind_of(instance) == ADAPTER and plugin is not None:
        if source == "synthetic" and not plugin.drivable:
            raise fail(
                "source",
                ConfigError(
                    f"interface {plugin.name!r} has no generative model (the contract's generative hook), "
                    "so the synthetic participant cannot drive it; choose another source"
                ),
            )
        if source == "replay":
            replay = cfg.replay  # type: ignore[attr-defined]
            try:
                replay_source = load_replay_source(replay.source)
            except PluginError as exc:
                raise fail("replay.source", exc) from None
            try:
                validated_config(replay_source.config_type, replay.config, f"replay source {replay.source!r}")
            except ConfigError as exc:
                raise fail("replay.config", exc) from None


def _policies(cfg: Any) -> list[tuple[str, list[str]]]:
    """The assistance policies a configuration names, by field."""
    out = []
    if isinstance(getattr(cfg, "policy", None), str):
        out.append(("policy", [cfg.policy]))
    if isinstance(getattr(cfg, "conditions", None), list):
        out.append(("conditions", list(cfg.conditions)))
    schedule = getattr(cfg, "schedule", None)
    if isinstance(getattr(schedule, "conditions", None), list | tuple):
        out.append(("schedule.conditions", list(schedule.conditions)))
    return out
