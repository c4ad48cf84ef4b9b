"""The baseline: regularised multinomial logistic regression on causal summaries of the blow so far.

At each sample the summary of the standardised per-sample features z_1..z_t
is [z_t, mean, max, min] (running, so it costs O(features) per sample and
never looks ahead); p(φi | samples so far) = softmax(W s_t + b). Fitted with
scipy's L-BFGS on every prefix of every training blow, each blow weighing
the same, with an L2 penalty on W; fine-tuning penalises the distance to the
weights it starts from instead (``anchor``), so a few blows of one person
move a pooled model only as far as they support.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

SUMMARY = ("last", "mean", "max", "min")
_LOG_P_FLOOR = -100.0
"""log p below this counts as this in the gradient: exp of less would be a subnormal float, which is very slow arithmetic."""
"""The running statistics of each feature, in the order the weights see them."""


@dataclass(frozen=True)
class LogisticWeights:
    """``w`` is (|Φ|, len(SUMMARY) · features), ``b`` is (|Φ|,)."""

    w: np.ndarray
    b: np.ndarray

    @property
    def features(self) -> int:
        return self.w.shape[1] // len(SUMMARY)


class RunningSummary:
    """[z_t, mean, max, min] of the samples so far, updated in place one sample at a time."""

    __slots__ = ("_max", "_min", "_n", "_out", "_sum", "d")

    def __init__(self, d: int) -> None:
        self.d = d
        self._out = np.empty(len(SUMMARY) * d)
        self.reset()

    def reset(self) -> None:
        self._n = 0
        self._sum = np.zeros(self.d)
        self._max = np.full(self.d, -np.inf)
        self._min = np.full(self.d, np.inf)

    def step(self, z: np.ndarray) -> np.ndarray:
        self._n += 1
        self._sum += z
        np.maximum(self._max, z, out=self._max)
        np.minimum(self._min, z, out=self._min)
        d, out = self.d, self._out
        out[:d] = z
        out[d : 2 * d] = self._sum / self._n
        out[2 * d : 3 * d] = self._max
        out[3 * d :] = self._min
        return out


def summaries(z: np.ndarray) -> np.ndarray:
    """(T, len(SUMMARY) · d): :class:`RunningSummary` at every sample of one blow, vectorised."""
    n = np.arange(1, len(z) + 1)[:, None]
    return np.hstack([z, np.cumsum(z, axis=0) / n, np.maximum.accumulate(z, axis=0), np.minimum.accumulate(z, axis=0)])


def fit_logistic(
    rows: np.ndarray,
    y: np.ndarray,
    weights: np.ndarray,
    n_classes: int,
    *,
    l2: float,
    max_iter: int,
    init: LogisticWeights | None = None,
    anchor: float = 0.0,
) -> tuple[LogisticWeights, float]:
    """Minimise Σ weights·CE + penalty; returns the weights and the weighted cross-entropy (without the penalty).

    The penalty is l2/2 · ||W||² from zero, or, with ``init``, anchor/2 · ||θ - θ_init||²
    over W and b (fine-tuning). The products are ``einsum`` loops rather than BLAS
    calls: a threaded BLAS on a loaded machine turned a (n, 4) x (n, f) product
    into the whole cost of a fit.
    """
    n, f = rows.shape
    w_norm = weights / weights.sum()
    onehot = np.zeros((n, n_classes))
    onehot[np.arange(n), y] = 1.0
    theta0 = np.zeros(n_classes * (f + 1)) if init is None else np.concatenate([init.w.ravel(), init.b])

    def unpack(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return theta[: n_classes * f].reshape(n_classes, f), theta[n_classes * f :]

    def objective(theta: np.ndarray) -> tuple[float, np.ndarray]:
        w, b = unpack(theta)
        logits = np.einsum("nf,cf->nc", rows, w) + b
        lse = _logsumexp(logits)
        ce = float(w_norm @ (lse - logits[np.arange(n), y]))
        p = np.exp(np.maximum(logits - lse[:, None], _LOG_P_FLOOR))
        g = (p - onehot) * w_norm[:, None]
        grad = np.concatenate([np.einsum("nc,nf->cf", g, rows).ravel(), g.sum(axis=0)])
        if init is None:
            penalty = 0.5 * l2 * float(np.sum(w * w))
            grad[: n_classes * f] += l2 * w.ravel()
        else:
            delta = theta - theta0
            penalty = 0.5 * anchor * float(delta @ delta)
            grad += anchor * delta
        return ce + penalty, grad

    result = minimize(objective, theta0, jac=True, method="L-BFGS-B", options={"maxiter": max_iter})
    w, b = unpack(result.x)
    logits = np.einsum("nf,cf->nc", rows, w) + b
    ce = float(w_norm @ (_logsumexp(logits) - logits[np.arange(n), y]))
    return LogisticWeights(w.copy(), b.copy()), ce


def _logsumexp(logits: np.ndarray) -> np.ndarray:
    """log Σ exp along the last axis, with terms below exp(floor) of the largest dropped (they would be subnormal)."""
    top = logits.max(axis=1)
    return top + np.log(np.exp(np.maximum(logits - top[:, None], _LOG_P_FLOOR)).sum(axis=1))
