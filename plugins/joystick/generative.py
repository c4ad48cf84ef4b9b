"""A person at a joystick: the raw deflections of one attempt at an intended direction or button.

A motion attempt is a 2-D deflection toward the intended direction: a ramp
up that overshoots the person's target, a hold with tremor while the
direction drifts toward a neighbouring one, and a release back to the
centre (a slight spring-back past it included). A button attempt is one
press, sometimes of the other button, sometimes with the stick bumped on the
way to it. The impairment η in [0, 1] scales every error:

- initial direction error ~ N(0, (60° η)²) (past 45° the neighbour dominates);
- drift toward a neighbour (either side), up to 60° η, time constant 0.5-1.5 s;
- overshoot of the target magnitude by up to 60 % η (plus 5 % for anyone);
- tremor of 0.25 η on each axis at 4-8 Hz;
- spring-back past the centre on release by up to 0.12 η of the deflection;
- the other button with probability 0.3 η, a stick bump before a press with 0.5 η.

At η = 0 every attempt is read back as the intended action. The samples
come at 100 Hz, as a polled USB joystick sends them, and end centred with
no button held.
"""

from __future__ import annotations

import math

import numpy as np

from teleassist.plugins.joystick.config import JoystickConfig
from teleassist.schemas import JoystickSample

RATE_HZ = 100.0
DIRECTIONS = {"Right": 0.0, "Forward": 90.0, "Left": 180.0, "Back": 270.0}
"""Each motion action's stick angle, degrees counter-clockwise from +x (x right, y forward)."""
BUTTONS = ("Button 1", "Button 2")
_NS = 1_000_000_000


class JoystickPerson:
    """One person's attempts at a joystick, at impairment ``impairment``."""

    def __init__(self, config: JoystickConfig, *, instance: str, impairment: float) -> None:
        self.config, self.instance, self.eta = config, instance, impairment

    def attempt(self, intended: str, *, t0_ns: int, hold_s: float | None, rng: np.random.Generator) -> list[JoystickSample]:
        if intended in BUTTONS:
            return self._press(BUTTONS.index(intended), t0_ns, hold_s, rng)
        if intended not in DIRECTIONS:
            raise ValueError(f"joystick: no action {intended!r}; expected one of {', '.join([*DIRECTIONS, *BUTTONS])}")
        return self._deflect(DIRECTIONS[intended], t0_ns, hold_s, rng)

    def _sample(self, t_ns: int, x: float, y: float, buttons: tuple[int, int] = (0, 0)) -> JoystickSample:
        cx, cy = self.config.centre
        return JoystickSample(
            interface=self.instance,
            device="synthetic",
            axes=[min(1.0, max(-1.0, cx + x)), min(1.0, max(-1.0, cy + y))],
            buttons=list(buttons),
            t_ns=t_ns,
            origin_ns=t_ns,
        )

    def _deflect(self, angle_deg: float, t0: int, hold_s: float | None, rng: np.random.Generator) -> list[JoystickSample]:
        eta = self.eta
        target = float(rng.uniform(0.45, 0.9))
        error = math.radians(float(rng.normal(0.0, 60.0 * eta))) if eta else 0.0
        drift_max = math.radians(float(rng.uniform(0.0, 60.0 * eta))) * (1.0 if rng.random() < 0.5 else -1.0)
        drift_tau = float(rng.uniform(0.5, 1.5))
        overshoot = 1.0 + float(rng.uniform(0.0, 0.05 + 0.6 * eta))
        rise_s, settle_s, fall_s = float(rng.uniform(0.04, 0.12)), float(rng.uniform(0.08, 0.15)), float(rng.uniform(0.02, 0.06))
        hold = float(rng.uniform(0.15, 0.4)) if hold_s is None else max(0.0, hold_s)
        tremor, tremor_hz = 0.25 * eta, float(rng.uniform(4.0, 8.0))
        phase = rng.uniform(0.0, 2.0 * math.pi, size=2)
        spring = float(rng.uniform(0.0, 0.12 * eta))
        base = math.radians(angle_deg) + error

        out = [self._sample(t0, 0.0, 0.0)]
        dt = 1.0 / RATE_HZ
        t, end_hold = dt, rise_s + hold
        while t < end_hold + fall_s:
            if t < rise_s:
                r = overshoot * target * t / rise_s
            elif t < rise_s + settle_s:
                r = target * (overshoot + (1.0 - overshoot) * (t - rise_s) / settle_s)
            elif t < end_hold:
                r = target
            else:
                r = target * (1.0 - (t - end_hold) / fall_s)
            theta = base + drift_max * (1.0 - math.exp(-max(0.0, t - rise_s) / drift_tau))
            wobble = tremor * min(1.0, t / rise_s) if t < end_hold else 0.0
            x = r * math.cos(theta) + wobble * math.sin(2 * math.pi * tremor_hz * t + phase[0])
            y = r * math.sin(theta) + wobble * math.sin(2 * math.pi * tremor_hz * t + phase[1])
            out.append(self._sample(t0 + round(t * _NS), x, y))
            t += dt
        if spring > 0.0:  # the stick springs back past the centre before it settles
            out.append(self._sample(t0 + round(t * _NS), -spring * target * math.cos(base), -spring * target * math.sin(base)))
            t += dt
        out.append(self._sample(t0 + round(t * _NS), 0.0, 0.0))
        return out

    def _press(self, button: int, t0: int, hold_s: float | None, rng: np.random.Generator) -> list[JoystickSample]:
        eta = self.eta
        if rng.random() < 0.3 * eta:
            button = 1 - button  # the neighbouring button
        bump = rng.random() < 0.5 * eta
        bump_angle = float(rng.uniform(0.0, 2.0 * math.pi))
        bump_r = float(rng.uniform(0.03, 0.25))
        lead_s = float(rng.uniform(0.03, 0.08)) if bump else 0.0
        hold = float(rng.uniform(0.08, 0.25)) if hold_s is None else max(0.02, min(hold_s, 0.5))
        dt = 1.0 / RATE_HZ
        out = [self._sample(t0, 0.0, 0.0)]
        t = dt
        while t < lead_s + hold:
            pressed = t >= lead_s
            r = bump_r if bump and t < lead_s + 0.1 else 0.0
            buttons = (int(pressed and button == 0), int(pressed and button == 1))
            out.append(self._sample(t0 + round(t * _NS), r * math.cos(bump_angle), r * math.sin(bump_angle), buttons))
            t += dt
        out.append(self._sample(t0 + round(t * _NS), 0.0, 0.0))
        return out
