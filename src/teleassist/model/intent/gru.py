"""A small GRU over the standardised per-sample features, softmax over Φ at every sample: the forward pass in numpy.

The equations are PyTorch's ``nn.GRU`` (gates r, z, n stacked in that order
in ``w_ih``/``w_hh``), so weights trained with torch run here unchanged and
inference needs no torch::

    r = σ(W_ir x + b_ir + W_hr h + b_hr)
    z = σ(W_iz x + b_iz + W_hz h + b_hz)
    n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))
    h' = (1 - z) ⊙ n + z ⊙ h,   logits = W_out h' + b_out

The training (PyTorch, an optional extra) is in :mod:`teleassist.model.intent.gru_train`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class GruWeights:
    """One GRU layer and the linear read-out: ``w_ih`` (3H, d), ``w_hh`` (3H, H), ``b_ih``/``b_hh`` (3H,), ``w_out`` (|Φ|, H), ``b_out`` (|Φ|,)."""

    w_ih: np.ndarray
    w_hh: np.ndarray
    b_ih: np.ndarray
    b_hh: np.ndarray
    w_out: np.ndarray
    b_out: np.ndarray

    @property
    def hidden(self) -> int:
        return self.w_hh.shape[1]

    @property
    def features(self) -> int:
        return self.w_ih.shape[1]

    def step(self, h: np.ndarray, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(h', logits) for one sample."""
        n = self.hidden
        gi = self.w_ih @ x + self.b_ih
        gh = self.w_hh @ h + self.b_hh
        rz = 1.0 / (1.0 + np.exp(-(gi[: 2 * n] + gh[: 2 * n])))
        cand = np.tanh(gi[2 * n :] + rz[:n] * gh[2 * n :])
        z = rz[n:]
        h = cand + z * (h - cand)
        return h, self.w_out @ h + self.b_out

    def run(self, xs: np.ndarray) -> np.ndarray:
        """(T, |Φ|) logits at every sample of one blow from the zero state."""
        h = np.zeros(self.hidden)
        out = np.empty((len(xs), self.b_out.shape[0]))
        for t, x in enumerate(xs):
            h, out[t] = self.step(h, x)
        return out
