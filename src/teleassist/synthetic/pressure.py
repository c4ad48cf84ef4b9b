"""Raw sip-and-puff pressure traces for a measured action φm, shaped like the 2020 study's device recordings.

A synthetic user's φm is a label; an adapter downstream expects the raw
samples a Breeze-class device sends (:class:`~teleassist.schemas.SipPuffSample`:
normalised pressure, sip positive, puff negative, and the side buttons). This
module turns one φm into one blow: a ramp up through the soft band, a hold,
a ramp down, and the "input stopped" sample (pressure 0, buttons all 0), so the
adapter's thresholding, deadband, end-of-blow and mode-switch lock are all
exercised. A hard blow passes through the soft band and the deadband on the
way up and down, as real ones do.

The device model comes from the study's recordings (``calibration/*/p_um_given_ui/_joy.csv.gz``
of subjects 002 and 003, and the pressure column of the 120 no-assistance trial
logs); ``tests/synthetic/test_pressure_realism.py`` re-measures them:

- **Levels.** 93 non-zero levels per side: 0.0016 (inside the zero band), then
  steps of 0.01085 up to 0.989, and full scale 1.0.
- **Timing.** The device polls every 2 ms (500 Hz) and sends a sample only
  when the level changes: 85 % of changes are one level; inside blows the
  median interval is 4 ms (the "~250 Hz bursts"), and a saturated hold at 1.0
  sends nothing for seconds.
- **Hard blows** (no-assistance trials, p10 / median / p90) cross the soft
  band (0.002 → 0.3) in 18 / 34 / 142 ms (20–54 ms median in calibration),
  last 0.23 / 0.39 / 0.81 s, peak at full scale 1.0 in half of the blows and
  at 0.58 or more in 90 %.
- **Soft blows** peak at 0.06 / 0.15 / 0.27 and last 0.09 / 0.55 / 4.5 s in
  the trials (the motion blows); in calibration they ramp at 0.3–0.7 units/s
  median and hold with a ±1–2 level wobble that sends 15–75 samples/s.
- **End of blow.** "Input stopped" follows the last sample above the zero band
  after 11 / 19 / 35 ms (hard) and 17 / 42 / 197 ms (soft); just before the
  pressure rises the side button closes with a zero-pressure sample.

The default shapes reproduce these within the recorded p10–p90 (synthetic hard
blows: 18 / 28 / 82 ms through the soft band, 0.25 / 0.40 / 0.60 s long, 48 %
at full scale; soft: peak 0.08 / 0.16 / 0.25, 0.21 / 0.55 / 0.86 s long).

Each blow draws its level, rates and durations uniformly from the ranges of a
:class:`BlowShape`, inside the study's bands so that the trace thresholds back
to the φm it was made for (domain notes §3, fixture README §2).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from teleassist.model.vocabulary import SIP_AND_PUFF, InterfaceSpec
from teleassist.schemas import SipPuffSample

SIP, PUFF = 1, -1
BLOWS: dict[str, tuple[int, str]] = {
    "Hard Puff": (PUFF, "hard"),
    "Hard Sip": (SIP, "hard"),
    "Soft Puff": (PUFF, "soft"),
    "Soft Sip": (SIP, "soft"),
}
"""Polarity (sip positive) and strength of each sip-and-puff interface action."""

Range = tuple[float, float]


def _check_range(name: str, r: Range, lo: float = 0.0) -> None:
    if not (np.isfinite(r[0]) and np.isfinite(r[1]) and lo <= r[0] <= r[1]):
        raise ValueError(f"{name} must be a range (low, high) with {lo} <= low <= high (got {r})")


@dataclass(frozen=True)
class BlowShape:
    """Ranges the parameters of one blow are drawn from (uniformly, per blow)."""

    level: Range
    """Held |pressure| when the blow does not saturate."""
    saturate: float
    """Probability that the blow saturates at full scale 1.0 instead."""
    rise_rate: Range
    """|pressure| per second on the way up."""
    fall_rate: Range
    """|pressure| per second on the way down."""
    hold_s: Range
    """Time at the held level, seconds."""

    def __post_init__(self) -> None:
        _check_range("level", self.level)
        if self.level[1] > 1.0 or not 0.0 <= self.saturate <= 1.0:
            raise ValueError("level must lie in [0, 1] and saturate in [0, 1]")
        for name in ("rise_rate", "fall_rate"):
            _check_range(name, getattr(self, name), lo=1e-3)
        _check_range("hold_s", self.hold_s)


# The study's bands on |p| (domain notes §3): zero < 0.002 <= soft <= 0.3 < deadband <= 0.5 < hard.
# Each shape's held level lies inside its band, so its trace thresholds back to its φm.
SOFT_BLOW = BlowShape(level=(0.05, 0.27), saturate=0.0, rise_rate=(0.3, 3.0), fall_rate=(0.3, 3.0), hold_s=(0.0, 0.6))
"""Soft sips and puffs: held inside the soft band with room for the wobble."""
HARD_BLOW = BlowShape(level=(0.6, 0.98), saturate=0.5, rise_rate=(2.0, 17.0), fall_rate=(3.0, 12.0), hold_s=(0.02, 0.3))
"""Hard sips and puffs: a fast ramp through the soft band (18–150 ms), at full scale half of the time."""


@dataclass(frozen=True)
class SipPuffDevice:
    """The device's quantisation and timing, and the blow shapes of the person using it."""

    poll_hz: float = 500.0
    """Internal poll rate; a sample is sent only when the level changes, Hz."""
    first_level: float = 0.0016
    """The smallest non-zero |pressure| the device reports (inside the zero band)."""
    level_step: float = 0.010852
    """Spacing of the levels above ``first_level``."""
    n_steps: int = 91
    """Levels above ``first_level`` before full scale: first_level + k·step for k = 0 … n_steps, then 1.0."""
    wobble: float = 0.1
    """Probability per poll that a held level moves by one level (±1 around the target); none at full scale."""
    stop_lag_s: Range = (0.006, 0.03)
    """Delay from the return to zero to the "input stopped" sample, seconds."""
    soft: BlowShape = SOFT_BLOW
    hard: BlowShape = HARD_BLOW
    levels: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if not (self.poll_hz > 0 and self.level_step > 0 and 0 < self.first_level < self.level_step and 0 <= self.wobble <= 1):
            raise ValueError("poll_hz, first_level and level_step must be > 0 (first_level below one step) and wobble in [0, 1]")
        _check_range("stop_lag_s", self.stop_lag_s)
        top = self.first_level + self.n_steps * self.level_step
        if top >= 1.0:
            raise ValueError(f"first_level + n_steps·level_step = {top} must stay below full scale 1.0")
        levels = np.concatenate([[0.0], self.first_level + self.level_step * np.arange(self.n_steps + 1), [1.0]])
        levels.setflags(write=False)
        object.__setattr__(self, "levels", levels)

    def quantise(self, magnitude: np.ndarray | float) -> np.ndarray:
        """Index of the nearest device level for each |pressure|."""
        mids = (self.levels[1:] + self.levels[:-1]) / 2
        return np.searchsorted(mids, np.clip(magnitude, 0.0, 1.0), side="left")


class PressureTrace(NamedTuple):
    """One blow as the device would send it."""

    t_s: np.ndarray
    """Sample times from the first sample, seconds."""
    pressure: np.ndarray
    """Normalised pressure in [-1, 1], sip positive."""
    buttons: np.ndarray
    """[puff side, sip side] per sample (int8, shape (n, 2)); all zero on the final "input stopped" sample."""

    def samples(self, interface: str = "sip_and_puff", *, t0_ns: int = 0, device: str = "") -> list[SipPuffSample]:
        """The trace as bus messages, stamped from ``t0_ns`` (header ``t_ns`` and ``origin_ns``)."""
        out = []
        for t, p, b in zip(self.t_s.tolist(), self.pressure.tolist(), self.buttons.tolist()):
            stamp = t0_ns + round(t * 1e9)
            out.append(SipPuffSample(interface=interface, device=device, pressure=p, buttons=b, t_ns=stamp, origin_ns=stamp))
        return out


def _uniform(rng: np.random.Generator, r: Range) -> float:
    return float(r[0] + (r[1] - r[0]) * rng.random())


def blow_trace(
    phi: str | int,
    rng: np.random.Generator,
    *,
    device: SipPuffDevice | None = None,
    hold_s: float | None = None,
    interface: InterfaceSpec = SIP_AND_PUFF,
    level_factor: float = 1.0,
    flip: bool = False,
) -> PressureTrace:
    """The raw samples of one blow that an adapter should read as ``phi``; ``hold_s`` overrides the drawn hold time.

    An impaired person's blow (:class:`~teleassist.plugins.sip_and_puff.generative.SipPuffPerson`) scales the
    drawn level by ``level_factor`` (clipped to full scale) and, with ``flip``, blows on the other side.
    """
    device = device or SipPuffDevice()
    label = interface.actions[phi] if isinstance(phi, int) else interface.actions[interface.index(phi)]
    if label not in BLOWS:
        raise ValueError(f"{label!r} is not a sip-and-puff action ({', '.join(BLOWS)})")
    sign, strength = BLOWS[label]
    sign = -sign if flip else sign
    shape = device.soft if strength == "soft" else device.hard
    level = 1.0 if rng.random() < shape.saturate else _uniform(rng, shape.level)
    if not (level_factor > 0 and np.isfinite(level_factor)):
        raise ValueError(f"level_factor must be a finite number > 0 (got {level_factor})")
    level = min(1.0, max(device.first_level, level * level_factor))
    rise, fall = _uniform(rng, shape.rise_rate), _uniform(rng, shape.fall_rate)
    hold = _uniform(rng, shape.hold_s) if hold_s is None else float(hold_s)
    if not hold >= 0:
        raise ValueError(f"hold_s must be >= 0 (got {hold_s})")
    lag = _uniform(rng, device.stop_lag_s)

    dt = 1.0 / device.poll_hz
    t_rise, t_fall = level / rise, level / fall
    n_polls = int(np.ceil((t_rise + hold + t_fall) / dt)) + 1
    t = np.arange(1, n_polls + 1) * dt  # poll 0 is the button closing at zero pressure
    magnitude = np.where(t < t_rise, rise * t, np.where(t < t_rise + hold, level, level - fall * (t - t_rise - hold)))
    index = device.quantise(magnitude)
    top = len(device.levels) - 1
    target = int(device.quantise(level))
    holding = (t >= t_rise) & (t < t_rise + hold)
    if target < top and device.wobble > 0 and holding.any():
        offsets = np.zeros(int(holding.sum()), dtype=np.int64)
        moves = rng.random(offsets.size) < device.wobble
        steps = rng.choice((-1, 1), size=offsets.size)
        for i in range(offsets.size):  # a bounded walk: ±1 level around the target
            prev = offsets[i - 1] if i else 0
            offsets[i] = np.clip(prev + steps[i], -1, 1) if moves[i] else prev
        index[holding] = np.clip(target + offsets, 1, top)
    index[-1] = 0
    keep = np.flatnonzero(np.diff(np.concatenate([[0], index])) != 0)  # the device sends on change only
    times = np.concatenate([[0.0], t[keep], [t[keep[-1]] + lag]])
    pressure = np.concatenate([[0.0], sign * device.levels[index[keep]], [0.0]])
    side = np.array([1, 0] if sign == PUFF else [0, 1], dtype=np.int8)
    buttons = np.repeat(side[None, :], times.size, axis=0)
    buttons[-1] = 0
    return PressureTrace(times, pressure, buttons)
