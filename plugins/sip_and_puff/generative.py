"""A person at a sip-and-puff: the pressure trace of one attempt at an intended blow.

The blow itself is the pressure synthesis shaped on the 2020 study's device
recordings (:func:`teleassist.synthetic.pressure.blow_trace`: ramp through the
soft band, hold with a wobble, release event), with its levels fitted into
the configured bands. The impairment η in [0, 1] is the person's pressure
control:

- the held level is the intended one times exp(1.4 η z), z ~ N(0, 1), so a soft
  blow overshoots into hard and a hard one falls short into soft (one that stops in
  the soft-hard deadband is read as soft on its way up, as the device reads it);
- the wrong side (a sip for a puff) with probability 0.2 η²;
- the held level wobbles by one device level per 2 ms poll with probability 0.1 + 0.4 η (tremor).

At η = 0 every blow is read back as the intended action.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from teleassist.model.vocabulary import InterfaceSpec
from teleassist.plugins.sip_and_puff.config import SipPuffConfig
from teleassist.schemas import SipPuffSample
from teleassist.synthetic.pressure import HARD_BLOW, SOFT_BLOW, SipPuffDevice, blow_trace

STUDY_SOFT, STUDY_HARD = 0.3, 0.5
"""The study's soft and hard thresholds, on which the device's blow shapes were measured."""


def device_for(config: SipPuffConfig, *, wobble: float = 0.1) -> SipPuffDevice:
    """The study's device with its blow levels moved into ``config``'s bands (the study's bands leave them as measured)."""
    sip, puff, _ = config.normalised()
    soft, hard = min(sip.soft, puff.soft), max(sip.hard, puff.hard)
    lo, hi = SOFT_BLOW.level
    soft_shape = dataclasses.replace(SOFT_BLOW, level=(lo * soft / STUDY_SOFT, hi * soft / STUDY_SOFT))
    lo, hi = HARD_BLOW.level
    hard_lo = min(0.97, lo * hard / STUDY_HARD)
    hard_shape = dataclasses.replace(HARD_BLOW, level=(hard_lo, max(hard_lo, hi)))
    return SipPuffDevice(soft=soft_shape, hard=hard_shape, wobble=wobble)


class SipPuffPerson:
    """One person's blows, at impairment ``impairment``."""

    def __init__(self, config: SipPuffConfig, spec: InterfaceSpec, *, instance: str, impairment: float) -> None:
        self.spec, self.instance, self.eta = spec, instance, impairment
        self.device = device_for(config, wobble=min(1.0, 0.1 + 0.4 * impairment))

    def attempt(self, intended: str, *, t0_ns: int, hold_s: float | None, rng: np.random.Generator) -> list[SipPuffSample]:
        eta = self.eta
        factor = math.exp(1.4 * eta * float(rng.standard_normal())) if eta else 1.0
        flip = bool(eta) and rng.random() < 0.2 * eta * eta
        trace = blow_trace(intended, rng, device=self.device, hold_s=hold_s, interface=self.spec, level_factor=factor, flip=flip)
        return trace.samples(self.instance, t0_ns=t0_ns, device="synthetic")
