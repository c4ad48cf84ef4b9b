"""Distortion drift of a synthetic user: p(φm | φi) moving over the steps of an episode, the truth adaptation should follow.

A drift moves each user's distortion D0 linearly to an end point D1 over
``steps`` steps and stays there: the truth at step t is
(1 - s) · D0 + s · D1 with s = min(1, t / steps). Drawing φm from that
mixture is an inverse-CDF lookup on the mixed CDFs with the same uniform
as without drift (:meth:`~teleassist.synthetic.user.UserSampler.draw`), so
a drifting run keeps the episode's random stream.

Kinds (``--drift SPEC``):

- ``eta:+D@T``: the noise η of p(φm | φi) grows by D over T steps. Every
  row moves towards the uniform distribution by the weight c = D / (1 - η)
  that makes η grow by exactly D under the ``paper`` noise definition
  ((1 - η)·one-hot + η/|Φ|); under ``argallab-2020`` the rows move towards
  uniform by the same weight.
- ``shift:A@T``: the soft/hard threshold shifts (fatigue, spasticity): a
  fraction A of each soft row's mass moves to the hard action of the same
  channel (Soft Puff → Hard Puff, Soft Sip → Hard Sip) over T steps.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Literal

import numpy as np

from teleassist.errors import ConfigError
from teleassist.model.vocabulary import InterfaceSpec

DriftKind = Literal["eta", "shift"]
_SPEC = re.compile(r"^(?P<kind>eta|shift):(?P<amount>\+?[0-9.]+)@(?P<steps>[0-9]+)$")


@dataclass(frozen=True)
class Drift:
    """How the true distortion moves: ``kind`` by ``amount`` over ``steps`` episode steps."""

    kind: DriftKind
    amount: float
    steps: int

    @classmethod
    def parse(cls, spec: str) -> Drift:
        """``eta:+0.3@100`` or ``shift:0.4@100``; a ConfigError says what is wrong."""
        m = _SPEC.match(spec.strip())
        if not m:
            raise ConfigError(f"drift {spec!r} is not eta:+D@T or shift:A@T (D, A in [0, 1], T steps >= 1), e.g. eta:+0.3@100")
        amount, steps = float(m["amount"]), int(m["steps"])
        if not 0.0 <= amount <= 1.0 or steps < 1:
            raise ConfigError(f"drift {spec!r}: the amount must be in [0, 1] and the steps >= 1")
        return cls(m["kind"], amount, steps)  # type: ignore[arg-type]

    @property
    def spec(self) -> str:
        return f"{self.kind}:{'+' if self.kind == 'eta' else ''}{self.amount:g}@{self.steps}"

    def weight(self, step: int) -> float:
        """s(t) = min(1, t / steps): how far the truth has moved at step t (0 = D0)."""
        return min(1.0, step / self.steps)

    def end(self, start: np.ndarray, interface: InterfaceSpec, eta: float) -> np.ndarray:
        """D1 of distortions ``start`` (..., I, J) whose noise level is ``eta``."""
        start = np.asarray(start, dtype=np.float64)
        J = start.shape[-1]
        if self.kind == "eta":
            c = 1.0 if eta >= 1.0 else min(1.0, self.amount / (1.0 - eta))
            return (1.0 - c) * start + c / J
        end = start.copy()
        for i, label in enumerate(interface.actions):
            if label.startswith("Soft "):
                hard = interface.index("Hard " + label.removeprefix("Soft "))
                end[..., i, :] *= 1.0 - self.amount
                end[..., i, hard] += self.amount
        return end

    def truth(self, start: np.ndarray, end: np.ndarray, step: np.ndarray | int) -> np.ndarray:
        """The true distortion at ``step`` (per leading lane when an array)."""
        s = np.minimum(1.0, np.asarray(step, dtype=np.float64) / self.steps)
        s = s.reshape(s.shape + (1,) * (np.ndim(start) - np.ndim(s))) if np.ndim(s) else s
        return (1.0 - s) * start + s * end
