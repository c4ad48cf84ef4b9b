"""Synthetic user models for simulation, by noise definition name.

A noise definition turns the true one-hot rows (p(φi | a, mode) at f(mode, a),
p(φm | φi) on the diagonal) into noisy distributions with a level η in [0, 1]:

- ``paper`` (the paper's footnote): p = (1 - η)·one-hot + η/|Φ|; η = 0 is a
  delta and η = 1 the uniform distribution. Deterministic.
- ``argallab-2020`` (the 2020 study's simulation code): the true entry is 1
  and every other entry is U(0, 1)·η, drawn once per row, then the row is
  normalised. Random, so seeded.

:func:`synthetic_arrays` builds K models at once as arrays for
:class:`~teleassist.model.inference.InferenceTables`; :func:`synthetic_model`
builds one :class:`~teleassist.model.user_model.UserModel`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from types import MappingProxyType

import numpy as np

from teleassist.model.user_model import ModelMetadata, UserModel
from teleassist.model.vocabulary import SNP_POINT_ROBOT, ControlMapping

NoiseModel = Callable[[np.ndarray, int, float, np.random.Generator], np.ndarray]
"""(true indices (...,), width, η, rng) -> rows (..., width) that sum to 1."""


def paper_noise(truth: np.ndarray, width: int, eta: float, rng: np.random.Generator) -> np.ndarray:
    """(1 - η)·one-hot + η/|Φ|."""
    return (1.0 - eta) * np.eye(width)[truth] + eta / width


def argallab_noise(truth: np.ndarray, width: int, eta: float, rng: np.random.Generator) -> np.ndarray:
    """True entry 1, others U(0, 1)·η, normalised."""
    onehot = np.eye(width, dtype=bool)[truth]
    rows = np.where(onehot, 1.0, rng.random(onehot.shape) * eta)
    return rows / rows.sum(axis=-1, keepdims=True)


NOISE_MODELS: Mapping[str, NoiseModel] = MappingProxyType({"paper": paper_noise, "argallab-2020": argallab_noise})


def noise_model(name: str) -> NoiseModel:
    """The noise definition called ``name``; a typo lists the known ones."""
    try:
        return NOISE_MODELS[name]
    except KeyError:
        raise ValueError(f"unknown noise definition {name!r}; expected one of {', '.join(NOISE_MODELS)}") from None


def synthetic_arrays(
    noise: str,
    eta_ui: float,
    eta_um: float,
    *,
    count: int = 1,
    seed: int | np.random.Generator = 0,
    mapping: ControlMapping = SNP_POINT_ROBOT,
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` synthetic models as p_ui_given_a (K, M, A, I) and p_um_given_ui (K, I, I)."""
    for eta, what in ((eta_ui, "eta_ui"), (eta_um, "eta_um")):
        if not 0.0 <= eta <= 1.0:
            raise ValueError(f"{what} must be in [0, 1], not {eta!r}")
    make = noise_model(noise)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    n_phi = len(mapping.interface.actions)
    ui = make(np.broadcast_to(mapping.phi_of.astype(np.intp), (count, *mapping.phi_of.shape)), n_phi, eta_ui, rng)
    um = make(np.broadcast_to(np.arange(n_phi), (count, n_phi)), n_phi, eta_um, rng)
    return ui, um


def synthetic_model(
    noise: str, eta_ui: float, eta_um: float, *, seed: int = 0, participant: str = "synthetic", mapping: ControlMapping = SNP_POINT_ROBOT
) -> UserModel:
    """One synthetic user model, its noise definition, levels and seed recorded in the metadata."""
    ui, um = synthetic_arrays(noise, eta_ui, eta_um, seed=seed, mapping=mapping)
    meta = ModelMetadata(
        method=f"synthetic:{noise}", options={"noise": noise, "eta_ui": str(eta_ui), "eta_um": str(eta_um), "seed": str(seed)}
    )
    return UserModel(participant, mapping, ui[0], um[0], meta)
