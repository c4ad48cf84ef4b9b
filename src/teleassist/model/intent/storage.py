"""Intent models on disk: one JSON file (never pickle), validated on load, and a versioned store beside the user models.

The file holds a header (format and version, kind, interface, Φ in canonical
order, the feature spec and standardisation, hyper-parameters, seed, and the
training provenance: source files with sha256, participants, blow counts,
loss and accuracy) and the weights as nested lists. Decoding is strict and
every rejection names the file and the field, as for user models: a wrong
model silently changes what a person's commands do.

Store layout (inside the user-model store, :mod:`teleassist.model.store`)::

    STORE/<participant or "pooled">/<interface>/intent-v0001.json   # immutable once written
                                               /intent-current      # the version in use, e.g. "1"

The names cannot collide with the user models' ``vNNNN.json`` and ``current``.
Writes are atomic and exclusive, as there.
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Literal

import msgspec
import numpy as np

from teleassist.errors import TeleassistError
from teleassist.lake.layout import write_atomic
from teleassist.model.errors import ModelError, StoreError
from teleassist.model.intent.features import Standardiser, extractor
from teleassist.model.intent.gru import GruWeights
from teleassist.model.intent.logistic import SUMMARY, LogisticWeights
from teleassist.model.intent.model import FeatureSpec, IntentModel, Training
from teleassist.model.store import VersionedFiles, store_folder
from teleassist.model.user_model import PARTICIPANT_PATTERN, Participant

FORMAT: Literal["teleassist.intent_model"] = "teleassist.intent_model"
FORMAT_VERSION = 1


class FeaturesDoc(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    extractor: str
    names: list[str]
    options: dict[str, Any] = msgspec.field(default_factory=dict)
    mean: list[float]
    std: list[float]


class SourceDoc(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    path: str
    sha256: str


class TrainingDoc(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    mode: Literal["personal", "pooled", "finetune"]
    participants: list[str]
    blows: dict[str, int]
    sources: list[SourceDoc] = msgspec.field(default_factory=list)
    loss: float
    accuracy: float
    trained_at: str = ""
    software: str = ""
    base: str = ""


class IntentDocument(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """The JSON file of one intent model."""

    format: Literal["teleassist.intent_model"]
    format_version: int
    kind: Literal["gru", "logistic"]
    participant: Participant
    interface: str
    labels: list[str]
    features: FeaturesDoc
    hyper: dict[str, bool | int | float | str] = msgspec.field(default_factory=dict)
    seed: int
    training: TrainingDoc
    weights: dict[str, Any]
    """Weight name -> nested lists of numbers; shapes are checked against the kind, the features and Φ."""


class _Probe(msgspec.Struct):
    format: str = ""
    format_version: int = 0


_GRU_FIELDS = ("w_ih", "w_hh", "b_ih", "b_hh", "w_out", "b_out")
_LOGISTIC_FIELDS = ("w", "b")


def to_document(model: IntentModel) -> IntentDocument:
    w = model.weights
    arrays = {k: getattr(w, k) for k in _GRU_FIELDS} if isinstance(w, GruWeights) else {k: getattr(w, k) for k in _LOGISTIC_FIELDS}
    t = model.training
    return IntentDocument(
        format=FORMAT,
        format_version=FORMAT_VERSION,
        kind=model.kind,
        participant=model.participant,
        interface=model.interface,
        labels=list(model.labels),
        features=FeaturesDoc(
            extractor=model.interface,
            names=list(model.features.names),
            options=model.features.options,
            mean=model.features.standardiser.mean.tolist(),
            std=model.features.standardiser.std.tolist(),
        ),
        hyper=dict(model.hyper),
        seed=model.seed,
        training=TrainingDoc(
            mode=t.mode,
            participants=list(t.participants),
            blows=dict(t.blows),
            sources=[SourceDoc(path=p, sha256=h) for p, h in sorted(t.sources.items())],
            loss=t.loss,
            accuracy=t.accuracy,
            trained_at=t.trained_at,
            software=t.software,
            base=t.base,
        ),
        weights={k: v.tolist() for k, v in arrays.items()},
    )


def to_json(model: IntentModel) -> bytes:
    """The model file: two-space indent, shortest round-trip floats (so a loaded model computes what was trained)."""
    return msgspec.json.format(msgspec.json.encode(to_document(model)), indent=2) + b"\n"


def from_json(data: bytes | str, *, where: str = "<intent model>") -> IntentModel:
    """Decode and validate an intent model file; ``where`` (usually the path) starts every error message."""
    try:
        probe = msgspec.json.decode(data, type=_Probe)
    except msgspec.DecodeError as exc:
        raise ModelError(f"{where}: not a JSON object ({exc})") from None
    except msgspec.ValidationError as exc:
        raise ModelError(f"{where}: {exc}") from None
    if probe.format != FORMAT:
        raise ModelError(f"{where}: format is {probe.format!r}, expected {FORMAT!r}")
    if probe.format_version > FORMAT_VERSION:
        raise ModelError(
            f"{where}: format_version {probe.format_version} is newer than this teleassist reads ({FORMAT_VERSION}); upgrade teleassist"
        )
    try:
        doc = msgspec.json.decode(data, type=IntentDocument)
    except (msgspec.ValidationError, msgspec.DecodeError) as exc:
        raise ModelError(f"{where}: {exc}") from None
    return _model(doc, where)


def _model(doc: IntentDocument, where: str) -> IntentModel:
    spec = _interface_actions(doc.interface, where)
    if tuple(doc.labels) != spec:
        raise ModelError(f"{where}: labels are {doc.labels}, expected Φ of {doc.interface!r} in canonical order: {list(spec)}")
    f = doc.features
    if f.extractor != doc.interface:
        raise ModelError(f"{where}: features.extractor is {f.extractor!r}, not the model's interface {doc.interface!r}")
    try:
        ex = extractor(f.extractor, f.options)
    except (ValueError, TypeError, msgspec.ValidationError) as exc:
        raise ModelError(f"{where}: features.options: {exc}") from None
    if tuple(f.names) != ex.names:
        raise ModelError(f"{where}: features.names are {f.names}, but this teleassist's {f.extractor} extractor computes {list(ex.names)}")
    d = len(f.names)
    mean, std = _array(f.mean, (d,), where, "features.mean"), _array(f.std, (d,), where, "features.std")
    if not (std > 0).all():
        raise ModelError(f"{where}: features.std[{int(np.argmin(std > 0))}] = {float(std[np.argmin(std > 0)])!r} is not > 0")
    c = len(doc.labels)
    weights: GruWeights | LogisticWeights
    if doc.kind == "gru":
        _same_fields(doc.weights, _GRU_FIELDS, where)
        w_hh = doc.weights["w_hh"]
        h = len(w_hh[0]) if isinstance(w_hh, list) and w_hh and isinstance(w_hh[0], list) else 0
        if h < 1:
            raise ModelError(f"{where}: weights.w_hh must be a (3·hidden, hidden) matrix with hidden >= 1")
        shapes = {"w_ih": (3 * h, d), "w_hh": (3 * h, h), "b_ih": (3 * h,), "b_hh": (3 * h,), "w_out": (c, h), "b_out": (c,)}
        weights = GruWeights(*(_array(doc.weights[k], shapes[k], where, f"weights.{k}") for k in _GRU_FIELDS))
        hidden = doc.hyper.get("hidden")
        if hidden is not None and hidden != h:
            raise ModelError(f"{where}: hyper.hidden is {hidden!r} but the weights have hidden size {h}")
    else:
        _same_fields(doc.weights, _LOGISTIC_FIELDS, where)
        shapes = {"w": (c, len(SUMMARY) * d), "b": (c,)}
        weights = LogisticWeights(*(_array(doc.weights[k], shapes[k], where, f"weights.{k}") for k in _LOGISTIC_FIELDS))
    t = doc.training
    for p in t.participants:
        if not re.match(PARTICIPANT_PATTERN, p):
            raise ModelError(f"{where}: training.participants: {p!r} is not a participant id")
    return IntentModel(
        kind=doc.kind,
        participant=doc.participant,
        labels=tuple(doc.labels),
        features=FeatureSpec(doc.interface, tuple(f.names), dict(f.options), Standardiser(mean, std)),
        weights=weights,
        hyper=dict(doc.hyper),
        seed=doc.seed,
        training=Training(
            mode=t.mode,
            participants=tuple(t.participants),
            blows=dict(t.blows),
            sources={s.path: s.sha256 for s in t.sources},
            loss=float(t.loss),
            accuracy=float(t.accuracy),
            trained_at=t.trained_at,
            software=t.software,
            base=t.base,
        ),
        ref=where,
    )


def _interface_actions(interface: str, where: str) -> tuple[str, ...]:
    from teleassist.plugins import load_interface

    try:
        return load_interface(interface).spec.actions
    except TeleassistError as exc:
        raise ModelError(f"{where}: interface: {exc}") from None


def _same_fields(weights: dict[str, Any], expected: tuple[str, ...], where: str) -> None:
    unknown = [k for k in weights if k not in expected]
    missing = [k for k in expected if k not in weights]
    if unknown or missing:
        what = f"unknown field weights.{unknown[0]}" if unknown else f"missing field weights.{missing[0]}"
        raise ModelError(f"{where}: {what}; expected {', '.join(expected)}")


def _array(value: object, shape: tuple[int, ...], where: str, name: str) -> np.ndarray:
    """A read-only float64 array of exactly ``shape`` with finite entries, else ModelError naming ``name``."""
    try:
        a = np.array(value, dtype=np.float64)
    except (ValueError, TypeError):
        raise ModelError(f"{where}: {name} is not a rectangular array of numbers (expected shape {shape})") from None
    if a.shape != shape:
        raise ModelError(f"{where}: {name} has shape {a.shape}, expected {shape}")
    bad = np.flatnonzero(~np.isfinite(a))
    if bad.size:
        idx = np.unravel_index(int(bad[0]), shape)
        raise ModelError(f"{where}: {name}{list(map(int, idx))} = {float(a[idx])!r} is not a finite number")
    a.setflags(write=False)
    return a


def load_intent_model(path: str | Path) -> IntentModel:
    """Read a model file written by :func:`to_json`."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ModelError(f"{path}: cannot read the intent model file ({exc.strerror})") from None
    return from_json(data, where=str(path))


def digest(model: IntentModel) -> str:
    """sha256 of the model file."""
    return hashlib.sha256(to_json(model)).hexdigest()


def write_intent_model(model: IntentModel, path: Path) -> Path:
    """Write the model file atomically."""
    data = to_json(model)
    return write_atomic(path, lambda tmp: tmp.write_bytes(data))


# --- Store --------------------------------------------------------------------

INTENT_MODELS = VersionedFiles("intent-v", "intent-current")


@dataclass(frozen=True)
class StoredIntentModel:
    participant: str
    interface: str
    version: int
    path: Path

    @property
    def ref(self) -> str:
        return f"{self.participant}/{self.interface}/intent-{self.version}"


class IntentStore:
    """Versioned intent models in the model store folder, beside the user models."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def _folder(self, participant: str, interface: str) -> Path:
        return store_folder(self.root, participant, interface)

    def versions(self, participant: str, interface: str) -> list[StoredIntentModel]:
        return [StoredIntentModel(participant, interface, n, p) for n, p in INTENT_MODELS.numbers(self._folder(participant, interface))]

    def save(self, model: IntentModel, *, make_current: bool = True) -> StoredIntentModel:
        """Store ``model`` as the next version (created exclusively) and, by default, make it current."""
        folder = self._folder(model.participant, model.interface)
        version, path = INTENT_MODELS.write_next(folder, to_json(model))
        if make_current:
            INTENT_MODELS.use(folder, version)
        return StoredIntentModel(model.participant, model.interface, version, path)

    def current(self, participant: str, interface: str) -> StoredIntentModel:
        """The version named by ``intent-current``; StoreError says what is stored instead."""
        versions = self.versions(participant, interface)
        pointer = self._folder(participant, interface) / INTENT_MODELS.pointer
        if not versions:
            raise StoreError(f"no intent model for {participant}/{interface} in {self.root}")
        text = INTENT_MODELS.in_use(pointer.parent)
        if text is None:
            raise StoreError(f"no intent model of {participant}/{interface} in {self.root} is in use ({pointer} is missing)")
        for v in versions:
            if str(v.version) == text:
                return v
        raise StoreError(f"{pointer}: names version {text!r}, which is not in the store")

    def load(self, participant: str, interface: str, version: int | None = None) -> IntentModel:
        """The current version (or ``version``), with the store id as its ``ref``."""
        if version is None:
            stored = self.current(participant, interface)
        else:
            found = [v for v in self.versions(participant, interface) if v.version == version]
            if not found:
                raise StoreError(f"no intent model {participant}/{interface}/intent-{version} in {self.root}")
            stored = found[0]
        model = load_intent_model(stored.path)
        if (model.participant, model.interface) != (participant, interface):
            raise StoreError(
                f"{stored.path}: the file is the intent model of {model.participant}/{model.interface}, not of its folder ({participant}/{interface})"
            )
        return replace(model, ref=stored.ref)
