"""An interface's own input distortion p(φm | φi): its generative model through its real discretiser, by Monte Carlo.

Each interface plugin owns a generative model of a person's raw signal
(:class:`~teleassist.plugins.GenerativeModel`, the contract's ``generative``
hook), built at an impairment η in [0, 1]. For every φi of Φ, a seeded run of
``attempts`` attempts at φi goes, sample by sample and with the clock ticks a
live adapter delivers, through a fresh discretiser of the interface, exactly as
a calibration's phase 2 would; each attempt's measured action is
:func:`~teleassist.plugins.attempt_action` of what the discretiser made of it. The counts are the
interface's p(φm | φi) at that impairment: the distortion the simulation study
(``Grid.distortion = "interface"``) and the synthetic participant's stored model
use.

The measured action of an attempt is the command of its strongest measured
sample (the magnitude the discretiser reports: |pressure|, deflection, pad
proximity), ties going to the command held longest and then to the first:
one attempt is one step of the discrete task, and the transient commands of
its way up (a hard blow passes the soft band, a toggle tap precedes a
reverse push) are not what it did. An attempt that measured no command at
all is counted apart (``silent``) and left out of the rows: the person tries
again, and the discrete task has no step for it.
"""

from __future__ import annotations

from dataclasses import dataclass

import msgspec
import numpy as np

from teleassist.errors import ConfigError
from teleassist.plugins import LoadedInterface, attempt_action, fire_due, step_after_due

DEFAULT_ATTEMPTS = 400
"""Attempts per interface action: the standard error of an entry is at most 0.025."""
DEFAULT_SMOOTHING = 0.01
"""Added to every entry of a normalised row, as the calibration fit does by default."""
PAUSE_S = (0.3, 0.8)
"""Rest between two attempts, seconds (long enough for every built-in interface's timers)."""
INSTANCE = "monte-carlo"
_NS = 1_000_000_000


@dataclass(frozen=True)
class Distortion:
    """Attempts at each φi of an interface and what they measured, at one impairment."""

    interface: str
    actions: tuple[str, ...]
    impairment: float
    counts: np.ndarray
    """(I, I): attempts at φi (row) measured as φm (column)."""
    silent: np.ndarray
    """(I,): attempts at φi that measured no command."""

    def matrix(self, smoothing: float = DEFAULT_SMOOTHING) -> np.ndarray:
        """p(φm | φi) as (I, I): each row normalised, then ``smoothing`` added to every entry and normalised again."""
        rows = self.counts.sum(axis=1, keepdims=True)
        if (rows == 0).any():
            empty = [self.actions[i] for i in np.flatnonzero(rows[:, 0] == 0)]
            raise ConfigError(
                f"interface {self.interface!r}: no attempt at {', '.join(empty)} measured any command at impairment {self.impairment:g}"
            )
        p = self.counts / rows + smoothing
        return p / p.sum(axis=1, keepdims=True)


def measure_attempts(
    plugin: LoadedInterface,
    intended: str,
    *,
    config: msgspec.Struct | None = None,
    impairment: float,
    attempts: int,
    rng: np.random.Generator,
) -> list[str]:
    """The measured action of each of ``attempts`` attempts at ``intended`` in a row, through one fresh discretiser."""
    person = plugin.generative(config=config, instance=INSTANCE, impairment=impairment)
    if person is None:
        raise ConfigError(
            f"interface {plugin.name!r} has no generative model (the contract's generative hook), so its p(φm|φi) cannot be derived"
        )
    disc = plugin.discretiser(config=config, instance=INSTANCE)
    out: list[str] = []
    t = _NS
    for _ in range(attempts):
        samples = person.attempt(intended, t0_ns=t, hold_s=None, rng=rng)
        actions = [a for s in samples for a in step_after_due(disc, s)]
        end = max((s.origin_ns for s in samples), default=t)
        t = end + round(float(rng.uniform(*PAUSE_S)) * _NS)
        actions += fire_due(disc, t - 1)  # the timers of the pause belong to this attempt
        out.append(attempt_action(actions))
    return out


def interface_distortion(
    plugin: LoadedInterface,
    *,
    config: msgspec.Struct | None = None,
    impairment: float,
    attempts: int = DEFAULT_ATTEMPTS,
    seed: int | np.random.SeedSequence = 0,
) -> Distortion:
    """The interface's p(φm | φi) at ``impairment`` as counts of ``attempts`` seeded attempts per φi (see the module docstring)."""
    if attempts < 1:
        raise ConfigError(f"attempts must be >= 1 (got {attempts})")
    actions = plugin.spec.actions
    index = {a: j for j, a in enumerate(actions)}
    counts = np.zeros((len(actions), len(actions)), dtype=np.int64)
    silent = np.zeros(len(actions), dtype=np.int64)
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    for i, phi in enumerate(actions):
        child = np.random.SeedSequence(root.entropy, spawn_key=(*root.spawn_key, i))  # not spawn(): a seed sequence given twice repeats
        for measured in measure_attempts(
            plugin, phi, config=config, impairment=impairment, attempts=attempts, rng=np.random.default_rng(child)
        ):
            if measured:
                counts[i, index[measured]] += 1
            else:
                silent[i] += 1
    return Distortion(plugin.name, actions, float(impairment), counts, silent)
