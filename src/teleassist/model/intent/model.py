"""A trained interface-level intent model and its streaming tracker: p(φi | raw samples of the blow so far).

The tracker is what a live service calls, once per raw sample at the
device's rate: :meth:`IntentTracker.reset` at a blow's start,
:meth:`IntentTracker.step` for each of its samples, or
:meth:`IntentTracker.observe` with the measured actions the discretiser
made of the sample, which finds the blow boundaries itself (the same rule
that segmented the training data). Every posterior depends only on the
samples so far. Inference is numpy only; no torch.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from teleassist.model.inference import normalized_entropy
from teleassist.model.intent.blows import BlowBoundary
from teleassist.model.intent.features import FeatureExtractor, Standardiser, extractor
from teleassist.model.intent.gru import GruWeights
from teleassist.model.intent.logistic import LogisticWeights, RunningSummary
from teleassist.schemas import MeasuredAction, RawSample

Kind = Literal["gru", "logistic"]
Mode = Literal["personal", "pooled", "finetune"]
POOLED = "pooled"
"""The participant id of a model trained on several participants."""


@dataclass(frozen=True)
class FeatureSpec:
    """Which extractor, with which options, and the standardisation fitted on the training samples."""

    interface: str
    names: tuple[str, ...]
    options: dict[str, Any]
    standardiser: Standardiser

    def extractor(self) -> FeatureExtractor:
        return extractor(self.interface, self.options)


@dataclass(frozen=True)
class Training:
    """How the model was trained: enough to reproduce or audit it."""

    mode: Mode
    participants: tuple[str, ...]
    blows: dict[str, int]
    """Labelled blows trained on, per participant."""
    sources: dict[str, str]
    """Source file -> sha256."""
    loss: float
    accuracy: float
    """Share of the training blows whose posterior at the last sample names the prompted command."""
    trained_at: str = ""
    software: str = ""
    base: str = ""
    """Fine-tuned models: sha256 of the model file they started from."""


@dataclass(frozen=True, slots=True)
class IntentPosterior:
    """p(φi | the blow's samples so far) over ``labels`` (canonical Φ), its normalised entropy, and the argmax."""

    labels: tuple[str, ...]
    posterior: tuple[float, ...]
    entropy: float
    inferred: str
    event_id: int
    samples: int
    """Samples of the blow seen so far (0: nothing seen, the uniform prior)."""


@dataclass(frozen=True, eq=False)
class IntentModel:
    """A GRU or logistic intent model for one interface, trained for one participant or pooled."""

    kind: Kind
    participant: str
    labels: tuple[str, ...]
    features: FeatureSpec
    weights: GruWeights | LogisticWeights
    hyper: dict[str, Any]
    seed: int
    training: Training
    ref: str = field(default="", compare=False)
    """Store id or file it was loaded from."""

    @property
    def interface(self) -> str:
        return self.features.interface

    def tracker(self) -> IntentTracker:
        return IntentTracker(self)

    def posteriors(self, samples: Sequence[RawSample]) -> np.ndarray:
        """(len(samples), |Φ|): the tracker's posterior after each sample of one blow (the live path, for evaluation)."""
        tracker = self.tracker()
        return np.array([tracker.step(s).posterior for s in samples])

    @classmethod
    def load(cls, path: str | Path) -> IntentModel:
        from teleassist.model.intent.storage import load_intent_model

        return load_intent_model(path)

    def to_json(self) -> bytes:
        from teleassist.model.intent.storage import to_json

        return to_json(self)


class IntentTracker:
    """Streaming inference over the samples of one blow at a time."""

    def __init__(self, model: IntentModel) -> None:
        self.model = model
        self.labels = model.labels
        n = len(model.labels)
        self._features = model.features.extractor()
        self._mean, self._std = model.features.standardiser.mean, model.features.standardiser.std
        self._weights = model.weights
        self._summary = RunningSummary(model.weights.features) if isinstance(model.weights, LogisticWeights) else None
        self._boundary = BlowBoundary()
        self._prior = (1.0 / n,) * n
        self.reset()

    def reset(self, event_id: int = 0) -> None:
        """Start a new blow (``event_id``: its measured actions' id, carried into the posteriors)."""
        self._features.reset()
        if self._summary is not None:
            self._summary.reset()
        if isinstance(self._weights, GruWeights):
            self._h = np.zeros(self._weights.hidden)
        self.event_id, self.samples = event_id, 0
        self.current = IntentPosterior(self.labels, self._prior, 1.0, self.labels[0], event_id, 0)

    def step(self, sample: RawSample) -> IntentPosterior:
        """Take the next raw sample of the current blow; the posterior given every sample of it so far."""
        z = (self._features.step(sample) - self._mean) / self._std
        w = self._weights
        if self._summary is not None:
            assert isinstance(w, LogisticWeights)
            logits = w.w @ self._summary.step(z) + w.b
        else:
            assert isinstance(w, GruWeights)
            self._h, logits = w.step(self._h, z)
        e = np.exp(logits - logits.max())
        p = e / e.sum()
        self.samples += 1
        k = int(np.argmax(p))
        self.current = IntentPosterior(
            self.labels,
            tuple(p.tolist()),
            float(normalized_entropy(p)),
            self.labels[k],
            self.event_id,
            self.samples,
        )
        return self.current

    def observe(self, sample: RawSample, actions: Sequence[MeasuredAction]) -> IntentPosterior | None:
        """A raw sample with the measured actions the discretiser made of it; None when the sample is in no blow.

        A new ``event_id`` resets the tracker; the sample whose actions carry
        the blow's ``end`` marker is the blow's last. After it, :attr:`current`
        keeps the blow's final posterior until the next blow opens.
        """
        place = self._boundary.feed(actions)
        if place.opened and place.event is not None:
            self.reset(place.event)
        if place.event is None:
            return None
        return self.step(sample)

    @property
    def in_blow(self) -> bool:
        """Whether a blow is open (as seen through :meth:`observe`)."""
        return self._boundary.open is not None
