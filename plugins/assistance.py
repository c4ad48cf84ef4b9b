"""Assistance plugins: the built-in policies ``none``, ``filter`` and ``corrective``, and the loader by name.

A policy is any object that satisfies :class:`AssistancePolicy` (optionally
:class:`ArrayPolicy`), registered under the entry-point group
``teleassist.assistance``; the built-ins register there too, in teleassist's
own ``pyproject.toml``::

    [project.entry-points."teleassist.assistance"]
    corrective = "teleassist.plugins.assistance:CORRECTIVE"

The host tabulates a policy's decisions when a model is bound (see
:mod:`teleassist.model.assistance`), so ``decide`` must be pure. Reasons are
sentences: they reach the experimenter's console and the lake as they are.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from typing import Literal

import numpy as np

from teleassist.errors import PluginError
from teleassist.model.assistance import (
    CORRECTED,
    DEFAULT_EPSILON,
    FILTERED,
    NO_COMMAND,
    OUTCOMES,
    PASSED,
    ArrayPolicy,
    AssistancePolicy,
    Verdict,
    gate,
    gate_arrays,
)
from teleassist.model.inference import Inference

GROUP = "teleassist.assistance"
"""Entry-point group of assistance policies."""

__all__ = [
    "CORRECTED",
    "CORRECTIVE",
    "DEFAULT_EPSILON",
    "FILTER",
    "FILTERED",
    "GROUP",
    "NONE",
    "NO_COMMAND",
    "OUTCOMES",
    "PASSED",
    "ArrayPolicy",
    "AssistancePolicy",
    "GatedPolicy",
    "Inference",
    "Verdict",
    "gate",
    "gate_arrays",
    "installed_policies",
    "load_policy",
]


@dataclass(frozen=True)
class GatedPolicy:
    """Algorithm 2: when φ_inferred ≠ φm and H <= ε, ``pass`` it anyway, ``block`` it (filter) or ``replace`` it by φ_inferred (corrective)."""

    name: str
    summary: str
    action: Literal["pass", "block", "replace"]

    @property
    def uses_inference(self) -> bool:
        return self.action != "pass"

    def decide(self, inference: Inference, *, epsilon: float) -> Verdict:
        if self.action == "pass":
            return Verdict("passed", inference.measured, "no assistance: passed as measured")
        intervene, why = gate(inference, epsilon)
        if not intervene:
            return Verdict("passed", inference.measured, f"{why}: passed")
        if self.action == "block":
            return Verdict("filtered", "", f"{why}: blocked")
        return Verdict("corrected", inference.inferred, f"{why}: corrected to {inference.inferred}")

    def decide_arrays(
        self, measured: np.ndarray, inferred: np.ndarray, entropy: np.ndarray, evidence: np.ndarray, *, epsilon: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        if self.action == "pass":
            return np.full(measured.shape, PASSED, np.int8), measured
        intervene = gate_arrays(measured, inferred, entropy, evidence, epsilon)
        if self.action == "block":
            return np.where(intervene, FILTERED, PASSED).astype(np.int8), np.where(intervene, NO_COMMAND, measured)
        return np.where(intervene, CORRECTED, PASSED).astype(np.int8), np.where(intervene, inferred, measured)


NONE = GatedPolicy("none", "no assistance: every measured action passes unchanged", "pass")
FILTER = GatedPolicy("filter", "filtering autonomy: block a measured action inferred to be unintended (Algorithm 2)", "block")
CORRECTIVE = GatedPolicy(
    "corrective", "corrective autonomy: replace a measured action inferred to be unintended by the inferred one (Algorithm 2)", "replace"
)


def installed_policies() -> dict[str, EntryPoint]:
    """The installed assistance plugins by name (allowed or not; :func:`teleassist.plugins.available` applies the allow-list)."""
    return {ep.name: ep for ep in sorted(entry_points(group=GROUP), key=lambda e: e.name)}


def load_policy(name: str) -> AssistancePolicy:
    """The installed policy called ``name``, through the same door as every plugin, then validated.

    The generic registry applies the ``TELEASSIST_PLUGINS`` allow-list, refuses a
    name registered by two packages, suggests the closest name for a typo and
    names a plugin that fails to import; :func:`validate_policy` then checks the
    contract.
    """
    from teleassist.plugins._registry import load_plugin_object

    info, policy = load_plugin_object("assistance", name)
    return validate_policy(policy, f"{name!r} ({info.package} {info.version}, {info.value})")


def validate_policy(policy: object, where: str) -> AssistancePolicy:
    """Check an object against :class:`AssistancePolicy`, naming what is missing."""
    missing = [attr for attr in ("name", "summary", "uses_inference") if not hasattr(policy, attr)]
    if missing or not callable(getattr(policy, "decide", None)):
        missing += [] if callable(getattr(policy, "decide", None)) else ["decide()"]
        raise PluginError(f"assistance policy {where} is not an AssistancePolicy: missing {', '.join(missing)}")
    if not isinstance(policy.name, str) or not isinstance(policy.uses_inference, bool):  # type: ignore[attr-defined]
        raise PluginError(f"assistance policy {where}: 'name' must be a str and 'uses_inference' a bool")
    return policy  # type: ignore[return-value]
