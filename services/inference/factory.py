"""Building the inference core from ``[services.inference]``, with the participant's current model (and intent model) from the store."""

from __future__ import annotations

from pathlib import Path

from teleassist.errors import ConfigError
from teleassist.model.errors import ModelError, StoreError
from teleassist.model.intent import IntentModel, IntentStore, load_intent_model
from teleassist.model.intent.model import POOLED
from teleassist.model.store import ModelStore, store_beside
from teleassist.services.inference.config import InferenceConfig
from teleassist.services.inference.core import InferenceCore
from teleassist.services.interfaces import Served, SessionRobot, served


def build_inference(cfg: InferenceConfig, lake: Path, *, robot: SessionRobot | None = None) -> tuple[Served, InferenceCore]:
    """``robot``: the session's robot, whose task the model maps onto (None: the point robot)."""
    interface = served(cfg.interface, cfg.name, robot=robot)
    root = store_beside(lake, cfg.store)
    intent = load_intent(cfg, root, interface.plugin.spec.name) if "interface" in cfg.forms else None
    core = InferenceCore(cfg, mappings=interface.model_mappings, intent=intent)
    core.name = interface.instance
    store = ModelStore(root)
    if store.current(cfg.participant, interface.plugin.spec.name) is not None or cfg.version is not None:
        core.set_model(store.load(cfg.participant, interface.plugin.spec.name, cfg.version, mappings=core.mappings))
    return interface, core


def load_intent(cfg: InferenceConfig, root: Path, interface: str) -> IntentModel:
    """The interface form's intent model: ``cfg.intent_model`` (a file or a store id), else the participant's, else the pooled one.

    A missing or wrong model is a :class:`~teleassist.errors.ConfigError` at start: the form cannot run without one.
    """
    where = cfg.intent_model
    try:
        model = load_intent_model(where) if where.endswith(".json") else _from_store(IntentStore(root), where, cfg.participant, interface)
    except (ModelError, StoreError) as exc:
        raise ConfigError(f"[services.inference] forms has 'interface', but its intent model cannot be loaded: {exc}") from None
    if model.interface != interface:
        raise ConfigError(f"the intent model {model.ref} is for {model.interface}, not for the served interface {interface}")
    return model


def _from_store(store: IntentStore, ref: str, participant: str, interface: str) -> IntentModel:
    if not ref:
        try:
            return store.load(participant, interface)
        except StoreError:
            return store.load(POOLED, interface)
    parts = ref.split("/")
    if len(parts) not in (2, 3) or (len(parts) == 3 and not parts[2].isdigit()):
        raise StoreError(f"intent_model {ref!r}: expected a file …/x.json or a store id participant/interface[/N]")
    return store.load(parts[0], parts[1], int(parts[2]) if len(parts) == 3 else None)
