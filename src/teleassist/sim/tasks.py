"""The tasks a simulation study can run: how a grid's trials, factors, graph and episode columns are made for each.

``point_robot`` is the paper's task (its compilation lives with the grid,
:mod:`teleassist.sim.grid`); ``arm6`` is the 6-DoF reach-and-grasp arm
(:mod:`teleassist.task.arm6`), driven by any built-in interface through its
default mode set. The arm's trial factor is ``moving_axes`` (how many of
the six pose axes must move, crossed by default); which axes and which way
are drawn by the seeded trial generator, ``arm_trials`` per level. The
episode table keeps every column but the point robot's trial factors, which
the arm replaces with ``moving_axes`` and ``axes``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import pyarrow as pa

from teleassist.sim.table import EPISODE_SCHEMA
from teleassist.task.arm6 import ArmTrial, arm_trial_grid, build_arm_graph, default_mapping

if TYPE_CHECKING:
    from teleassist.sim.grid import Grid
    from teleassist.task.graph import TaskGraph

POINT_ROBOT_FACTORS = ("turns", "start_corner", "start_direction", "start_mode", "turn_corner", "goal_orientation")
"""The point robot's trial-factor columns of :data:`~teleassist.sim.table.EPISODE_SCHEMA`."""


@dataclass(frozen=True)
class SimTask:
    """One task a grid can name: its factors, the factor summaries are split by, its episode schema and how it compiles."""

    name: str
    factors: tuple[str, ...]
    """Trial factors (columns of the episode table); ``Grid.crossed`` picks among them."""
    by: str
    """The factor of the ``summary_by_<by>.csv`` table."""
    schema: pa.Schema
    compile: Callable[[Grid], tuple[list[Any], list[dict[str, object]], TaskGraph]]
    """grid → (trials, each trial's factor values, their stacked graph)."""
    interfaces: tuple[str, ...] | None
    """Interfaces (plugin names) the task has a default mapping for; None: every interface plugin whose ``tasks`` include it."""


def episode_schema(factors: list[pa.Field]) -> pa.Schema:
    """:data:`~teleassist.sim.table.EPISODE_SCHEMA` with the point robot's factor columns replaced by ``factors``."""
    fields = list(EPISODE_SCHEMA)
    at = EPISODE_SCHEMA.get_field_index(POINT_ROBOT_FACTORS[0])
    kept = [f for f in fields if f.name not in POINT_ROBOT_FACTORS]
    return pa.schema([*kept[:at], *factors, *kept[at:]], metadata=EPISODE_SCHEMA.metadata)


def arm_factors(trial: ArmTrial) -> dict[str, object]:
    return {"moving_axes": len(trial.moving), "axes": "+".join(trial.moving)}


def compile_arm(grid: Grid) -> tuple[list[ArmTrial], list[dict[str, object]], TaskGraph]:
    from teleassist.plugins import load_interface

    trials = arm_trial_grid(grid.moving_axes, grid.arm_trials, seed=grid.trial_seed)
    return trials, [arm_factors(t) for t in trials], build_arm_graph(trials, default_mapping(load_interface(grid.interface).spec))


ARM6_TASK = SimTask(
    name="arm6",
    factors=("moving_axes", "axes"),
    by="moving_axes",
    schema=episode_schema(
        [
            pa.field("moving_axes", pa.int8(), nullable=False, metadata={"doc": "pose axes the trial's goal differs on"}),
            pa.field("axes", pa.string(), nullable=False, metadata={"doc": "which axes, e.g. x+pitch"}),
        ]
    ),
    compile=compile_arm,
    interfaces=("sip_and_puff", "joystick", "head_array"),
)
