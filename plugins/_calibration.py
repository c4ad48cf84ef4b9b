"""Calibration recipes: which prompts phase 1 (p(φi|a)) and phase 2 (p(φm|φi)) show.

A recipe is data. Its :meth:`CalibrationRecipe.prompts` turns it into the
:class:`~teleassist.schemas.CalibrationPrompt` messages a calibration runner
publishes, block by block, shuffled with a seed so a session can be repeated.
The defaults are the 2020 study's protocol (domain notes §6): phase 1 shows
every (mode, action) once per block, 6 blocks, 5 s to answer with keys 1-4;
phase 2 asks for every command 15 times, 5 s each, re-queueing unanswered
prompts.
"""

from __future__ import annotations

import random
from collections.abc import Mapping
from dataclasses import dataclass, field

from teleassist.model.vocabulary import ControlMapping
from teleassist.schemas import CalibrationPrompt


@dataclass(frozen=True)
class Phase1Item:
    """One picture of phase 1: the task action ``action`` in ``mode``, described by ``text``."""

    mode: str
    action: str
    text: str


@dataclass(frozen=True)
class CalibrationRecipe:
    """The prompts of both calibration phases for one interface on one task."""

    mapping: ControlMapping
    phase1: tuple[Phase1Item, ...]
    keys: Mapping[str, str]
    """Phase-1 answer keys → interface action (the study's 1-4 = HP, HS, SP, SS)."""
    phase2_targets: tuple[str, ...]
    phase1_blocks: int = 6
    phase1_window_s: float = 5.0
    phase2_repeats: int = 15
    phase2_window_s: float = 5.0
    requeue_unanswered: bool = True
    """Phase 2 asks an unanswered prompt again (at most the study's ``phase2_max_requeues`` times); False drops it."""
    proficiency_l2: float = 0.22
    """Phase 1 repeats until the fitted rows are within this L2 distance of the true one-hot."""
    notes: str = field(default="")

    def __post_init__(self) -> None:
        spec, task = self.mapping.interface, self.mapping.task
        for item in self.phase1:
            task.mode_index(item.mode)
            task.action_index(item.action)
        for phi in (*self.keys.values(), *self.phase2_targets):
            spec.index(phi)
        if self.phase1_blocks < 1 or self.phase2_repeats < 1 or self.phase1_window_s <= 0 or self.phase2_window_s <= 0:
            raise ValueError("calibration recipe: blocks, repeats and windows must be positive")

    def prompts(self, *, phase: int, participant: str, interface: str, seed: int = 0, first_id: int = 0) -> list[CalibrationPrompt]:
        """Every prompt of one phase in presentation order: each block shuffled with ``seed``."""
        rng = random.Random(seed)
        out: list[CalibrationPrompt] = []
        if phase == 1:
            for block in range(self.phase1_blocks):
                items = list(self.phase1)
                rng.shuffle(items)
                for it in items:
                    out.append(
                        CalibrationPrompt(
                            participant=participant,
                            interface=interface,
                            phase=1,
                            block=block,
                            prompt_id=first_id + len(out),
                            target=it.action,
                            mode=it.mode,
                            window_s=self.phase1_window_s,
                        )
                    )
        elif phase == 2:
            targets = [t for t in self.phase2_targets for _ in range(self.phase2_repeats)]
            rng.shuffle(targets)
            per_block = len(self.phase2_targets)
            for i, target in enumerate(targets):
                out.append(
                    CalibrationPrompt(
                        participant=participant,
                        interface=interface,
                        phase=2,
                        block=i // per_block,
                        prompt_id=first_id + i,
                        target=target,
                        window_s=self.phase2_window_s,
                    )
                )
        else:
            raise ValueError(f"calibration phase must be 1 or 2, got {phase}")
        return out


def standard_recipe(
    mapping: ControlMapping, *, describe: Mapping[tuple[str, str], str] | None = None, **options: object
) -> CalibrationRecipe:
    """The study's protocol for any (interface, task): every (mode, action) in phase 1, every φ in phase 2, keys 1…|Φ|."""
    task, spec = mapping.task, mapping.interface
    describe = describe or {}
    items = tuple(Phase1Item(m, a, describe.get((m, a), f"{a} in mode {m}")) for m in task.modes for a in task.actions)
    keys = {str(i + 1): phi for i, phi in enumerate(spec.actions)} if len(spec) <= 9 else {}
    return CalibrationRecipe(mapping=mapping, phase1=items, keys=keys, phase2_targets=spec.actions, **options)  # type: ignore[arg-type]
