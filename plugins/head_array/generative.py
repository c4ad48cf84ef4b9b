"""A person at a head array: the pad contacts of one attempt at an intended action.

An attempt leans the head onto the intended pad (the back pad for Forward and
Reverse, a side pad for Left and Right) or presses the user switch. Reverse
follows the configured reverse method as a person who knows the head array
does: with ``auto_toggle`` a short tap of the back pad, then the push within
the toggle window; a Forward push waits the window out. The person plans with
a private copy of the discretiser fed with their own samples
(:meth:`~teleassist.plugins.head_array.discretiser.HeadArrayDiscretiser.back_direction`),
so the plan always agrees with how the pads are read.

The impairment η in [0, 1] scales every error:

- the head lands on a neighbouring pad instead (back ↔ left or right) with probability 0.3 η;
- a neighbouring pad is brushed as the head arrives or leaves with probability 0.7 η, to a
  proximity of 0.2 to 0.5 + 0.6 η for 40-120 ms (past contact it is an event of its own);
- the release is late by up to 0.4 η s;
- the toggle window is missed (the second push comes too late) with probability 0.4 η,
  and a Forward push does not wait for the window with probability 0.3 η;
- a press of the user switch is too light to close it with probability 0.2 η.

At η = 0 every attempt is read back as the intended action. Proximity sensors
(``pads = "proportional"``) report the proximity; switch pads report contact
(1 above half proximity, else 0). Samples come at 50 Hz and end with every pad
and the switch released.
"""

from __future__ import annotations

import numpy as np

from teleassist.plugins.head_array.config import HeadArrayConfig
from teleassist.plugins.head_array.discretiser import HeadArrayDiscretiser
from teleassist.schemas import HeadArraySample

RATE_HZ = 50.0
PAD_OF = {"Forward": 0, "Reverse": 0, "Left": 1, "Right": 2}
"""The pad each action leans on: 0 back, 1 left, 2 right."""
NEIGHBOURS = {0: (1, 2), 1: (0,), 2: (0,)}
CONTACT = 0.5
"""Switch pads close above this proximity."""
_NS = 1_000_000_000
_MAX_WAIT_S = 6.0


class HeadArrayPerson:
    """One person's attempts at a head array, at impairment ``impairment``."""

    def __init__(self, config: HeadArrayConfig, *, instance: str, impairment: float) -> None:
        self.config, self.instance, self.eta = config, instance, impairment
        self.dt_ns = round(_NS / RATE_HZ)
        self.known = HeadArrayDiscretiser(config, instance=instance)
        """The person's expectation of the device: fed with every sample they produce."""

    def attempt(self, intended: str, *, t0_ns: int, hold_s: float | None, rng: np.random.Generator) -> list[HeadArraySample]:
        if intended == "Switch":
            out = self._switch(t0_ns, hold_s, rng)
        elif intended in PAD_OF:
            out = self._lean(intended, t0_ns, hold_s, rng)
        else:
            raise ValueError(f"head_array: no action {intended!r}; expected one of {', '.join([*PAD_OF, 'Switch'])}")
        for sample in out:
            self.known.step(sample)
        return out

    # --- one attempt ------------------------------------------------------------------

    def _lean(self, intended: str, t0: int, hold_s: float | None, rng: np.random.Generator) -> list[HeadArraySample]:
        eta = self.eta
        pad = PAD_OF[intended]
        if rng.random() < 0.3 * eta:
            pad = int(rng.choice(NEIGHBOURS[pad]))  # the head lands on the neighbouring pad
        hold = float(rng.uniform(0.15, 0.35)) if hold_s is None else max(0.0, hold_s)
        trace: list[tuple[float, list[float]]] = [(0.0, [0.0, 0.0, 0.0])]
        start = 0.0
        if pad == 0 and intended in ("Forward", "Reverse"):
            start = self._plan_back(intended, t0, trace, rng)
        trace += self._contact(pad, start, hold + float(rng.uniform(0.0, 0.4 * eta)), rng)
        return self._samples(t0, trace)

    def _plan_back(self, intended: str, t0: int, trace: list[tuple[float, list[float]]], rng: np.random.Generator) -> float:
        """When the back-pad push starts (s after t0), with a toggle tap added to ``trace`` when Reverse needs one."""
        eta = self.eta
        if self.known.back_direction(t0) == intended or (intended == "Forward" and rng.random() < 0.3 * eta):
            return 0.0
        if intended == "Forward":  # wait until a push drives forward again
            wait = 0.0
            while wait < _MAX_WAIT_S and self.known.back_direction(t0 + round(wait * _NS)) != "Forward":
                wait += 0.05
            return wait + float(rng.uniform(0.05, 0.25))
        tap = self._contact(0, 0.0, float(rng.uniform(0.02, 0.06)), rng, fast=True)
        trace += tap
        window = self.config.toggle_s if self.config.reverse == "auto_toggle" else self.config.double_click_s
        gap = float(rng.uniform(0.08, 0.15))
        if rng.random() < 0.4 * eta:
            gap = window + float(rng.uniform(0.05, 0.5))  # too late: the push drives forward
        return tap[-1][0] + gap

    def _contact(
        self, pad: int, start: float, hold: float, rng: np.random.Generator, *, fast: bool = False
    ) -> list[tuple[float, list[float]]]:
        """One lean onto ``pad`` from ``start`` (s): rise, hold, fall, with a neighbouring pad brushed on the way in or out."""
        eta, dt = self.eta, 1.0 / RATE_HZ
        level = float(rng.uniform(0.85, 1.0))
        rise = dt if fast else float(rng.uniform(0.04, 0.12))
        fall = dt if fast else float(rng.uniform(0.04, 0.1))
        brush = None
        if not fast and rng.random() < 0.7 * eta:
            other = int(rng.choice(NEIGHBOURS[pad]))
            peak = float(rng.uniform(0.2, 0.5 + 0.6 * eta))
            length = float(rng.uniform(0.04, 0.12))
            at_start = rng.random() < 0.5
            brush = (other, peak, length, at_start)
        offset = brush[2] * 0.6 if brush is not None and brush[3] else 0.0
        main_end = start + offset + rise + hold + fall
        out = []
        t = start + dt
        end = main_end + (brush[2] if brush is not None and not brush[3] else 0.0) + dt
        while t < end:
            pads = [0.0, 0.0, 0.0]
            u = t - start - offset
            if 0.0 <= u < rise:
                pads[pad] = level * (u + dt) / (rise + dt)
            elif rise <= u < rise + hold:
                pads[pad] = level
            elif rise + hold <= u < rise + hold + fall:
                pads[pad] = level * (1.0 - (u - rise - hold) / fall)
            if brush is not None:
                other, peak, length, at_start = brush
                b0 = start if at_start else main_end - fall
                if b0 <= t < b0 + length:
                    pads[other] = max(pads[other], peak)
            out.append((t, pads))
            t += dt
        out.append((t, [0.0, 0.0, 0.0]))
        return out

    def _switch(self, t0: int, hold_s: float | None, rng: np.random.Generator) -> list[HeadArraySample]:
        hold = float(rng.uniform(0.1, 0.25)) if hold_s is None else max(0.04, min(hold_s, 0.5))
        closes = rng.random() >= 0.2 * self.eta
        out = [self._sample(t0, [0.0, 0.0, 0.0])]
        t = self.dt_ns
        while t < round(hold * _NS):
            out.append(self._sample(t0 + t, [0.0, 0.0, 0.0], switch=closes))
            t += self.dt_ns
        out.append(self._sample(t0 + t, [0.0, 0.0, 0.0]))
        return out

    # --- samples ----------------------------------------------------------------------

    def _samples(self, t0: int, trace: list[tuple[float, list[float]]]) -> list[HeadArraySample]:
        out: list[HeadArraySample] = []
        for t, pads in sorted(trace, key=lambda item: item[0]):
            stamp = t0 + round(t * _NS)
            if out and stamp <= out[-1].origin_ns:
                stamp = out[-1].origin_ns + 1
            out.append(self._sample(stamp, pads))
        return out

    def _sample(self, t_ns: int, pads: list[float], *, switch: bool = False) -> HeadArraySample:
        switch_pads = self.config.pads == "switch"
        pads = [(1.0 if p > CONTACT else 0.0) if switch_pads else min(1.0, max(0.0, p)) for p in pads]
        return HeadArraySample(
            interface=self.instance, device="synthetic", pads=pads, switch=switch, signal_ok=True, t_ns=t_ns, origin_ns=t_ns
        )
