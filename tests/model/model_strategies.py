"""Hypothesis strategies and small builders for user models (shared by the tests in this folder)."""

from __future__ import annotations

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from teleassist.model.user_model import ModelMetadata, UserModel
from teleassist.model.vocabulary import SNP_POINT_ROBOT

# Exact zeros and exact ties matter (impossible evidence, argmax tie-break), so draw them on purpose.
_ENTRY = st.one_of(st.just(0.0), st.just(0.25), st.just(0.5), st.floats(0.0, 1.0, allow_nan=False, allow_infinity=False))


def normalise(a: np.ndarray) -> np.ndarray:
    """Rows that sum to 1; an all-zero row becomes uniform."""
    total = a.sum(axis=-1, keepdims=True)
    a = np.where(total == 0, 1.0, a)
    return a / a.sum(axis=-1, keepdims=True)


def distributions(*shape: int) -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(np.float64, shape, elements=_ENTRY).map(normalise)


@st.composite
def user_models(draw: st.DrawFn, measured: tuple[str, ...] = ()) -> UserModel:
    labels = measured or SNP_POINT_ROBOT.interface.actions
    ui = draw(distributions(3, 4, 4))
    um = draw(distributions(4, len(labels)))
    return UserModel("P01", SNP_POINT_ROBOT, ui, um, ModelMetadata(method="hypothesis"), measured_labels=labels)


def one_hot_model(participant: str = "P01") -> UserModel:
    """The noise-free user: p(φi|a) at f(mode, a), p(φm|φi) the identity."""
    ui = np.eye(4)[SNP_POINT_ROBOT.phi_of]
    return UserModel(participant, SNP_POINT_ROBOT, ui, np.eye(4), ModelMetadata(method="test"))
