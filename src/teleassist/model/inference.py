"""Inference of the intended action from a measured one (paper eq. 1-6), in both forms, on precomputed tables.

*Known-goal form* (the 2020 study): the task supplies the optimal action a*,
and p(φi | φm) ∝ p(φm | φi) · p(φi | a*, mode); φ_inferred = argmax φi.

*Full form* (paper eq. 6): p(a | φm) = η Σ_s p(a|s) p(s) Σ_φi p(φm|φi) p(φi|a),
with the prior p(a) = Σ_s p(a|s) p(s) supplied by the caller (see
:func:`action_prior` and :func:`softmax`); a_inferred = argmax a and
φ_inferred = f(mode, a_inferred).

Everything a decision needs is computed once, when the tables are built: the
likelihood p(φm | a, mode), and for the known-goal form the argmax and the
normalised entropy of the posterior for every (mode, a*, φm). A known-goal
inference is then a table lookup, and the batch API is numpy fancy indexing
over arrays of indices. Tables hold K models stacked on a leading axis, so a
simulation with one model per configuration runs every episode step of every
configuration as one lookup.

Conventions: argmax ties go to the first label in canonical order
(``numpy.argmax`` returns the first maximum). Entropy is normalised:
H = -Σ p log2(p + tiny) / log2 n, with n the number of outcomes. A
measurement the model deems impossible (zero evidence) gets the uniform
posterior, H = 1, ``evidence == 0`` and φ_inferred = φm (when φm is in Φ):
there is nothing to infer from, so the measurement stands and policies never
intervene on it.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Literal, NamedTuple

import numpy as np

from teleassist.model.user_model import UserModel
from teleassist.model.vocabulary import ControlMapping, UnknownLabel
from teleassist.schemas import InferenceResult

TINY = float(np.finfo(np.float64).tiny)
"""Added to p inside the logarithm so that 0 · log 0 counts as 0."""

Form = Literal["known_goal", "full", "interface"]

_CHUNK = 8192
"""Models per chunk when building tables for large stacks (bounds the temporary joint array)."""


def normalized_entropy(p: np.ndarray, axis: int = -1) -> np.ndarray:
    """-Σ p log2(p + tiny) / log2 n along ``axis`` (0 when n == 1)."""
    p = np.asarray(p, dtype=np.float64)
    n = p.shape[axis]
    if n < 2:
        return np.zeros(np.delete(p.shape, axis % p.ndim))
    return -(p * np.log2(p + TINY)).sum(axis=axis) / math.log2(n)


def softmax(values: np.ndarray, beta: float = 1.0, axis: int = -1) -> np.ndarray:
    """p(a | s) ∝ exp(β · value(s, a)): a Boltzmann-rational control policy over action values."""
    z = beta * np.asarray(values, dtype=np.float64)
    z = z - z.max(axis=axis, keepdims=True)
    e = np.exp(z)
    return e / e.sum(axis=axis, keepdims=True)


def action_prior(p_a_given_s: np.ndarray, p_s: np.ndarray) -> np.ndarray:
    """p(a) = Σ_s p(a | s) p(s) (paper eq. 5); ``p_a_given_s`` is (S, A) and ``p_s`` is (S,), or batched (n, S, A) and (n, S)."""
    p_a_given_s = np.asarray(p_a_given_s, dtype=np.float64)
    p_s = np.asarray(p_s, dtype=np.float64)
    return np.einsum("...sa,...s->...a", p_a_given_s, p_s)


def encode(labels: Iterable[str], vocabulary: Sequence[str], what: str = "label") -> np.ndarray:
    """Indices of ``labels`` in ``vocabulary`` as an int array; an unknown label raises :class:`UnknownLabel` naming it."""
    index = {label: i for i, label in enumerate(vocabulary)}
    try:
        return np.fromiter((index[label] for label in labels), dtype=np.intp)
    except KeyError as exc:
        raise UnknownLabel(f"unknown {what} {exc.args[0]!r}; expected one of {', '.join(vocabulary)}") from None


@dataclass(frozen=True, slots=True)
class Inference:
    """One inference and everything needed to explain it."""

    form: Form
    mode: str
    measured: str
    """φm."""
    inferred: str
    """φ_inferred."""
    entropy: float
    """Normalised entropy of the posterior (over Φ in the known-goal form, over A in the full form)."""
    labels: tuple[str, ...]
    """Φ in canonical order."""
    posterior: tuple[float, ...]
    """p(φi | φm) over ``labels`` (full form: p(a | φm) pushed through f)."""
    evidence: float
    """p(φm | a*, mode) (full form: Σ_a p(a) p(φm | a, mode)); 0 means the model deems φm impossible."""
    optimal_action: str | None = None
    """a*, in the known-goal form."""
    inferred_action: str | None = None
    """The task action of φ_inferred in this mode (full form: a_inferred)."""
    measured_action: str | None = None
    """The task action φm performs in this mode, or None (a deadband, or an action unmapped in this mode)."""
    action_posterior: tuple[float, ...] = ()
    """Full form: p(a | φm) over the task actions."""
    model: str = ""
    """Store id of the user model used."""

    def to_message(self, *, interface: str, event_id: int = 0, measured_seq: int = 0, **header: object) -> InferenceResult:
        """The bus message for this inference; ``header`` sets :class:`~teleassist.schemas.Header` fields."""
        return InferenceResult(
            **header,  # type: ignore[arg-type]
            interface=interface,
            event_id=event_id,
            measured_seq=measured_seq,
            evidence=min(1.0, max(0.0, self.evidence)),
            measured=self.measured,
            inferred=self.inferred,
            labels=list(self.labels),
            posterior=[min(1.0, max(0.0, p)) for p in self.posterior],
            entropy=min(1.0, max(0.0, self.entropy)),
            mode=self.mode,
            optimal_action=self.optimal_action or "",
            form=self.form,
            model=self.model,
        )


class KnownGoalBatch(NamedTuple):
    """Known-goal inferences for n lanes: index arrays into Φ, entropies and evidences."""

    inferred: np.ndarray
    entropy: np.ndarray
    evidence: np.ndarray


class FullBatch(NamedTuple):
    """Full-form inferences for n lanes."""

    posterior: np.ndarray
    """(n, A): p(a | φm)."""
    action: np.ndarray
    """a_inferred, index into A."""
    inferred: np.ndarray
    """φ_inferred = f(mode, a_inferred), index into Φ."""
    entropy: np.ndarray
    """Normalised entropy of p(a | φm) over A."""
    evidence: np.ndarray


class InferenceTables:
    """The inference of K user models that share one control mapping and one set of measured labels.

    Arrays, with K models, M modes, A task actions, I = |Φ| intended and J
    measured labels (J >= I; the first I are Φ):

    - ``p_ui_given_a`` (K, M, A, I) and ``p_um_given_ui`` (K, I, J): the models;
    - ``likelihood`` (K, M, A, J): p(φm | a, mode) = Σ_φi p(φm|φi) p(φi|a, mode);
    - ``inferred`` (K, M, A, J) int8 and ``entropy`` (K, M, A, J): the known-goal
      argmax and normalised entropy for every (mode, a*, φm).
    """

    def __init__(
        self,
        mapping: ControlMapping,
        p_ui_given_a: np.ndarray,
        p_um_given_ui: np.ndarray,
        measured_labels: tuple[str, ...] = (),
        refs: Sequence[str] = (),
    ) -> None:
        ui = np.asarray(p_ui_given_a, dtype=np.float64)
        um = np.asarray(p_um_given_ui, dtype=np.float64)
        if ui.ndim == 3:
            ui = ui[None]
        if um.ndim == 2:
            um = um[None]
        K, M, A, n_phi = ui.shape
        if um.shape[:2] != (K, n_phi) or (len(mapping.task.modes), len(mapping.task.actions), len(mapping.interface.actions)) != (
            M,
            A,
            n_phi,
        ):
            raise ValueError(f"inference tables: shapes {ui.shape} and {um.shape} do not fit {mapping.interface.name}/{mapping.task.name}")
        self.mapping = mapping
        self.labels = mapping.interface.actions
        self.measured_labels = measured_labels or self.labels
        if len(self.measured_labels) != um.shape[2]:
            raise ValueError(f"inference tables: {len(self.measured_labels)} measured labels for {um.shape[2]} columns")
        self.refs = tuple(refs) or ("",) * K
        self.p_ui_given_a, self.p_um_given_ui = ui, um
        J = um.shape[2]
        self.likelihood = np.empty((K, M, A, J))
        self.inferred = np.empty((K, M, A, J), dtype=np.int8)
        self.entropy = np.empty((K, M, A, J))
        fallback = np.where(np.arange(J) < n_phi, np.arange(J), 0).astype(np.int8)
        for lo in range(0, K, _CHUNK):
            hi = min(K, lo + _CHUNK)
            joint = ui[lo:hi, :, :, None, :] * np.swapaxes(um[lo:hi], 1, 2)[:, None, None, :, :]  # (k, M, A, J, I)
            evidence = joint.sum(axis=-1)
            impossible = evidence <= 0.0
            posterior = np.where(impossible[..., None], 1.0 / n_phi, joint / np.where(impossible, 1.0, evidence)[..., None])
            self.likelihood[lo:hi] = evidence
            self.inferred[lo:hi] = np.where(impossible, fallback, np.argmax(posterior, axis=-1))
            self.entropy[lo:hi] = normalized_entropy(posterior)
        for a in (self.likelihood, self.inferred, self.entropy):
            a.setflags(write=False)
        self._inferences: dict[tuple[int, int, int, int], Inference] = {}

    @classmethod
    def from_model(cls, model: UserModel) -> InferenceTables:
        return cls(model.mapping, model.p_ui_given_a, model.p_um_given_ui, model.measured_labels, (model.ref,))

    @classmethod
    def from_models(cls, models: Sequence[UserModel]) -> InferenceTables:
        """Stack models of one mapping and one set of measured labels; model k is lane value k of ``model=`` arrays."""
        if not models:
            raise ValueError("inference tables: no models to stack")
        first = models[0]
        for m in models[1:]:
            if m.mapping != first.mapping or m.measured_labels != first.measured_labels:
                raise ValueError(
                    f"inference tables: model {m.participant!r} does not share the mapping and measured labels of {first.participant!r}"
                )
        return cls(
            first.mapping,
            np.stack([m.p_ui_given_a for m in models]),
            np.stack([m.p_um_given_ui for m in models]),
            first.measured_labels,
            [m.ref for m in models],
        )

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """(K, M, A, J)."""
        return self.inferred.shape  # type: ignore[return-value]

    # --- label lookups ------------------------------------------------------

    def mode_index(self, mode: str) -> int:
        return self.mapping.task.mode_index(mode)

    def action_index(self, action: str) -> int:
        return self.mapping.task.action_index(action)

    def measured_index(self, label: str) -> int:
        try:
            return self.measured_labels.index(label)
        except ValueError:
            raise UnknownLabel(
                f"unknown measured label {label!r} for this model; expected one of {', '.join(self.measured_labels)}"
            ) from None

    # --- known-goal form ----------------------------------------------------

    def posterior(self, mode: int, optimal_action: int, measured: int, model: int = 0) -> np.ndarray:
        """p(φi | φm, a*, mode) over Φ (uniform when the evidence is 0)."""
        w = self.p_ui_given_a[model, mode, optimal_action] * self.p_um_given_ui[model, :, measured]
        total = w.sum()
        return w / total if total > 0 else np.full(len(self.labels), 1.0 / len(self.labels))

    def known_goal_at(self, mode: int, optimal_action: int, measured: int, model: int = 0) -> Inference:
        """The known-goal inference for indices (cached: every (mode, a*, φm) is built once)."""
        key = (model, mode, optimal_action, measured)
        hit = self._inferences.get(key)
        if hit is None:
            task = self.mapping.task
            inferred = int(self.inferred[key])
            hit = Inference(
                form="known_goal",
                mode=task.modes[mode],
                measured=self.measured_labels[measured],
                inferred=self.labels[inferred],
                entropy=float(self.entropy[key]),
                labels=self.labels,
                posterior=tuple(self.posterior(mode, optimal_action, measured, model).tolist()),
                evidence=float(self.likelihood[key]),
                optimal_action=task.actions[optimal_action],
                inferred_action=self._action_of(mode, inferred),
                measured_action=self._action_of(mode, measured),
                model=self.refs[model],
            )
            self._inferences[key] = hit
        return hit

    def known_goal(self, mode: str, optimal_action: str, measured: str, model: int = 0) -> Inference:
        """The study's form: p(φi | φm) ∝ p(φm | φi) p(φi | a*, mode), by label."""
        return self.known_goal_at(self.mode_index(mode), self.action_index(optimal_action), self.measured_index(measured), model)

    def known_goal_batch(
        self, mode: np.ndarray, optimal_action: np.ndarray, measured: np.ndarray, model: np.ndarray | None = None
    ) -> KnownGoalBatch:
        """Known-goal inferences for n lanes of indices (``model`` selects the stacked model per lane; default model 0)."""
        optimal_action = np.asarray(optimal_action)
        if optimal_action.size and optimal_action.min() < 0:
            raise ValueError("known-goal inference needs an optimal action in every lane (got a negative index)")
        flat = self.flat_index(mode, optimal_action, measured, model)
        return KnownGoalBatch(self.inferred.reshape(-1)[flat], self.entropy.reshape(-1)[flat], self.likelihood.reshape(-1)[flat])

    def flat_index(
        self, mode: np.ndarray, action: np.ndarray, measured: np.ndarray, model: np.ndarray | None = None, actions: int | None = None
    ) -> np.ndarray:
        """Index into the flattened (K, M, A, J) tables (``actions`` overrides A for tables with extra action slots).

        Every index is bounds-checked on its own axis: an out-of-range one raises
        ValueError naming it, instead of silently reading a neighbouring cell.
        """
        K, M, A, J = self.shape
        A = actions or A
        axes = (0 if model is None else model, mode, action, measured)
        try:
            return np.ravel_multi_index(tuple(np.asarray(x, dtype=np.intp) for x in axes), (K, M, A, J))
        except ValueError:
            for name, x, n in zip(("model", "mode", "optimal action", "measured label"), axes, (K, M, A, J)):
                x = np.asarray(x)
                if x.size and (x.min() < 0 or x.max() >= n):
                    bad = x[(x < 0) | (x >= n)].flat[0]
                    raise ValueError(f"{name} index {int(bad)} is outside 0 … {n - 1} of these tables") from None
            raise

    # --- full form (paper eq. 6) ---------------------------------------------

    def full(self, mode: str, measured: str, prior: Sequence[float] | np.ndarray, model: int = 0) -> Inference:
        """p(a | φm) ∝ p(a) Σ_φi p(φm|φi) p(φi|a, mode), with p(a) = Σ_s p(a|s) p(s) given as ``prior`` over A."""
        m, j = self.mode_index(mode), self.measured_index(measured)
        prior = np.asarray(prior, dtype=np.float64)
        task = self.mapping.task
        if prior.shape != (len(task.actions),) or not np.all(np.isfinite(prior)) or prior.min() < 0:
            raise ValueError(f"full-form prior must be {len(task.actions)} finite non-negative weights over {', '.join(task.actions)}")
        w = prior * self.likelihood[model, m, :, j]
        evidence = float(w.sum())
        if evidence > 0:
            posterior = w / evidence
            a = int(np.argmax(posterior))
            inferred = int(self.mapping.phi_of[m, a])
        else:
            posterior = np.full(len(w), 1.0 / len(w))
            a, inferred = self._measurement_stands(m, j)
        pushed = np.bincount(self.mapping.phi_of[m], weights=posterior, minlength=len(self.labels))
        return Inference(
            form="full",
            mode=mode,
            measured=measured,
            inferred=self.labels[inferred],
            entropy=float(normalized_entropy(posterior)),
            labels=self.labels,
            posterior=tuple(pushed.tolist()),
            evidence=evidence,
            inferred_action=task.actions[a],
            measured_action=self._action_of(m, j),
            action_posterior=tuple(posterior.tolist()),
            model=self.refs[model],
        )

    def full_batch(self, mode: np.ndarray, measured: np.ndarray, prior: np.ndarray, model: np.ndarray | None = None) -> FullBatch:
        """Full-form inferences for n lanes; ``prior`` is (n, A) or one (A,) row for all lanes."""
        mode, measured, prior = np.asarray(mode, dtype=np.intp), np.asarray(measured, dtype=np.intp), np.asarray(prior, dtype=np.float64)
        k = np.zeros_like(mode) if model is None else np.asarray(model, dtype=np.intp)
        lik = self.likelihood[k, mode, :, measured]  # (n, A)
        w = prior * lik
        evidence = w.sum(axis=-1)
        impossible = evidence <= 0.0
        A = lik.shape[-1]
        posterior = np.where(impossible[:, None], 1.0 / A, w / np.where(impossible, 1.0, evidence)[:, None])
        action = np.argmax(posterior, axis=-1)
        inferred = self.mapping.phi_of[mode, action].astype(np.intp)
        for lane in np.flatnonzero(impossible):  # rare: the measurement stands
            action[lane], inferred[lane] = self._measurement_stands(int(mode[lane]), int(measured[lane]))
        return FullBatch(posterior, action, inferred, normalized_entropy(posterior), evidence)

    def _measurement_stands(self, mode: int, measured: int) -> tuple[int, int]:
        """(a, φ_inferred) for zero evidence: φm itself and its action, when φm is an action of Φ mapped in this mode."""
        if measured < len(self.labels) and self.mapping.action_of[mode, measured] >= 0:
            return int(self.mapping.action_of[mode, measured]), measured
        return 0, int(self.mapping.phi_of[mode, 0])

    def _action_of(self, mode: int, label: int) -> str | None:
        if label >= len(self.labels):
            return None
        a = int(self.mapping.action_of[mode, label])
        return None if a < 0 else self.mapping.task.actions[a]
