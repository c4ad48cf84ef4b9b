"""Building the adapter's core and its synthetic participant from ``[services.<adapter>]``.

The adapter service and the in-process composition call the same functions on
the same table, so both run identical code on identical data.
"""

from __future__ import annotations

from pathlib import Path

import msgspec
import numpy as np

from teleassist.model.noise import synthetic_model
from teleassist.model.store import ModelStore, store_beside
from teleassist.model.user_model import UserModel
from teleassist.schemas import UserModelAnnouncement
from teleassist.services.adapter.config import AdapterConfig, SyntheticUserConfig
from teleassist.services.adapter.core import AdapterCore
from teleassist.services.adapter.synthetic import SyntheticUserSource
from teleassist.services.interfaces import Served, SessionRobot, served
from teleassist.synthetic import SyntheticUser
from teleassist.synthetic.distortion import interface_distortion


def build_adapter(cfg: AdapterConfig, *, robot: SessionRobot | None = None) -> tuple[Served, AdapterCore]:
    """The interface instance the adapter serves (mapped onto the session's ``robot``; None: the point robot) and its discretiser core."""
    interface = served(cfg.interface, cfg.name, cfg.config, robot=robot)
    return interface, AdapterCore(interface.plugin, interface.config, interface.instance)


def synthetic_user_model(cfg: SyntheticUserConfig, interface: Served) -> UserModel:
    """The synthetic participant's own model, seeded: p(φi|a) of the noise definition at ``eta_ui``, and p(φm|φi) either of the
    noise definition at ``eta_um`` or (``distortion = "interface"``) the interface's own, measured by Monte Carlo from its generative
    model impaired by ``eta_um`` through its real discretiser (what a perfect calibration of that person would find)."""
    model = synthetic_model(cfg.noise, cfg.eta_ui, cfg.eta_um, seed=cfg.seed, participant=cfg.participant, mapping=interface.mapping)
    if cfg.distortion == "noise":
        return model
    measured = interface_distortion(
        interface.plugin, config=interface.config, impairment=cfg.eta_um, attempts=cfg.attempts, seed=np.random.SeedSequence([cfg.seed, 2])
    )
    options = {**model.metadata.options, "distortion": "interface", "attempts": str(cfg.attempts)}
    meta = msgspec.structs.replace(model.metadata, method=f"{model.metadata.method}+interface:{interface.plugin.name}", options=options)
    return UserModel(cfg.participant, interface.mapping, model.p_ui_given_a, measured.matrix(), meta)


def store_user_model(model: UserModel, store: Path) -> tuple[UserModel, UserModelAnnouncement]:
    """Save (a no-op when it is the current version but for its time) and announce the version's file as stored."""
    stored, _ = ModelStore(store).save(model)
    return model.with_ref(stored.ref), stored.announcement()


def build_synthetic_user(cfg: AdapterConfig, interface: Served, lake: Path) -> tuple[SyntheticUserSource, UserModel, UserModelAnnouncement]:
    """The synthetic user, with its model written into the model store (the calibration a real participant would do)."""
    model, announcement = store_user_model(synthetic_user_model(cfg.synthetic, interface), store_beside(lake, cfg.synthetic.store))
    user = SyntheticUser.from_model(model, temperature=cfg.synthetic.temperature, name=cfg.synthetic.participant, mapping=model.mapping)
    return SyntheticUserSource.from_config(user, interface.plugin, interface.config, interface.instance, cfg.synthetic), model, announcement
