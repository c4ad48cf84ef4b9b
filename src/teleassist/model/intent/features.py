"""Per-sample features of raw interface samples, one small extractor per interface, behind one registry.

An extractor turns each raw sample of a blow, in order, into a fixed-length
vector; it is causal (it sees the samples so far and nothing else) and
keeps only what it needs of the past (the previous sample's time and the
blow's start). Every extractor adds the same two timing features: ``dt_s``,
the time since the previous sample of the blow (0 at its first, capped at
:data:`DT_CAP_S`: the device is event-driven, so a long silence says only
"held steady"), and ``t_s``, the time since the blow started.

The extractor's ``options`` are stored in the trained model, so the live
tracker computes exactly the features the model was trained on (for
sip-and-puff, the band thresholds).

The standardisation (mean and standard deviation per feature, fitted on the
training samples) lives in :class:`Standardiser`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import msgspec
import numpy as np

from teleassist.plugins import HeadArraySample, JoystickSample, RawSample, SipPuffSample, sample_time

DT_CAP_S = 0.5
"""dt_s above this reads as this: beyond it a silence only means the input was held steady."""


class FeatureExtractor(Protocol):
    """Raw samples of one blow in, one feature vector per sample out."""

    names: tuple[str, ...]
    options: dict[str, Any]

    def reset(self) -> None:
        """Forget the blow: the next sample is the first of a new one."""

    def step(self, sample: RawSample) -> np.ndarray:
        """The features of ``sample`` given the samples of the blow so far."""


class _Clock:
    """dt since the previous sample and time since the blow's first, in seconds."""

    __slots__ = ("_prev", "_start")

    def __init__(self) -> None:
        self._start = self._prev = 0

    def reset(self) -> None:
        self._start = self._prev = 0

    def step(self, sample: RawSample) -> tuple[float, float]:
        t = sample_time(sample)
        if not self._start:
            self._start = self._prev = t
        dt = min(max(t - self._prev, 0) * 1e-9, DT_CAP_S)
        self._prev = t
        return dt, max(t - self._start, 0) * 1e-9


class SipPuffFeatures:
    """Pressure, |pressure|, the release flag, the discretiser's band of the sample (one-hot), dt and time in the blow."""

    def __init__(self, options: Mapping[str, Any] | None = None) -> None:
        from teleassist.plugins.sip_and_puff import SipPuffConfig, band

        self.options = dict(options or {})
        self._config = msgspec.convert(self.options, SipPuffConfig)
        self._sip, self._puff, _ = self._config.normalised()
        self._band = band
        self.bands = (
            "Zero Band",
            "Soft Sip",
            "Soft-Hard Sip Deadband",
            "Hard Sip",
            "Soft Puff",
            "Soft-Hard Puff Deadband",
            "Hard Puff",
        )
        self._index = {b: i for i, b in enumerate(self.bands)}
        self.names = ("pressure", "abs_pressure", "released", *(f"band:{b}" for b in self.bands), "dt_s", "t_s")
        self._clock = _Clock()

    def reset(self) -> None:
        self._clock.reset()

    def step(self, sample: RawSample) -> np.ndarray:
        x = np.zeros(len(self.names))
        dt, t = self._clock.step(sample)
        x[-2], x[-1] = dt, t
        if isinstance(sample, SipPuffSample):
            v = sample.pressure
            x[0], x[1] = v, abs(v)
            x[2] = float(bool(sample.buttons) and not any(sample.buttons))
            x[3 + self._index[self._band(v, self._sip, self._puff)]] = 1.0
        return x


class JoystickFeatures:
    """Each axis, the deflection radius, each button, dt and time in the press (``axes``/``buttons``: how many are read)."""

    def __init__(self, options: Mapping[str, Any] | None = None) -> None:
        self.options = {"axes": 2, "buttons": 2, **(options or {})}
        self._axes, self._buttons = int(self.options["axes"]), int(self.options["buttons"])
        self.names = (
            *(f"axis{i}" for i in range(self._axes)),
            "radius",
            *(f"button{i}" for i in range(self._buttons)),
            "dt_s",
            "t_s",
        )
        self._clock = _Clock()

    def reset(self) -> None:
        self._clock.reset()

    def step(self, sample: RawSample) -> np.ndarray:
        x = np.zeros(len(self.names))
        x[-2], x[-1] = self._clock.step(sample)
        if isinstance(sample, JoystickSample):
            axes = [*sample.axes, *([0.0] * self._axes)][: self._axes]
            x[: self._axes] = axes
            x[self._axes] = float(np.hypot(*axes[:2])) if self._axes >= 2 else abs(axes[0]) if axes else 0.0
            buttons = [*sample.buttons, *([0] * self._buttons)][: self._buttons]
            x[self._axes + 1 : self._axes + 1 + self._buttons] = buttons
        return x


class HeadArrayFeatures:
    """The three pad proximities, the user switch, the signal flag, dt and time in the press."""

    def __init__(self, options: Mapping[str, Any] | None = None) -> None:
        self.options = dict(options or {})
        self.names = ("pad_back", "pad_left", "pad_right", "switch", "signal_ok", "dt_s", "t_s")
        self._clock = _Clock()

    def reset(self) -> None:
        self._clock.reset()

    def step(self, sample: RawSample) -> np.ndarray:
        x = np.zeros(len(self.names))
        x[-2], x[-1] = self._clock.step(sample)
        if isinstance(sample, HeadArraySample):
            x[:3] = sample.pads
            x[3], x[4] = float(sample.switch), float(sample.signal_ok)
        return x


EXTRACTORS: dict[str, Callable[[Mapping[str, Any] | None], FeatureExtractor]] = {
    "sip_and_puff": SipPuffFeatures,
    "joystick": JoystickFeatures,
    "head_array": HeadArrayFeatures,
}
"""Interface type -> its feature extractor (a new interface adds one entry)."""


def extractor(interface: str, options: Mapping[str, Any] | None = None) -> FeatureExtractor:
    """A fresh extractor for ``interface``; ValueError names the interfaces that have one."""
    try:
        factory = EXTRACTORS[interface]
    except KeyError:
        raise ValueError(f"no intent features for interface {interface!r}; known: {', '.join(sorted(EXTRACTORS))}") from None
    return factory(options)


def blow_features(ex: FeatureExtractor, samples: Sequence[RawSample]) -> np.ndarray:
    """(len(samples), len(ex.names)): the features of one blow's samples, in order, from a reset extractor."""
    ex.reset()
    out = np.empty((len(samples), len(ex.names)))
    for i, s in enumerate(samples):
        out[i] = ex.step(s)
    return out


@dataclass(frozen=True)
class Standardiser:
    """(x - mean) / std per feature; a feature constant in the training data keeps std 1."""

    mean: np.ndarray
    std: np.ndarray

    @classmethod
    def fit(cls, rows: np.ndarray) -> Standardiser:
        mean = rows.mean(axis=0)
        std = rows.std(axis=0)
        std = np.where(std > 1e-9, std, 1.0)
        return cls(mean, std)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        return (x - self.mean) / self.std
