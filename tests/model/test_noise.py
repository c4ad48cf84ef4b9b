"""Synthetic noise definitions by name (sampling from a model is teleassist.synthetic.user, tested there)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teleassist.model.noise import NOISE_MODELS, noise_model, synthetic_arrays, synthetic_model
from teleassist.model.vocabulary import SNP_POINT_ROBOT

ONE_HOT_UI = np.eye(4)[SNP_POINT_ROBOT.phi_of]


def test_paper_noise_runs_from_delta_to_uniform() -> None:
    ui, um = synthetic_arrays("paper", 0.0, 1.0)
    assert np.array_equal(ui[0], ONE_HOT_UI)
    assert np.allclose(um[0], 0.25)
    ui, _ = synthetic_arrays("paper", 0.4, 0.0)
    assert np.allclose(ui[0], 0.6 * ONE_HOT_UI + 0.1)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.0, 1.0), st.integers(0, 2**32 - 1))
def test_argallab_noise_keeps_the_true_entry_largest_and_is_seeded(eta: float, seed: int) -> None:
    ui, um = synthetic_arrays("argallab-2020", eta, eta, count=3, seed=seed)
    assert np.allclose(ui.sum(-1), 1.0) and np.allclose(um.sum(-1), 1.0)
    assert np.array_equal(np.argmax(ui, -1), np.broadcast_to(SNP_POINT_ROBOT.phi_of, (3, 3, 4)))
    true_entry = np.take_along_axis(ui, SNP_POINT_ROBOT.phi_of[None, :, :, None].astype(np.intp).repeat(3, 0), -1)[..., 0]
    assert np.all(true_entry >= 1.0 / (1.0 + 3 * eta) - 1e-12)  # other entries are at most η each before normalising
    again = synthetic_arrays("argallab-2020", eta, eta, count=3, seed=seed)
    assert np.array_equal(again[0], ui) and np.array_equal(again[1], um)


def test_noise_models_by_name() -> None:
    assert set(NOISE_MODELS) == {"paper", "argallab-2020"}
    with pytest.raises(ValueError, match="unknown noise definition 'gauss'; expected one of paper, argallab-2020"):
        noise_model("gauss")
    with pytest.raises(ValueError, match="eta_um must be in"):
        synthetic_arrays("paper", 0.1, 1.5)
    model = synthetic_model("argallab-2020", 0.3, 0.5, seed=4, participant="sim-3")
    assert model.metadata.method == "synthetic:argallab-2020" and model.metadata.options["eta_um"] == "0.5"
