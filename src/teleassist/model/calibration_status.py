"""What a model's calibration rests on, for the study app, inference and `teleassist model show/list` to ask.

A model fitted from a few prompts with a population prior is marked
``calibration = "partial"`` in its metadata, and a model adapted online
records where it started from. :func:`calibration_status` reads both, so no
caller has to know the metadata's fields, and :func:`require_full` is the
one check a protocol that needs a full calibration makes.
"""

from __future__ import annotations

from dataclasses import dataclass

from teleassist.model.errors import ModelError
from teleassist.model.user_model import UserModel


@dataclass(frozen=True)
class CalibrationStatus:
    """The calibration a model rests on."""

    kind: str
    """``full`` or ``partial``."""
    prompts: dict[str, int]
    """Answered prompts per fitted p(φm | φi) row (empty when the model does not record them, e.g. an import)."""
    prior_members: int
    prior_strength: float
    """α of the prior on p(φm | φi) (0 without a prior)."""
    adapted_from: str
    """The model adaptation started from ("" when not adapted)."""
    updates: int

    @property
    def full(self) -> bool:
        return self.kind == "full"

    @property
    def adapted(self) -> bool:
        return bool(self.adapted_from)

    def line(self) -> str:
        """E.g. ``calibration: partial (prompts per command: Hard Puff 3, ...; prior of 2 models, α 7.5)``."""
        text = f"calibration: {self.kind}"
        details = []
        if self.prompts:
            details.append("prompts per command: " + ", ".join(f"{k} {v}" for k, v in self.prompts.items()))
        if self.prior_members:
            details.append(f"prior of {self.prior_members} model(s), α {self.prior_strength:.3g}")
        if details:
            text += f" ({'; '.join(details)})"
        if self.adapted:
            text += f"; adapted online from {self.adapted_from} ({self.updates} updates)"
        return text


def calibration_status(model: UserModel) -> CalibrationStatus:
    """The calibration ``model`` rests on, from its metadata."""
    meta = model.metadata
    rows = model.mapping.interface.actions
    return CalibrationStatus(
        kind=meta.calibration,
        prompts={r: meta.prompts[r] for r in rows if r in meta.prompts},
        prior_members=len(meta.prior.members) if meta.prior else 0,
        prior_strength=meta.prior.strength_um if meta.prior else 0.0,
        adapted_from=meta.adaptation.adapted_from if meta.adaptation else "",
        updates=meta.adaptation.updates if meta.adaptation else 0,
    )


def require_full(model: UserModel) -> None:
    """Raise :class:`ModelError` when ``model`` is not a full calibration (a protocol that needs one asks this)."""
    status = calibration_status(model)
    if not status.full:
        raise ModelError(f"model {model.ref or model.participant} is not a full calibration: {status.line()}")
