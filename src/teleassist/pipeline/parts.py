"""Building the pipeline's cores from their configurations: shared by the services and the in-process composition.

Whatever a service builds at start, the in-process composition builds with
the same function from the same table, so both run identical code on
identical data.
"""

from __future__ import annotations

import hashlib
import time
from pathlib import Path
from typing import Any

import msgspec

from teleassist.errors import ConfigError
from teleassist.model.assistance import SafetyOptions
from teleassist.model.noise import synthetic_model
from teleassist.model.store import ModelStore
from teleassist.model.user_model import UserModel
from teleassist.model.vocabulary import POINT_ROBOT, ControlMapping
from teleassist.pipeline.adapter import AdapterCore
from teleassist.pipeline.config import AdapterConfig, InferenceConfig, PolicyConfig, SimulatorConfig, SyntheticUserConfig, model_store
from teleassist.pipeline.inference import InferenceCore
from teleassist.pipeline.policy import PolicyCore
from teleassist.pipeline.schedule import build_schedule
from teleassist.pipeline.simulator import SimulatorCore
from teleassist.pipeline.user import SyntheticUserSource
from teleassist.plugins import LoadedInterface, load_interface
from teleassist.runtime.config import DeploymentConfig, service_config
from teleassist.schemas import UserModelAnnouncement
from teleassist.synthetic import SyntheticUser
from teleassist.task import DynamicsParams


def interface(plugin_name: str, config: dict[str, Any] | None = None) -> tuple[LoadedInterface, msgspec.Struct]:
    """The loaded interface plugin and its validated configuration."""
    plugin = load_interface(plugin_name)
    return plugin, plugin.config(config or None)


def mapping_of(plugin: LoadedInterface, config: msgspec.Struct) -> ControlMapping:
    return plugin.default_mapping(task=POINT_ROBOT, config=config)


def mappings(plugin: LoadedInterface, config: msgspec.Struct) -> dict[tuple[str, str], ControlMapping]:
    """The plugin's control mapping keyed as model files name it, so a third-party interface's models load."""
    m = mapping_of(plugin, config)
    return {(m.interface.name, m.task.name): m}


def adapter_table(deployment: DeploymentConfig, instance: str, plugin_name: str) -> dict[str, Any]:
    """The interface ``config`` of the deployment's adapter for interface instance ``instance`` of plugin ``plugin_name`` ({} when there is none)."""
    for name, table in deployment.services.items():
        if deployment.kind_of(name) == "adapter" and table.get("enabled", True):
            cfg = service_config(deployment, name, AdapterConfig)
            if cfg.interface == plugin_name and (cfg.name or cfg.interface) == instance:
                return dict(cfg.config)
    return {}


# --- adapter -----------------------------------------------------------------------
def adapter(cfg: AdapterConfig) -> tuple[LoadedInterface, msgspec.Struct, AdapterCore]:
    plugin, config = interface(cfg.interface, cfg.config)
    return plugin, config, AdapterCore(plugin, config, cfg.name or plugin.name)


def synthetic_user_model(cfg: SyntheticUserConfig, plugin: LoadedInterface, config: msgspec.Struct) -> UserModel:
    """The synthetic participant's own model: the paper's synthetic noise at the configured levels, seeded."""
    return synthetic_model(
        cfg.noise, cfg.eta_ui, cfg.eta_um, seed=cfg.seed, participant=cfg.participant, mapping=mapping_of(plugin, config)
    )


def store_user_model(model: UserModel, store: Path) -> tuple[UserModel, UserModelAnnouncement]:
    """Save (a no-op when it is the current version but for its time) and announce the version's file as stored."""
    stored, _ = ModelStore(store).save(model)
    ref = model.with_ref(stored.ref)
    data = stored.path.read_bytes()
    ann = UserModelAnnouncement(
        participant=model.participant,
        interface=model.interface,
        version=str(stored.version),
        digest=hashlib.sha256(data).hexdigest(),
        model_json=data.decode(),
    )
    return ref, ann


def synthetic_source(
    cfg: AdapterConfig, plugin: LoadedInterface, config: msgspec.Struct, lake: Path
) -> tuple[SyntheticUserSource, UserModel, UserModelAnnouncement]:
    """The synthetic user, with its model written into the model store (the calibration a real participant would do)."""
    model, ann = store_user_model(synthetic_user_model(cfg.synthetic, plugin, config), model_store(cfg.synthetic.store, lake))
    user = SyntheticUser.from_model(model, temperature=cfg.synthetic.temperature, name=cfg.synthetic.participant, mapping=model.mapping)
    return SyntheticUserSource.from_config(user, plugin, config, cfg.name or plugin.name, cfg.synthetic), model, ann


# --- inference ---------------------------------------------------------------------
def inference(cfg: InferenceConfig, lake: Path) -> InferenceCore:
    """The inference core, with the participant's current model from the store when there is one."""
    plugin, config = interface(cfg.interface)
    core = InferenceCore(
        forms=list(cfg.forms),
        beta=cfg.beta,
        participant=cfg.participant,
        mappings=mappings(plugin, config),
        max_input_age_s=cfg.max_input_age_s,
    )
    store = ModelStore(model_store(cfg.store, lake))
    if store.current(cfg.participant, plugin.spec.name) is not None or cfg.version is not None:
        core.set_model(store.load(cfg.participant, plugin.spec.name, cfg.version, mappings=core.mappings))
    return core


# --- policy --------------------------------------------------------------------------
def policy(cfg: PolicyConfig) -> PolicyCore:
    plugin, config = interface(cfg.interface)
    mapping = mapping_of(plugin, config)
    safety = SafetyOptions(same_channel=cfg.same_channel, no_motion_to_switch=cfg.no_motion_to_switch, max_per_event=cfg.max_per_event)
    return PolicyCore(
        policy=cfg.policy,
        epsilon=cfg.epsilon,
        mapping=mapping,
        measured_labels=mapping.interface.actions,
        form=cfg.form,
        safety=safety,
        inference_timeout_s=cfg.inference_timeout_s,
        lockstep_timeout_s=cfg.lockstep_timeout_s,
        max_input_age_s=cfg.max_input_age_s,
    )


# --- simulator -------------------------------------------------------------------------
def simulator(cfg: SimulatorConfig, deployment: DeploymentConfig, *, epoch_ns: int | None = None) -> SimulatorCore:
    plugin = load_interface(cfg.interface)
    instance = cfg.name or plugin.name
    table = cfg.interface_config if cfg.interface_config is not None else adapter_table(deployment, instance, cfg.interface)
    config = plugin.config(table or None)
    try:
        params = DynamicsParams(linear_speed=cfg.linear_speed, angular_speed=cfg.angular_speed, dt=cfg.dt_s)
    except ValueError as exc:
        raise ConfigError(f"simulator: {exc}") from None
    return SimulatorCore(
        plugin=plugin,
        interface_config=config,
        instance=instance,
        schedule=build_schedule(cfg.schedule, participant=cfg.participant),
        params=params,
        participant=cfg.participant,
        epsilon=cfg.epsilon,
        inter_trial_s=cfg.inter_trial_s,
        frame_s=cfg.frame_s,
        epoch_ns=time.time_ns() if epoch_ns is None else epoch_ns,
        repeat=cfg.repeat,
        protocol=cfg.schedule.trials,
    )
