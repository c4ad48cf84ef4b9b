"""Online adaptation of p(φm | φi) during use, from the evidence the task gives.

A person's input distortion drifts within a session (fatigue, posture,
spasticity). With the task's optimal action a* known, every measured action
φm comes with the known-goal posterior w = p(φi | φm, a*, mode) of the model
in use: soft evidence that row φi of p(φm | φi) produced column φm with
weight w_i (online EM). The update of each row i is a bounded step towards
that evidence:

    n_i ← λ^(w_i) · n_i                         forgetting, only where there is evidence
    η_i = min(w_i / (n_i + w_i), max_step)       the step size: 1/n-like, bounded
    p_i ← (1 - η_i) · p_i + η_i · (floor + (1 - J·floor) · q)
    n_i ← n_i + w_i

with q the evidence's distribution over the measured labels (one-hot at φm
for one sample; the time-weighted share of each label over the samples of
one blow, see below). ``n`` are the row's sufficient statistics, its
effective number of prompts: it starts at the prompts the model rests on
(its metadata, the prior's strength added; else the 2020 protocol's 15), so
adaptation moves a row no faster than a further calibration prompt would.
λ = 1 never forgets; λ < 1 keeps a window of about 1/(1 - λ) pieces of
evidence per row.

Guarantees (property-tested): no evidence, no change; every row stays a
distribution (a convex combination of two); no update takes an entry below
``floor`` (an entry above it stays above, one below it never decreases),
so no row becomes more confident than the floor allows.

**Units.** The 2020 service decided on every sample of a blow, dozens to
hundreds of samples of one attempt. Counted one by one they would adapt
that many times faster than calibration counts a prompt. With ``event_id``
(the blow id every measured action carries) the adapter gathers a blow's
samples and applies them as one piece of evidence when the next blow
starts (or on :meth:`Adapter.flush`): weight w_i averaged over the samples,
q_i the weighted share of each label, as time-weighted calibration counts a
prompt.

**Never from corrected samples.** :meth:`Adapter.observe` takes the
decision's outcome, with no default, and refuses ``corrected``: a corrected
sample is one the model already overruled, and learning from the model's
own correction would confirm it (a feedback loop). ``filtered`` and
``passed`` samples are used by default (:attr:`AdaptOptions.learn_from`).

**Which evidence.** The known-goal posterior reads every φm ≠ f(a*) as
distortion, but many of them are plan deviations: the person meant another
action than the task's optimal one (on the 2020 logs about a quarter of the
events), and learning from them pulls the rows away from the person's true
distortion even when nothing drifts. So evidence is gated
(:func:`usable_evidence`): by default only when a* is a motion
(:attr:`AdaptOptions.motion_only`: at a mode switch the plan is least
certain, the person may switch either way or keep moving); optionally only
from posteriors whose normalised entropy is at most
:attr:`AdaptOptions.max_entropy` and only when φm is on the channel of f(a*)
(:attr:`AdaptOptions.same_channel`). A gated-out sample is no evidence, but
counts as a sample of its blow (a blow's weight is its usable share).
The defaults are chosen on synthetic users (``teleassist simulate --drift
... --adapt on``), never on the 2020 participants.

**Announcing.** A version per sample would flood the lake and the decisions'
model ids. :meth:`Adapter.should_announce` says when the largest total-
variation change of a row since the last announced version reaches
:attr:`AdaptOptions.announce_change`; :meth:`Adapter.announce` then returns
the new version and makes it the baseline, so the lake, the decisions and
``teleassist model diff`` show what moved and when.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import msgspec
import numpy as np

from teleassist.model.assistance import OUTCOMES
from teleassist.model.inference import Inference
from teleassist.model.priors import PROTOCOL_PROMPTS
from teleassist.model.user_model import AdaptationRecord, UserModel
from teleassist.schemas import Outcome

LEARN_FROM: tuple[Outcome, ...] = ("passed", "filtered")
FORGETTING = 0.99
"""λ per piece of evidence (a blow): a window of about 100 blows of each row."""
MAX_STEP = 0.05
"""No update moves more than 5% of a row's mass."""
ANNOUNCE_CHANGE = 0.1
"""Total-variation change of a row since the last announced version that makes a new version worth announcing."""
MAX_ENTROPY = 1.0
"""Evidence only from a known-goal posterior whose normalised entropy is at most this (1: no entropy gate, the default)."""
MOTION_ONLY = True
"""Evidence only when a* is a motion, not a mode switch."""
SAME_CHANNEL = False
"""Evidence only when φm is on the channel of f(a*) (sip-and-puff: a sip when the plan says sip), reading a blow on the other
channel as a change of plan; off by default, since it also hides true cross-channel distortion."""


@dataclass(frozen=True)
class AdaptOptions:
    """How fast and how far adaptation may move a model (every default in one place)."""

    forgetting: float = FORGETTING
    floor: float | None = None
    """No update takes a probability below this; None: the model's own smoothing floor s / (1 + J·s), 0.0096 for the study's 0.01."""
    max_step: float = MAX_STEP
    initial_strength: float | None = None
    """Effective prompts per row at the start; None: from the model's metadata (prompts + the prior's α), else 15."""
    announce_change: float = ANNOUNCE_CHANGE
    learn_from: tuple[Outcome, ...] = LEARN_FROM
    max_entropy: float = MAX_ENTROPY
    """Gate: evidence only from posteriors with normalised entropy <= this (1: every posterior)."""
    motion_only: bool = MOTION_ONLY
    """Gate: evidence only when a* is a motion (False: mode switches too)."""
    same_channel: bool = SAME_CHANNEL
    """Gate: evidence only when φm is on the channel of f(a*) (no effect on an interface without channels)."""

    def __post_init__(self) -> None:
        if not (0.0 < self.forgetting <= 1.0):
            raise ValueError(f"forgetting λ must be in (0, 1], not {self.forgetting!r}")
        if self.floor is not None and not (0.0 <= self.floor < 1.0):
            raise ValueError(f"floor must be in [0, 1), not {self.floor!r}")
        if not (0.0 < self.max_step <= 1.0):
            raise ValueError(f"max_step must be in (0, 1], not {self.max_step!r}")
        if self.initial_strength is not None and not (self.initial_strength > 0 and math.isfinite(self.initial_strength)):
            raise ValueError(f"initial_strength must be a positive number, not {self.initial_strength!r}")
        if not (0.0 <= self.max_entropy <= 1.0):
            raise ValueError(f"max_entropy must be in [0, 1], not {self.max_entropy!r}")
        if not self.announce_change > 0:
            raise ValueError("announce_change must be > 0")
        unknown = [o for o in self.learn_from if o not in OUTCOMES]
        if unknown:
            raise ValueError(f"unknown outcome {unknown[0]!r} in learn_from; expected some of {', '.join(OUTCOMES)}")
        if "corrected" in self.learn_from:
            raise ValueError("adaptation never learns from corrected samples (the model's own correction would confirm itself)")


def usable_evidence(
    options: AdaptOptions, entropy: np.ndarray | float, switch: np.ndarray | bool, crosses: np.ndarray | bool = False
) -> np.ndarray:
    """Where a known-goal posterior is evidence: entropy at most ``max_entropy``, a* not a mode switch (``motion_only``)
    and φm not on another channel than f(a*) (``same_channel``; ``crosses`` says where it is)."""
    ok = np.asarray(entropy, dtype=np.float64) <= options.max_entropy
    if options.motion_only:
        ok = ok & ~np.asarray(switch, dtype=bool)
    if options.same_channel:
        ok = ok & ~np.asarray(crosses, dtype=bool)
    return ok


def smoothing_floor(model: UserModel) -> float:
    """The smallest probability the model's fit can give an entry: s / (1 + J·s) for smoothing s (0.001 for a model fitted without)."""
    s, J = model.metadata.smoothing, model.p_um_given_ui.shape[1]
    return s / (1.0 + J * s) if s > 0 else 0.001


def update_rows(
    p: np.ndarray, n: np.ndarray, target: np.ndarray, weight: np.ndarray, *, forgetting: float, floor: float, max_step: float
) -> tuple[np.ndarray, np.ndarray]:
    """One update of rows ``p`` (..., I, J) with statistics ``n`` (..., I) towards ``target`` (..., I, J) with weights (..., I).

    Pure and vectorised over leading axes (the simulation updates one model
    per episode at once); see the module docstring for the rule. ``target``
    rows are distributions; a row of weight 0 is left exactly as it is.
    """
    J = p.shape[-1]
    if not 0.0 <= floor * J < 1.0:
        raise ValueError(f"floor {floor!r} leaves no mass for {J} measured labels")
    weight = np.asarray(weight, dtype=np.float64)
    decayed = n * np.power(forgetting, weight)
    total = decayed + weight
    eta = np.where(weight > 0, np.minimum(weight / np.where(total > 0, total, 1.0), max_step), 0.0)[..., None]
    moved = (1.0 - eta) * p + eta * (floor + (1.0 - J * floor) * target)
    return np.where(eta > 0, moved, p), np.where(weight > 0, total, n)


class Adapter:
    """One participant's p(φm | φi), adapted online; see the module docstring.

    The inference service feeds it every measured action with its known-goal
    posterior and the policy's outcome (:meth:`observe`), asks
    :meth:`should_announce` and, when it says so, publishes :meth:`announce`'s
    model as a new version. :meth:`freeze` stops adaptation (the experimenter's
    switch, or the end of a session).
    """

    def __init__(self, model: UserModel, options: AdaptOptions = AdaptOptions()) -> None:
        self.base = model
        self.options = options
        self.floor = smoothing_floor(model) if options.floor is None else options.floor
        shape = model.p_um_given_ui.shape
        if self.floor * shape[1] >= 1.0:
            raise ValueError(f"floor {self.floor!r} leaves no mass for {shape[1]} measured labels")
        self._p = np.array(model.p_um_given_ui, dtype=np.float64)
        self._n = initial_strength(model) if options.initial_strength is None else np.full(shape[0], float(options.initial_strength))
        self._announced = self._p.copy()
        self.updates = 0
        self.refused = 0
        self.frozen = False
        self._event: int | None = None
        self._pending_target = np.zeros(shape)
        self._pending_weight = np.zeros(shape[0])
        self._pending_samples = 0

    @property
    def p_um_given_ui(self) -> np.ndarray:
        """The current rows (a read-only copy)."""
        out = self._p.copy()
        out.setflags(write=False)
        return out

    @property
    def strength(self) -> np.ndarray:
        """The rows' effective prompts n."""
        return self._n.copy()

    def observe(self, measured: str, posterior: Sequence[float] | np.ndarray, outcome: Outcome, *, event_id: int | None = None) -> bool:
        """One measured action φm with its known-goal posterior over Φ and the decision's outcome; True when the model changed.

        ``outcome`` is required and ``corrected`` is refused (counted in
        :attr:`refused`). With ``event_id``, samples of one blow are gathered
        and applied together when a sample of the next blow arrives; the
        return value then says whether the previous blow's evidence changed it.
        """
        if outcome not in OUTCOMES:
            raise ValueError(f"unknown outcome {outcome!r}; expected one of {', '.join(OUTCOMES)}")
        j = self.base.measured_labels.index(measured) if measured in self.base.measured_labels else -1
        if j < 0:
            raise ValueError(f"unknown measured label {measured!r}; expected one of {', '.join(self.base.measured_labels)}")
        w = np.asarray(posterior, dtype=np.float64)
        if w.shape != (self._p.shape[0],) or not np.all(np.isfinite(w)) or w.min() < 0 or w.sum() <= 0:
            raise ValueError(f"posterior must be {self._p.shape[0]} finite non-negative weights over Φ with a positive sum")
        changed = False
        if event_id is not None and event_id != self._event:
            changed = self.flush()
            self._event = event_id
        if self.frozen:
            return changed
        if outcome not in self.options.learn_from:
            self.refused += outcome == "corrected"
            return changed
        w = w / w.sum()
        if event_id is None:
            return self._apply(np.broadcast_to(np.eye(self._p.shape[1])[j], self._p.shape), w) or changed
        self._pending_target[:, j] += w
        self._pending_weight += w
        self._pending_samples += 1
        return changed

    def observe_inference(self, inference: Inference, outcome: Outcome, *, event_id: int | None = None) -> bool:
        """:meth:`observe` from a known-goal :class:`~teleassist.model.inference.Inference`, through the evidence gate.

        Another form carries no p(φi | φm, a*), and a gated-out inference
        (:func:`usable_evidence`) is no evidence: both are ignored, except
        that a new ``event_id`` still closes the previous blow. A corrected
        one is refused (and counted) whatever the gate says.
        """
        if inference.form != "known_goal" or inference.evidence <= 0.0 or inference.measured not in self.base.measured_labels:
            return self._next_event(event_id)
        mapping = self.base.mapping
        switch = inference.optimal_action in mapping.task.mode_switches
        planned = mapping.phi(inference.mode, inference.optimal_action) if inference.optimal_action else ""
        crosses = bool(planned) and mapping.interface.channel(inference.measured) != mapping.interface.channel(planned)
        if outcome in self.options.learn_from and not bool(usable_evidence(self.options, inference.entropy, switch, crosses)):
            changed = self._next_event(event_id)
            self._pending_samples += event_id is not None and not self.frozen  # a sample of the blow, with no weight
            return changed
        return self.observe(inference.measured, inference.posterior, outcome, event_id=event_id)

    def _next_event(self, event_id: int | None) -> bool:
        if event_id is None or event_id == self._event:
            return False
        changed = self.flush()
        self._event = event_id
        return changed

    def flush(self) -> bool:
        """Apply the gathered samples of the current blow as one piece of evidence; True when the model changed."""
        if self._pending_samples == 0:
            return False
        weight = self._pending_weight / self._pending_samples
        target = self._pending_target / np.where(self._pending_weight > 0, self._pending_weight, 1.0)[:, None]
        self._pending_target[:] = 0.0
        self._pending_weight[:] = 0.0
        self._pending_samples = 0
        return False if self.frozen else self._apply(target, weight)

    def _apply(self, target: np.ndarray, weight: np.ndarray) -> bool:
        o = self.options
        p, n = update_rows(self._p, self._n, target, weight, forgetting=o.forgetting, floor=self.floor, max_step=o.max_step)
        changed = not np.array_equal(p, self._p)
        self._p, self._n = p, n
        self.updates += changed
        return changed

    def freeze(self) -> UserModel:
        """Stop adapting (gathered samples are applied first); returns the final model."""
        self.flush()
        self.frozen = True
        return self.model()

    def pending_change(self) -> float:
        """Largest total-variation change of a row since the last announced version (at first: the base model)."""
        return float(0.5 * np.abs(self._p - self._announced).sum(axis=-1).max())

    def should_announce(self) -> bool:
        """Whether the model moved enough since the last announcement to be worth a new version."""
        return self.pending_change() >= self.options.announce_change

    def announce(self, *, fitted_at: str | None = None) -> UserModel:
        """The current model as a new version, and the baseline of :meth:`pending_change` from now on."""
        self._announced = self._p.copy()
        return self.model(fitted_at=fitted_at)

    def model(self, *, fitted_at: str | None = None) -> UserModel:
        """The current model: the base with adapted p(φm | φi), its metadata saying from what, how often, with which λ and floor."""
        base, o = self.base, self.options
        meta = base.metadata
        method = meta.method if meta.method.endswith("+adapted") else f"{meta.method}+adapted"
        record = AdaptationRecord(
            adapted_from=base.ref or base.participant,
            adapted_from_digest=base.digest,
            updates=self.updates,
            refused=self.refused,
            forgetting=o.forgetting,
            floor=self.floor,
            max_step=o.max_step,
        )
        when = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds") if fitted_at is None else fitted_at
        metadata = msgspec.structs.replace(meta, method=method, fitted_at=when, adaptation=record)
        return replace(base, p_um_given_ui=self._p.copy(), metadata=metadata, ref="")


def initial_strength(model: UserModel) -> np.ndarray:
    """Effective prompts of every row of p(φm | φi): the answered prompts in the metadata plus the prior's α, else the protocol's 15."""
    meta = model.metadata
    alpha = meta.prior.strength_um if meta.prior else 0.0
    rows = model.mapping.interface.actions
    if all(r in meta.prompts for r in rows):
        return np.array([meta.prompts[r] + alpha for r in rows], dtype=np.float64)
    return np.full(len(rows), float(PROTOCOL_PROMPTS["distortion"]) + alpha)
