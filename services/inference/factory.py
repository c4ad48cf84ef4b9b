"""Building the inference core from ``[services.inference]``, with the participant's current model from the store."""

from __future__ import annotations

from pathlib import Path

from teleassist.model.store import ModelStore, store_beside
from teleassist.services.inference.config import InferenceConfig
from teleassist.services.inference.core import InferenceCore
from teleassist.services.interfaces import Served, SessionRobot, served


def build_inference(cfg: InferenceConfig, lake: Path, *, robot: SessionRobot | None = None) -> tuple[Served, InferenceCore]:
    """``robot``: the session's robot, whose task the model maps onto (None: the point robot)."""
    interface = served(cfg.interface, cfg.name, robot=robot)
    core = InferenceCore(cfg, mappings=interface.model_mappings)
    store = ModelStore(store_beside(lake, cfg.store))
    if store.current(cfg.participant, interface.plugin.spec.name) is not None or cfg.version is not None:
        core.set_model(store.load(cfg.participant, interface.plugin.spec.name, cfg.version, mappings=core.mappings))
    return interface, core
