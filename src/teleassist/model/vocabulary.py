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

NO_COMMAND = -1
"""The one "no command" convention of every index array over Φ or over measured labels (assistance outputs,
held robot inputs, episode traces): -1. A table that needs a column for it (the task graph's
``next_state_by_phi``) maps it through an adapter (:meth:`teleassist.task.graph.TaskGraph.columns`),
never by reading index -1 of an array."""


class UnknownLabel(ValueError):
    """A label that is not in the vocabulary it was looked up in; the message lists the valid ones."""


def _index(items: tuple[str, ...], label: str, what: str, owner: str) -> int:
    try:
        return items.index(label)
    except ValueError:
        raise UnknownLabel(f"unknown {what} {label!r} for {owner}; expected one of {', '.join(items)}") from None


@dataclass(frozen=True)
class InterfaceSpec:
    """The interface-level actions Φ of one interface type, in canonical order.

    ``channels`` names the physical channel of each action (sip-and-puff:
    ``puff`` or ``sip``), so a safety rule such as "never correct across
    sip/puff polarity" is a property the interface declares rather than code
    that knows about sip-and-puff; empty means one channel for all actions.
    ``deadbands`` lists measured-only labels that carry no command, each with
    the action it is merged into when a distortion model is fitted with
    deadband samples counted as that action (the 2020 study merged them into
    Hard); a fitted model may also keep them as measured classes of their own.
    """

    name: str
    actions: tuple[str, ...]
    channels: tuple[str, ...] = ()
    deadbands: tuple[tuple[str, str], ...] = ()

    def __post_init__(self) -> None:
        if len(set(self.actions)) != len(self.actions) or not self.actions:
            raise ValueError(f"interface {self.name!r}: actions must be non-empty and distinct")
        if self.channels and len(self.channels) != len(self.actions):
            raise ValueError(f"interface {self.name!r}: {len(self.channels)} channels for {len(self.actions)} actions")
        for label, merged_into in self.deadbands:
            if label in self.actions or merged_into not in self.actions:
                raise ValueError(f"interface {self.name!r}: deadband {label!r} must be a new label merged into one of its actions")

    def index(self, label: str) -> int:
        """Position of ``label`` in Φ; :class:`UnknownLabel` names the valid labels."""
        return _index(self.actions, label, "interface action", f"interface {self.name!r}")

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def deadband_labels(self) -> tuple[str, ...]:
        """The measured-only labels, in declaration order."""
        return tuple(label for label, _ in self.deadbands)

    def merged_action(self, label: str) -> str:
        """The action a measured label counts as when deadbands are merged: itself for an action of Φ."""
        if label in self.actions:
            return label
        for deadband, merged_into in self.deadbands:
            if deadband == label:
                return merged_into
        raise UnknownLabel(
            f"unknown measured label {label!r} for interface {self.name!r}; expected one of {', '.join(self.actions + self.deadband_labels)}"
        )

    def channel(self, label: str) -> str:
        """The physical channel of an action or deadband label ("" when the interface declares none)."""
        if not self.channels:
            return ""
        return self.channels[self.index(self.merged_action(label))]


@dataclass(frozen=True)
class TaskSpec:
    """The task-level actions A and the control modes of one task.

    ``mode_switches`` names the actions that change the mode rather than move
    the robot, so a safety rule such as "never turn a motion command into a
    mode switch" can be stated for any task.
    """

    name: str
    actions: tuple[str, ...]
    modes: tuple[str, ...]
    mode_switches: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if not set(self.mode_switches) <= set(self.actions):
            raise ValueError(f"task {self.name!r}: mode switches {self.mode_switches} are not all task actions")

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
                raise ValueError(
                    f"mapping {self.interface.name}->{self.task.name}, mode {mode!r}: actions {sorted(row)} != {sorted(self.task.actions)}"
                )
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

SIP_AND_PUFF = InterfaceSpec(
    "sip_and_puff",
    ("Hard Puff", "Hard Sip", "Soft Puff", "Soft Sip"),
    channels=("puff", "sip", "puff", "sip"),
    deadbands=(("Soft-Hard Puff Deadband", "Hard Puff"), ("Soft-Hard Sip Deadband", "Hard Sip")),
)
"""Φ of a sip-and-puff, canonical order HP, HS, SP, SS (the 2020 study's order), with its two deadbands."""

POINT_ROBOT = TaskSpec(
    "point_robot", actions=("move_p", "move_n", "mode_r", "mode_l"), modes=("x", "y", "t"), mode_switches=("mode_r", "mode_l")
)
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


KNOWN_MAPPINGS: Mapping[tuple[str, str], ControlMapping] = MappingProxyType({(SIP_AND_PUFF.name, POINT_ROBOT.name): SNP_POINT_ROBOT})
"""The well-known (interface, task) pairs, for files that name them."""


def mapping_for(interface: str, task: str, *, extra: Mapping[tuple[str, str], ControlMapping] | None = None) -> ControlMapping:
    """The control mapping for an (interface, task) pair named in a file; ``extra`` adds pairs from installed plugins."""
    known = {**KNOWN_MAPPINGS, **(extra or {})}
    try:
        return known[(interface, task)]
    except KeyError:
        pairs = ", ".join(f"{i}/{t}" for i, t in sorted(known))
        raise UnknownLabel(f"no control mapping for interface {interface!r} and task {task!r}; known pairs: {pairs}") from None
