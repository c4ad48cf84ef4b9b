"""The episode table: one row per episode with every factor, its identity (seed, chunk, episode index) and its outcome.

Built with pyarrow only, so worker processes stay light. See
:mod:`teleassist.sim.study` for the folder a run writes.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from teleassist.lake.layout import write_atomic

if TYPE_CHECKING:
    from teleassist.sim.grid import Design
    from teleassist.sim.runner import Chunk
    from teleassist.synthetic.episodes import EpisodeBatch

EPISODES_DIR = "episodes"

EPISODE_SCHEMA = pa.schema(
    [
        pa.field("assistance", pa.string(), nullable=False, metadata={"doc": "assistance policy (plugin name)"}),
        pa.field("noise", pa.string(), nullable=False, metadata={"doc": "noise definition of both distributions"}),
        pa.field("noise_ui_a", pa.float64(), nullable=False, metadata={"doc": "noise level in p(phi_i|a), the internal model"}),
        pa.field("noise_um_ui", pa.float64(), nullable=False, metadata={"doc": "noise level in p(phi_m|phi_i), the input distortion"}),
        pa.field("epsilon", pa.float64(), nullable=False, metadata={"doc": "entropy threshold (normalised entropy)"}),
        pa.field("turns", pa.int8(), nullable=False),
        pa.field("start_corner", pa.string(), nullable=False),
        pa.field("start_direction", pa.string(), nullable=False),
        pa.field("start_mode", pa.string(), nullable=False),
        pa.field("turn_corner", pa.int8(), nullable=False, metadata={"doc": "waypoint index where the robot rotates"}),
        pa.field("goal_orientation", pa.float64(), nullable=False, metadata={"doc": "radians"}),
        pa.field("trial", pa.string(), nullable=False, metadata={"doc": "trial name"}),
        pa.field(
            "configuration",
            pa.int32(),
            nullable=False,
            metadata={"doc": "configuration index k; also the user model's index in its noise cell"},
        ),
        pa.field(
            "episode", pa.int32(), nullable=False, metadata={"doc": "episode index in its cell; equal indices are paired across conditions"}
        ),
        pa.field("seed", pa.int64(), nullable=False, metadata={"doc": "the run's seed"}),
        pa.field("chunk", pa.int32(), nullable=False),
        pa.field(
            "total_steps",
            pa.int16(),
            nullable=False,
            metadata={"doc": "loop iterations to the goal, blocked and self-loop steps included, capped at max_steps"},
        ),
        pa.field("reached_goal", pa.bool_(), nullable=False),
        pa.field("mode_switches", pa.int16(), nullable=False, metadata={"doc": "mode switches the robot made"}),
        pa.field("interventions", pa.int16(), nullable=False, metadata={"doc": "steps where the assistance changed the measured action"}),
        pa.field("optimal_steps", pa.int16(), nullable=False, metadata={"doc": "steps of the trial's optimal plan"}),
        pa.field("optimal_mode_switches", pa.int16(), nullable=False),
    ],
    metadata={"format": "teleassist-simulation-episodes/1"},
)

MODEL_ERROR = pa.field(
    "model_error",
    pa.float64(),
    nullable=False,
    metadata={
        "doc": "mean total-variation distance of the assistance's p(phi_m|phi_i) rows to the user's true ones at the episode's last step"
    },
)
"""The column a run with drift or adaptation appends to its task's episode schema (a run without either keeps today's files)."""


def episode_table(
    design: Design,
    chunk: Chunk,
    seed: int,
    configuration: np.ndarray,
    trial: np.ndarray,
    batches: Sequence[EpisodeBatch],
    model_error: Sequence[np.ndarray] | None = None,
) -> pa.Table:
    """The rows of one chunk: every condition's batch (in grid order), each in episode order (``model_error`` per batch, when tracked)."""
    grid = design.grid
    n, k = chunk.episodes, len(batches)
    eta_ui, eta_um = design.noise_cells[chunk.cell]
    trial_all = np.tile(trial, k)
    per_trial = {name: column[trial_all] for name, column in design.trial_columns.items()}
    columns = {
        "assistance": np.repeat(np.array(grid.assistance, dtype=object), n),
        "noise": np.full(n * k, grid.noise, dtype=object),
        "noise_ui_a": np.full(n * k, eta_ui),
        "noise_um_ui": np.full(n * k, eta_um),
        "epsilon": np.tile(design.configuration_epsilon[configuration], k),
        **per_trial,
        "configuration": np.tile(configuration, k),
        "episode": np.tile(np.arange(chunk.lo, chunk.hi), k),
        "seed": np.full(n * k, seed),
        "chunk": np.full(n * k, chunk.index),
        "total_steps": np.concatenate([b.total_steps for b in batches]),
        "reached_goal": np.concatenate([b.reached_goal for b in batches]),
        "mode_switches": np.concatenate([b.mode_switches for b in batches]),
        "interventions": np.concatenate([b.interventions for b in batches]),
    }
    schema = design.task.schema
    if model_error is not None:
        columns["model_error"] = np.concatenate(model_error)
        schema = schema.append(MODEL_ERROR)
    return pa.Table.from_arrays([pa.array(columns[f.name], f.type) for f in schema], schema=schema)


def to_ipc(table: pa.Table) -> bytes:
    sink = pa.BufferOutputStream()
    with pa.ipc.new_stream(sink, table.schema) as writer:
        writer.write_table(table)
    return sink.getvalue().to_pybytes()


def from_ipc(data: bytes) -> pa.Table:
    return pa.ipc.open_stream(data).read_all()


def part_path(out: Path, chunk: Chunk) -> Path:
    return out / EPISODES_DIR / f"part-{chunk.index:05d}.parquet"


def write_part(out: Path, chunk: Chunk, table: pa.Table) -> Path:
    """One chunk's rows as a Parquet part (atomic: a crash leaves the whole file or none)."""
    return write_atomic(part_path(out, chunk), lambda tmp: pq.write_table(table, tmp, compression="zstd"))
