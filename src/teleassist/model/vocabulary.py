"""Interface actions Φ, task actions A and modes, and the true control mapping f between them.

An interface declares Φ in a canonical order, which is also the tie-break
order of every argmax. A task declares A and its modes. A
:class:`ControlMapping` is f for one (interface, task) pair: f(mode, a) = φ,
and its inverse. Nothing here is specific to sip-and-puff; the well-known
vocabularies at the bottom are data.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np


class UnknownLabel(ValueError):
    """A label that is not in the vocabulary it was looked up in; the message lists the valid ones."""


def _index(items: tuple[str, ...], label: str, what: str, owner: str) -> int:
    try:
        return items.index(label)
    except ValueError:
        raise UnknownLabel(f"unknown {what} {label!r} for {owner}; expected one of {', '.join(items)}") from None


@dataclass(frozen=True)
class InterfaceSpec:
    """The interface-level actions Φ of one interface type, in canonical order."""

    name: str
    actions: tuple[str, ...]

    def __post_init__(self) -> None:
        if len(set(self.actions)) != len(self.actions) or not self.actions:
            raise ValueError(f"interface {self.name!r}: actions must be non-empty and distinct")

    def index(self, label: str) -> int:
        """Position of ``label`` in Φ; :class:`UnknownLabel` names the valid labels."""
        return _index(self.actions, label, "interface action", f"interface {self.name!r}")

    def __len__(self) -> int:
        return len(self.actions)


@dataclass(frozen=True)
class TaskSpec:
    """The task-level actions A and the control modes of one task."""

    name: str
    actions: tuple[str, ...]
    modes: tuple[str, ...]

    def action_index(self, action: str) -> int:
        return _index(self.actions, action, "task action", f"task {self.name!r}")

    def mode_index(self, mode: str) -> int:
        return _index(self.modes, mode, "mode", f"task {self.name!r}")


@dataclass(frozen=True)
class ControlMapping:
    """The true mapping f: (mode, a) → φ for an interface and a task, with its inverse.

    ``table[mode][action]`` is an interface action. ``phi_of[m, a]`` and
    ``action_of[m, φ]`` (−1 where φ maps to no action in mode m) are the same
    mapping as integer arrays for vectorised code.
    """

    interface: InterfaceSpec
    task: TaskSpec
    table: Mapping[str, Mapping[str, str]]
    phi_of: np.ndarray = field(init=False, repr=False, compare=False)
    action_of: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if set(self.table) != set(self.task.modes):
            raise ValueError(f"mapping {self.interface.name}->{self.task.name}: modes {sorted(self.table)} != {sorted(self.task.modes)}")
        phi_of = np.empty((len(self.task.modes), len(self.task.actions)), dtype=np.int8)
        action_of = np.full((len(self.task.modes), len(self.interface.actions)), -1, dtype=np.int8)
        for m, mode in enumerate(self.task.modes):
            row = self.table[mode]
            if set(row) != set(self.task.actions):
                raise ValueError(f"mapping {self.interface.name}->{self.task.name}, mode {mode!r}: actions {sorted(row)} != {sorted(self.task.actions)}")
            for a, action in enumerate(self.task.actions):
                p = self.interface.index(row[action])
                if action_of[m, p] != -1:
                    raise ValueError(f"mapping {self.interface.name}->{self.task.name}, mode {mode!r}: {row[action]!r} maps two actions")
                phi_of[m, a] = p
                action_of[m, p] = a
        phi_of.setflags(write=False)
        action_of.setflags(write=False)
        object.__setattr__(self, "table", MappingProxyType({m: MappingProxyType(dict(r)) for m, r in self.table.items()}))
        object.__setattr__(self, "phi_of", phi_of)
        object.__setattr__(self, "action_of", action_of)

    def phi(self, mode: str, action: str) -> str:
        """f(mode, a): the interface action that performs ``action`` in ``mode``."""
        return self.interface.actions[self.phi_of[self.task.mode_index(mode), self.task.action_index(action)]]

    def action(self, mode: str, phi: str) -> str | None:
        """f⁻¹(mode, φ): the task action ``phi`` performs in ``mode``, or None."""
        a = int(self.action_of[self.task.mode_index(mode), self.interface.index(phi)])
        return None if a < 0 else self.task.actions[a]


# --- Well-known vocabularies -------------------------------------------------

SIP_AND_PUFF = InterfaceSpec("sip_and_puff", ("Hard Puff", "Hard Sip", "Soft Puff", "Soft Sip"))
"""Φ of a sip-and-puff, canonical order HP, HS, SP, SS (the 2020 study's order)."""

POINT_ROBOT = TaskSpec("point_robot", actions=("move_p", "move_n", "mode_r", "mode_l"), modes=("x", "y", "t"))
"""The paper's 3-DoF point robot: motion along the active mode, and cyclic mode switches x→y→t→x."""

SNP_POINT_ROBOT = ControlMapping(
    SIP_AND_PUFF,
    POINT_ROBOT,
    {
        "x": {"move_p": "Soft Puff", "move_n": "Soft Sip", "mode_r": "Hard Puff", "mode_l": "Hard Sip"},
        "y": {"move_p": "Soft Puff", "move_n": "Soft Sip", "mode_r": "Hard Puff", "mode_l": "Hard Sip"},
        "t": {"move_p": "Soft Sip", "move_n": "Soft Puff", "mode_r": "Hard Puff", "mode_l": "Hard Sip"},
    },
)
"""f for sip-and-puff on the point robot (domain notes §1); in mode t a soft sip turns counter-clockwise (+θ)."""
