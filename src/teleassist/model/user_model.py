"""Personalised user models: p(φi | a, mode) and p(φm | φi) with their metadata, validated, stored as JSON.

A :class:`UserModel` holds the two distributions of paper eq. 6 as read-only
numpy arrays indexed in canonical order (the task's modes and actions, the
interface's Φ), so the inference tables can be built without any label
lookups. On disk it is a JSON document keyed by labels (key order carries no
meaning); decoding is strict and every rejection names the file and the field,
because a wrong model silently changes what a person's commands do.

The measured labels of p(φm | φi) are Φ, optionally followed by the
interface's deadband labels when a model keeps deadband samples as measured
classes of their own (see :class:`~teleassist.model.vocabulary.InterfaceSpec`).
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path
from typing import Annotated, Literal

import msgspec
import numpy as np

from teleassist.model.errors import ModelError
from teleassist.model.vocabulary import ControlMapping, UnknownLabel, mapping_for

FORMAT: Literal["teleassist.user_model"] = "teleassist.user_model"
FORMAT_VERSION = 1
ROW_TOLERANCE = 1e-6
"""How far from 1 a row of probabilities may sum (the 2020 study's rows are within 3e-16)."""

PARTICIPANT_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9._-]{0,63}$"
"""Pseudonymous participant ids: also safe as a folder name in the model store."""

Participant = Annotated[str, msgspec.Meta(pattern=PARTICIPANT_PATTERN)]


class PriorRecord(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """A population prior as recorded in a model fitted with it (:mod:`teleassist.model.priors`)."""

    source: str
    """Where the pool came from, ``store:DIR``, ``folder:DIR`` or ``lake:DIR``."""
    members: dict[str, str]
    """The pool's models: ref (store id, file or lake session) -> sha256 of the model file."""
    estimator: str
    """How the strengths were estimated."""
    strength_um: float
    """Concentration α of the prior on every row of p(φm | φi), in pseudo-prompts."""
    strength_ui: float
    """Concentration α of the prior on every row of p(φi | a, mode)."""
    p_um_given_ui: dict[str, dict[str, float]]
    """The prior mean of p(φm | φi): intended action -> measured label -> probability."""
    p_ui_given_a: dict[str, dict[str, dict[str, float]]]
    """The prior mean of p(φi | a, mode): mode -> task action -> intended action -> probability."""


class AdaptationRecord(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """How a model was adapted online (:mod:`teleassist.model.adaptation`)."""

    adapted_from: str
    """Store id (or participant) of the model adaptation started from."""
    adapted_from_digest: str
    """sha256 of that model's file."""
    updates: int
    """Pieces of evidence that changed the model."""
    refused: int
    """Pieces of evidence refused (corrected samples)."""
    forgetting: float
    """Forgetting factor λ (1 = none)."""
    floor: float
    """No probability of p(φm | φi) is taken below this by an update."""
    max_step: float
    """Largest fraction of a row one update may move."""


class ModelMetadata(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """How a model was made: enough to reproduce or audit it."""

    method: str
    """How the distributions were obtained, e.g. ``time-weighted``, ``per-blow``, ``import:argallab-2020``, ``synthetic:paper``."""
    smoothing: float = 0.0
    """Additive smoothing applied when fitting."""
    fitted_at: str = ""
    """ISO 8601 UTC time the model was fitted or imported."""
    software: str = ""
    """The software that wrote the model, e.g. ``teleassist 0.1.0``."""
    source: dict[str, str] = msgspec.field(default_factory=dict)
    """Provenance of the data: recording folders, file digests, source repository and commit."""
    options: dict[str, str] = msgspec.field(default_factory=dict)
    """Fitting options, as text."""
    quality: dict[str, float] = msgspec.field(default_factory=dict)
    """Figures of merit, e.g. ``proficiency_max_l2``."""
    notes: str = ""
    """Free text from the experimenter."""
    calibration: Literal["full", "partial"] = "full"
    """``partial`` when the model rests on fewer calibration prompts than a full protocol, completed by a
    population prior (see :mod:`teleassist.model.calibration_status`): never to be taken for a full calibration."""
    prompts: dict[str, int] = msgspec.field(default_factory=dict)
    """Answered prompts behind each fitted row: ``Soft Puff`` for p(φm | φi), ``x/move_p`` for p(φi | a, mode)."""
    prior: PriorRecord | None = None
    """The population prior the fit was combined with (None: none)."""
    adaptation: AdaptationRecord | None = None
    """How the model was adapted online from another version (None: not adapted)."""


class ModelDocument(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """The JSON file of one user model."""

    format: Literal["teleassist.user_model"]
    format_version: int
    participant: Participant
    interface: str
    task: str
    p_ui_given_a: dict[str, dict[str, dict[str, float]]]
    """mode -> task action -> intended action φi -> probability."""
    p_um_given_ui: dict[str, dict[str, float]]
    """intended action φi -> measured label φm -> probability."""
    metadata: ModelMetadata


class _Probe(msgspec.Struct):
    format: str = ""
    format_version: int = 0


@dataclass(frozen=True, eq=False)
class UserModel:
    """p(φi | a, mode) as ``p_ui_given_a[m, a, i]`` and p(φm | φi) as ``p_um_given_ui[i, j]``, for one participant.

    ``measured_labels[j]`` names column j; the first |Φ| are Φ in canonical
    order. ``ref`` is the store id ``participant/interface/version`` when the
    model came from a :class:`~teleassist.model.store.ModelStore`.
    """

    participant: str
    mapping: ControlMapping
    p_ui_given_a: np.ndarray
    p_um_given_ui: np.ndarray
    metadata: ModelMetadata
    measured_labels: tuple[str, ...] = ()
    ref: str = ""

    def __post_init__(self) -> None:
        ui, um, measured = _validated(
            self.participant, self.mapping, self.p_ui_given_a, self.p_um_given_ui, self.measured_labels, f"model of {self.participant!r}"
        )
        object.__setattr__(self, "p_ui_given_a", ui)
        object.__setattr__(self, "p_um_given_ui", um)
        object.__setattr__(self, "measured_labels", measured)

    @property
    def interface(self) -> str:
        return self.mapping.interface.name

    @property
    def task(self) -> str:
        return self.mapping.task.name

    def with_ref(self, ref: str) -> UserModel:
        """The same model, labelled with its store id."""
        return replace(self, ref=ref)

    def internal_model(self, mode: str, action: str) -> dict[str, float]:
        """p(φi | action, mode) keyed by φi, canonical order."""
        row = self.p_ui_given_a[self.mapping.task.mode_index(mode), self.mapping.task.action_index(action)]
        return dict(zip(self.mapping.interface.actions, row.tolist()))

    def distortion(self, intended: str) -> dict[str, float]:
        """p(φm | φi = intended) keyed by measured label."""
        return dict(zip(self.measured_labels, self.p_um_given_ui[self.mapping.interface.index(intended)].tolist()))

    # --- JSON ---------------------------------------------------------------

    def to_document(self) -> ModelDocument:
        task, labels = self.mapping.task, self.mapping.interface.actions
        return ModelDocument(
            format=FORMAT,
            format_version=FORMAT_VERSION,
            participant=self.participant,
            interface=self.interface,
            task=self.task,
            p_ui_given_a={
                mode: {action: dict(zip(labels, self.p_ui_given_a[m, a].tolist())) for a, action in enumerate(task.actions)}
                for m, mode in enumerate(task.modes)
            },
            p_um_given_ui={intended: self.distortion(intended) for intended in labels},
            metadata=self.metadata,
        )

    def to_json(self) -> bytes:
        """The model file: canonical label order, two-space indent, shortest round-trip floats."""
        return msgspec.json.format(msgspec.json.encode(self.to_document()), indent=2) + b"\n"

    @cached_property
    def digest(self) -> str:
        """sha256 of :meth:`to_json`, as announced on the bus."""
        return hashlib.sha256(self.to_json()).hexdigest()

    @classmethod
    def from_json(
        cls, data: bytes | str, *, where: str = "<model>", mappings: Mapping[tuple[str, str], ControlMapping] | None = None
    ) -> UserModel:
        """Decode and validate a model file; ``where`` (usually the path) starts every error message."""
        try:
            probe = msgspec.json.decode(data, type=_Probe)
        except msgspec.DecodeError as exc:
            raise ModelError(f"{where}: not a JSON object ({exc})") from None
        if probe.format != FORMAT:
            raise ModelError(
                f"{where}: format is {probe.format!r}, expected {FORMAT!r} (import other formats with 'teleassist model import')"
            )
        if probe.format_version > FORMAT_VERSION:
            raise ModelError(
                f"{where}: format_version {probe.format_version} is newer than this teleassist reads ({FORMAT_VERSION}); upgrade teleassist"
            )
        try:
            doc = msgspec.json.decode(data, type=ModelDocument)
        except msgspec.ValidationError as exc:
            raise ModelError(f"{where}: {_locate_non_number(msgspec.json.decode(data)) or exc}") from None
        return from_tables(
            doc.participant, doc.interface, doc.task, doc.p_ui_given_a, doc.p_um_given_ui, doc.metadata, where=where, mappings=mappings
        )


def from_tables(
    participant: str,
    interface: str,
    task: str,
    p_ui_given_a: Mapping[str, Mapping[str, Mapping[str, float]]],
    p_um_given_ui: Mapping[str, Mapping[str, float]],
    metadata: ModelMetadata,
    *,
    where: str,
    mappings: Mapping[tuple[str, str], ControlMapping] | None = None,
) -> UserModel:
    """Build a model from label-keyed tables (any key order), naming the missing or unknown label on error."""
    try:
        mapping = mapping_for(interface, task, extra=mappings)
    except UnknownLabel as exc:
        raise ModelError(f"{where}: {exc}") from None
    spec, task_spec = mapping.interface, mapping.task
    _same_keys(p_ui_given_a, task_spec.modes, f"{where}: p_ui_given_a", "mode")
    ui = np.empty((len(task_spec.modes), len(task_spec.actions), len(spec.actions)))
    for m, mode in enumerate(task_spec.modes):
        _same_keys(p_ui_given_a[mode], task_spec.actions, f"{where}: p_ui_given_a[{mode!r}]", "task action")
        for a, action in enumerate(task_spec.actions):
            row = p_ui_given_a[mode][action]
            _same_keys(row, spec.actions, f"{where}: p_ui_given_a[{mode!r}][{action!r}]", "interface action")
            ui[m, a] = [row[label] for label in spec.actions]
    _same_keys(p_um_given_ui, spec.actions, f"{where}: p_um_given_ui", "intended action")
    first = p_um_given_ui[spec.actions[0]]
    measured = spec.actions + tuple(label for label in spec.deadband_labels if label in first)
    um = np.empty((len(spec.actions), len(measured)))
    for i, intended in enumerate(spec.actions):
        row = p_um_given_ui[intended]
        _same_keys(row, measured, f"{where}: p_um_given_ui[{intended!r}]", "measured label")
        um[i] = [row[label] for label in measured]
    _validated(participant, mapping, ui, um, measured, where)
    return UserModel(participant, mapping, ui, um, metadata, measured_labels=measured)


def load_model(path: str | Path, *, mappings: Mapping[tuple[str, str], ControlMapping] | None = None) -> UserModel:
    """Read a model file written by :meth:`UserModel.to_json`."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ModelError(f"{path}: cannot read the model file ({exc.strerror})") from None
    return UserModel.from_json(data, where=str(path), mappings=mappings)


# --- Comparison --------------------------------------------------------------


@dataclass(frozen=True)
class ModelComparison:
    """How far two models of the same interface and task are apart, entry by entry."""

    max_abs_ui: float
    """Largest |Δ| over every entry of p(φi | a, mode)."""
    worst_ui: str
    """Where it occurs, e.g. ``p_ui_given_a['x']['move_p']['Soft Puff']``."""
    max_abs_um: float
    """Largest |Δ| over every entry of p(φm | φi) (over the measured labels both share)."""
    worst_um: str
    """Where it occurs."""

    @property
    def max_abs(self) -> float:
        return max(self.max_abs_ui, self.max_abs_um)


def compare_models(a: UserModel, b: UserModel) -> ModelComparison:
    """Entry-wise distance between two models; they must share interface and task."""
    if (a.interface, a.task) != (b.interface, b.task):
        raise ModelError(f"cannot compare a {a.interface}/{a.task} model with a {b.interface}/{b.task} model")
    task, labels = a.mapping.task, a.mapping.interface.actions
    d_ui = np.abs(a.p_ui_given_a - b.p_ui_given_a)
    m, act, i = np.unravel_index(int(np.argmax(d_ui)), d_ui.shape)
    shared = [j for j, label in enumerate(a.measured_labels) if label in b.measured_labels]
    cols_b = [b.measured_labels.index(a.measured_labels[j]) for j in shared]
    d_um = np.abs(a.p_um_given_ui[:, shared] - b.p_um_given_ui[:, cols_b])
    r, c = np.unravel_index(int(np.argmax(d_um)), d_um.shape)
    return ModelComparison(
        max_abs_ui=float(d_ui.max()),
        worst_ui=f"p_ui_given_a[{task.modes[m]!r}][{task.actions[act]!r}][{labels[i]!r}]",
        max_abs_um=float(d_um.max()),
        worst_um=f"p_um_given_ui[{labels[r]!r}][{a.measured_labels[shared[c]]!r}]",
    )


# --- Validation helpers ------------------------------------------------------


def _validated(
    participant: str, mapping: ControlMapping, p_ui: object, p_um: object, measured: tuple[str, ...], where: str
) -> tuple[np.ndarray, np.ndarray, tuple[str, ...]]:
    """Read-only float64 copies of the two tables after checking ids, labels, shapes and every row."""
    interface, task = mapping.interface, mapping.task
    measured = measured or interface.actions
    if not re.match(PARTICIPANT_PATTERN, participant):
        raise ModelError(f"{where}: participant id {participant!r} must match {PARTICIPANT_PATTERN} (letters, digits, '.', '_', '-')")
    extra = measured[len(interface.actions) :]
    if (
        measured[: len(interface.actions)] != interface.actions
        or not set(extra) <= set(interface.deadband_labels)
        or len(set(extra)) != len(extra)
    ):
        raise ModelError(
            f"{where}: measured labels must be {', '.join(interface.actions)} followed by deadband labels of {interface.name!r}, not {', '.join(measured)}"
        )
    ui = np.array(p_ui, dtype=np.float64)
    um = np.array(p_um, dtype=np.float64)
    shape_ui = (len(task.modes), len(task.actions), len(interface.actions))
    shape_um = (len(interface.actions), len(measured))
    if ui.shape != shape_ui:
        raise ModelError(f"{where}: p_ui_given_a has shape {ui.shape}, expected {shape_ui} (modes, actions, Φ)")
    if um.shape != shape_um:
        raise ModelError(f"{where}: p_um_given_ui has shape {um.shape}, expected {shape_um} (Φ, measured labels)")
    for m, mode in enumerate(task.modes):
        for a, action in enumerate(task.actions):
            _check_row(ui[m, a], f"{where}: p_ui_given_a[{mode!r}][{action!r}]", interface.actions)
    for i, intended in enumerate(interface.actions):
        _check_row(um[i], f"{where}: p_um_given_ui[{intended!r}]", measured)
    ui.setflags(write=False)
    um.setflags(write=False)
    return ui, um, measured


def _same_keys(table: Mapping[str, object], expected: tuple[str, ...], where: str, what: str) -> None:
    missing = [k for k in expected if k not in table]
    unknown = [k for k in table if k not in expected]
    if unknown:
        raise ModelError(f"{where}: unknown {what} {unknown[0]!r}; expected {', '.join(expected)}")
    if missing:
        raise ModelError(f"{where}: missing {what} {missing[0]!r}; expected {', '.join(expected)}")


def _locate_non_number(doc: object) -> str | None:
    """msgspec reports a bad table entry as ``$.p_ui_given_a[...][...][...]``; name the labels instead."""

    def walk(node: object, path: str, depth: int) -> str | None:
        if depth == 0:
            ok = isinstance(node, (int, float)) and not isinstance(node, bool)
            return None if ok else f"{path} = {node!r} is not a number"
        if not isinstance(node, dict):
            return f"{path} is not an object keyed by label"
        for key, value in node.items():
            found = walk(value, f"{path}[{key!r}]", depth - 1)
            if found:
                return found
        return None

    if not isinstance(doc, dict):
        return None
    for name, depth in (("p_ui_given_a", 3), ("p_um_given_ui", 2)):
        if name in doc and (found := walk(doc[name], name, depth)):
            return found
    return None


def _check_row(row: np.ndarray, where: str, labels: tuple[str, ...]) -> None:
    for label, p in zip(labels, row.tolist()):
        if not (math.isfinite(p) and 0.0 <= p <= 1.0):
            raise ModelError(f"{where}[{label!r}] = {p!r} is not a probability in [0, 1]")
    total = float(row.sum())
    if abs(total - 1.0) > ROW_TOLERANCE:
        raise ModelError(f"{where} sums to {total:.6g}, not 1 (tolerance {ROW_TOLERANCE:g}): not a distribution")
