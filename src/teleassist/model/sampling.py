"""The generative direction of a user model, vectorised: φi ~ p(φi | a, mode) and φm ~ p(φm | φi) for many lanes.

A simulated step of n episodes draws n uniforms per variable and compares
them with cumulative tables precomputed from the (stacked) models, so drawing
costs a few numpy operations per step whatever n is. The caller owns the
random generator, which keeps seeded runs reproducible bit for bit.
"""

from __future__ import annotations

import numpy as np

from teleassist.model.inference import InferenceTables


class Sampler:
    """Cumulative tables of K stacked models: ``cdf_ui`` (K, M, A, I) and ``cdf_um`` (K, I, J)."""

    def __init__(self, tables: InferenceTables) -> None:
        self.cdf_ui = np.cumsum(tables.p_ui_given_a, axis=-1)
        self.cdf_um = np.cumsum(tables.p_um_given_ui, axis=-1)
        # The last bin catches rounding: a uniform draw just below 1 must land in the last category.
        self.cdf_ui[..., -1] = np.inf
        self.cdf_um[..., -1] = np.inf
        self._ui_rows = self.cdf_ui.reshape(-1, self.cdf_ui.shape[-1])
        self._um_rows = self.cdf_um.reshape(-1, self.cdf_um.shape[-1])
        self._shape = tables.p_ui_given_a.shape

    def intended(self, mode: np.ndarray, action: np.ndarray, u: np.ndarray, model: np.ndarray | None = None) -> np.ndarray:
        """φi for each lane, from uniforms ``u`` in [0, 1)."""
        K, M, A, _ = self._shape
        row = np.asarray(mode, dtype=np.intp) * A + np.asarray(action, dtype=np.intp)
        if model is not None:
            row = row + np.asarray(model, dtype=np.intp) * (M * A)
        return _draw(self._ui_rows[row], u)

    def measured(self, intended: np.ndarray, u: np.ndarray, model: np.ndarray | None = None) -> np.ndarray:
        """φm (index into the measured labels) for each lane, from uniforms ``u``."""
        row = np.asarray(intended, dtype=np.intp)
        if model is not None:
            row = row + np.asarray(model, dtype=np.intp) * self.cdf_um.shape[1]
        return _draw(self._um_rows[row], u)


def _draw(cdf_rows: np.ndarray, u: np.ndarray) -> np.ndarray:
    return (np.asarray(u)[:, None] >= cdf_rows).sum(axis=1).astype(np.int8)
