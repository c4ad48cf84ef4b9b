"""Importer for the 2020 study's fitted models (fixture README section 4: ``models/<sid>.json``).

The study's file holds the same two tables as a teleassist model, keyed by the
same labels, for the point-robot task; it becomes a :class:`UserModel` with
its provenance (source repository, commit, pickle paths, file digest) in the
metadata. The study smoothed with 0.01 on probabilities and fitted Phase 2
time-weighted with deadbands merged into Hard (see
:mod:`teleassist.model.fitting`).
"""

from __future__ import annotations

import datetime as _dt
import hashlib
from pathlib import Path

import msgspec

from teleassist import __version__
from teleassist.model.errors import ModelError
from teleassist.model.user_model import FORMAT, ModelMetadata, UserModel, from_tables, load_model
from teleassist.model.vocabulary import POINT_ROBOT

METHOD = "import:argallab-2020"


class StudyModel(msgspec.Struct, forbid_unknown_fields=True):
    """The study's model file, as converted from its pickles."""

    subject: str
    interface: str
    p_um_given_ui: dict[str, dict[str, float]]
    p_ui_given_a: dict[str, dict[str, dict[str, float]]]
    source: dict[str, str] = msgspec.field(default_factory=dict)


def read_study_model(path: str | Path, *, participant: str | None = None) -> UserModel:
    """A study model file as a teleassist model (``participant`` overrides the file's subject id)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ModelError(f"{path}: cannot read the model file ({exc.strerror})") from None
    try:
        doc = msgspec.json.decode(data, type=StudyModel)
    except (msgspec.ValidationError, msgspec.DecodeError) as exc:
        raise ModelError(f"{path}: not a 2020-study model file: {exc}") from None
    metadata = ModelMetadata(
        method=METHOD,
        smoothing=0.01,
        fitted_at=_dt.datetime.now(_dt.UTC).isoformat(timespec="seconds"),
        software=f"teleassist {__version__}",
        source={**{f"study_{k}": v for k, v in doc.source.items()}, "file": str(path), "sha256": hashlib.sha256(data).hexdigest()},
        options={"counting": "time-weighted", "deadband": "merge", "smooth_on": "probabilities"},
    )
    return from_tables(
        participant or doc.subject, doc.interface, POINT_ROBOT.name, doc.p_ui_given_a, doc.p_um_given_ui, metadata, where=str(path)
    )


def read_any_model(path: str | Path, *, participant: str | None = None) -> UserModel:
    """A teleassist model file or a 2020-study one, told apart by the ``format`` field."""
    path = Path(path)
    try:
        head = msgspec.json.decode(path.read_bytes())
    except OSError as exc:
        raise ModelError(f"{path}: cannot read the model file ({exc.strerror})") from None
    except msgspec.DecodeError as exc:
        raise ModelError(f"{path}: not JSON ({exc})") from None
    if isinstance(head, dict) and head.get("format") == FORMAT:
        return load_model(path)
    return read_study_model(path, participant=participant)
