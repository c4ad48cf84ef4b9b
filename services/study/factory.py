"""Building what the sessions of one interface share (:class:`~.core.Environment`) from ``[services.study]``."""

from __future__ import annotations

from dataclasses import replace

from teleassist.model.store import ModelStore, default_store
from teleassist.plugins import load_interface, standard_recipe
from teleassist.services.study.config import StudyConfig
from teleassist.services.study.core import Environment
from teleassist.services.study.questionnaires import SubmissionError
from teleassist.services.study.state import StateStore


def build_environment(config: StudyConfig, interface: str, *, bus_session: str = "") -> Environment:
    """The environment for one interface plugin; the recipe's sizes are overridden by the study's config."""
    loaded = load_interface(interface)
    task = next((t for t in loaded.tasks if t.name == config.task), None)
    if task is None:
        raise SubmissionError(
            f"interface {interface!r} does not support task {config.task!r}; it supports {', '.join(t.name for t in loaded.tasks)}"
        )
    mapping = loaded.default_mapping(task=task)
    recipe = loaded.calibration(task=task) or standard_recipe(mapping)
    recipe = replace(
        recipe,
        phase1_blocks=config.phase1_blocks,
        phase1_window_s=config.phase1_window_s,
        phase2_repeats=config.phase2_repeats,
        phase2_window_s=config.phase2_window_s or recipe.phase2_window_s,
        proficiency_l2=config.proficiency_l2,
    )
    keyboard = loaded.keyboard()
    bindings = tuple(dict(keyboard.bindings).items()) if keyboard is not None else ()
    return Environment(
        config, mapping, recipe, StateStore(config.state_dir), ModelStore(config.model_store or default_store()), bus_session, bindings
    )
