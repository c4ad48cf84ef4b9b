"""Running a grid: chunks, their seeds, the episodes through the real assistance tables, and the worker processes.

A run is cut into chunks that depend only on the grid and the episodes per
cell, never on ``--jobs``: chunk (noise cell, block) holds episodes
[lo, hi) of that noise cell under every assistance condition. Each chunk has
its own :class:`numpy.random.SeedSequence` child, keyed by the seed, the
cell's noise levels and the block, so the results are the same bit for bit
whatever the number of processes, and a sub-grid (say one noise cell) gives
exactly the episodes it has in the full grid.

Inside a chunk the three conditions are a paired design. They share the
synthetic user models of the noise cell (one per configuration, drawn from
the cell's own seed), the trials drawn for the episodes and, through
``run_episodes(paired=True)``, every episode's random numbers: episode i is
the same person on the same trial with the same luck under none, filter and
corrective, and differences between conditions are measured episode by
episode.

The assistance is the live pipeline's: each policy is loaded by name from the
``teleassist.assistance`` plugins and tabulated by
:class:`~teleassist.model.assistance.DecisionTable` over the stacked models
(ε per configuration); :func:`table_assist` turns the table into the
episode runner's hook.
"""

from __future__ import annotations

import math
import multiprocessing
import os
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from teleassist.model.adaptation import AdaptOptions
from teleassist.model.assistance import NO_COMMAND, DecisionTable
from teleassist.model.inference import InferenceTables
from teleassist.model.noise import synthetic_arrays
from teleassist.plugins.assistance import load_policy
from teleassist.sim.adaptive import AdaptiveAssist
from teleassist.sim.grid import Design, Grid
from teleassist.sim.table import episode_table, from_ipc, to_ipc
from teleassist.synthetic.drift import Drift
from teleassist.synthetic.episodes import Assist, EpisodeBatch, run_episodes
from teleassist.synthetic.user import SyntheticUser, UserSampler
from teleassist.task.graph import TaskGraph

CHUNK_EPISODES = 2500
"""Largest block of one noise cell's episodes in a chunk (per condition); big enough to vectorise, small enough to share out."""

ADAPT_OPTIONS = AdaptOptions()
"""Adaptation in the simulation: the service's defaults (each step is one blow)."""

_MODELS, _EPISODES, _ROUNDS, _DISTORTION = 0, 1, 2, 3
"""Spawn-key roots of the four kinds of streams."""


@dataclass(frozen=True)
class Chunk:
    """Episodes [lo, hi) of noise cell ``cell`` (block ``block`` of it), under every assistance condition."""

    index: int
    cell: int
    block: int
    lo: int
    hi: int

    @property
    def episodes(self) -> int:
        return self.hi - self.lo


def plan(design: Design, episodes_per_cell: int) -> list[Chunk]:
    """The chunks of a run: every noise cell cut into equal blocks of at most :data:`CHUNK_EPISODES`."""
    blocks = max(1, math.ceil(episodes_per_cell / CHUNK_EPISODES))
    bounds = [episodes_per_cell * b // blocks for b in range(blocks + 1)]
    cells = range(len(design.noise_cells))
    return [Chunk(i, c, b, bounds[b], bounds[b + 1]) for i, (c, b) in enumerate((c, b) for c in cells for b in range(blocks))]


def _level(eta: float) -> int:
    return round(eta * 1_000_000)


def model_seed(seed: int, eta_ui: float, eta_um: float) -> np.random.SeedSequence:
    """The stream of a noise cell's user models (shared by all its blocks and conditions)."""
    return np.random.SeedSequence(seed, spawn_key=(_MODELS, _level(eta_ui), _level(eta_um)))


def distortion_seed(seed: int, eta_um: float) -> np.random.SeedSequence:
    """The stream of the Monte Carlo behind the interface's p(φm|φi) at impairment ``eta_um`` (shared by every cell and chunk)."""
    return np.random.SeedSequence(seed, spawn_key=(_DISTORTION, _level(eta_um)))


def interface_distortions(grid: Grid, seed: int) -> dict[float, np.ndarray]:
    """``distortion = "interface"``: the interface's p(φm|φi) at every η_um level of the grid, by Monte Carlo through its discretiser."""
    from teleassist.plugins import load_interface
    from teleassist.synthetic.distortion import interface_distortion

    plugin = load_interface(grid.interface)
    return {
        eta: interface_distortion(plugin, impairment=eta, attempts=grid.distortion_attempts, seed=distortion_seed(seed, eta)).matrix()
        for eta in grid.noise_um_ui
    }


def chunk_seed(seed: int, eta_ui: float, eta_um: float, block: int) -> np.random.SeedSequence:
    """The chunk's own child: it spawns the trial draws and the episodes' step draws."""
    return np.random.SeedSequence(seed, spawn_key=(_EPISODES, _level(eta_ui), _level(eta_um), block))


def round_seed(seed: int, eta_ui: float, eta_um: float, round_: int) -> np.random.SeedSequence:
    """The stream of the order in which a noise cell's round ``round_`` of episodes visits the configurations."""
    return np.random.SeedSequence(seed, spawn_key=(_ROUNDS, _level(eta_ui), _level(eta_um), round_))


def table_assist(graph: TaskGraph, table: DecisionTable) -> Assist:
    """A decision table as the episode runner's assistance hook: a* and the mode come from the graph, the model from the episode's user."""
    mode, optimal, no_command = graph.mode, graph.optimal_action, graph.no_command

    def assist(states: np.ndarray, measured: np.ndarray, users: np.ndarray) -> np.ndarray:
        out = table.lookup(mode[states], optimal[states], measured, users).output
        return np.where(out == NO_COMMAND, no_command, out)

    return assist


class ChunkRunner:
    """A grid's design and its assistance policies, built once per process; :meth:`run` is pure given (chunk, seed)."""

    def __init__(self, grid: Grid, distortions: dict[float, np.ndarray] | None = None) -> None:
        self.design = Design.build(grid)
        self.policies = tuple(load_policy(name) for name in grid.assistance)
        self._distortions: dict[int, dict[float, np.ndarray]] = {}
        """``distortion = "interface"``: the interface's p(φm|φi) per η_um level, per seed (computed once, or handed to a worker)."""
        self._given = distortions

    def distortions(self, seed: int) -> dict[float, np.ndarray]:
        """The interface's p(φm|φi) per η_um level for ``seed`` (``distortion = "interface"`` only)."""
        if self._given is not None:
            return self._given
        if seed not in self._distortions:
            self._distortions[seed] = interface_distortions(self.design.grid, seed)
        return self._distortions[seed]

    def models(self, cell: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
        """The noise cell's user models, one per configuration: p_ui_given_a (K, M, A, I) and p_um_given_ui (K, I, I)."""
        eta_ui, eta_um = self.design.noise_cells[cell]
        rng = np.random.default_rng(model_seed(seed, eta_ui, eta_um))
        grid, k = self.design.grid, self.design.n_configurations
        ui, um = synthetic_arrays(grid.noise, eta_ui, eta_um, count=k, seed=rng, mapping=self.design.graph.mapping)
        if grid.distortion == "interface":
            um = np.broadcast_to(self.distortions(seed)[eta_um], um.shape).copy()
        return ui, um

    def draw_trials(self, chunk: Chunk, seed: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """(configuration, trial) of each episode of the chunk.

        Episodes come in rounds of K (the number of configurations): round r
        visits every configuration once, in its own random order, so a cell is
        balanced over the configurations when the episodes are a multiple of K
        and close to it otherwise. The trial is then drawn uniformly among the
        configuration's candidates (the drawn factors).
        """
        d = self.design
        K = d.n_configurations
        eta_ui, eta_um = d.noise_cells[chunk.cell]
        episode = np.arange(chunk.lo, chunk.hi)
        configuration = np.empty(chunk.episodes, dtype=np.int32)
        for r in range(chunk.lo // K, (chunk.hi - 1) // K + 1):
            order = np.random.default_rng(round_seed(seed, eta_ui, eta_um, r)).permutation(K)
            here = episode // K == r
            configuration[here] = order[episode[here] % K]
        pick = (rng.random(chunk.episodes) * d.n_candidates[configuration]).astype(np.int64)
        return configuration, d.candidates[d.offsets[configuration] + pick]

    def setup(self, chunk: Chunk, seed: int) -> ChunkSetup:
        """Everything a chunk's episodes depend on besides the assistance: models, users, episodes' configurations, trials and step stream."""
        d, grid = self.design, self.design.grid
        graph = d.graph
        ui, um = self.models(chunk.cell, seed)
        users = [SyntheticUser(ui[k], um[k], temperature=grid.temperature, mapping=graph.mapping) for k in range(d.n_configurations)]
        eta_ui, eta_um = d.noise_cells[chunk.cell]
        trials_ss, steps_ss = chunk_seed(seed, eta_ui, eta_um, chunk.block).spawn(2)
        configuration, trial = self.draw_trials(chunk, seed, np.random.default_rng(trials_ss))
        return ChunkSetup(chunk, ui, um, UserSampler(graph, users), configuration, trial, graph.start_state[trial], steps_ss)

    def run(self, chunk: Chunk, seed: int) -> pa.Table:
        """Every episode of the chunk under every condition, as rows of the episode table."""
        d, graph = self.design, self.design.graph
        s = self.setup(chunk, seed)
        if d.grid.tracks_model:
            return self._run_tracked(chunk, seed, s)
        tables = InferenceTables(graph.mapping, s.p_ui_given_a, s.p_um_given_ui)
        batches: list[EpisodeBatch] = []
        for policy in self.policies:
            table = DecisionTable(tables, policy, epsilon=d.configuration_epsilon)
            rng = np.random.default_rng(s.steps)  # the same stream under every condition: paired episodes
            batches.append(
                run_episodes(
                    s.sampler,
                    s.starts,
                    rng,
                    users=s.configuration,
                    assist=table_assist(graph, table),
                    max_steps=d.grid.max_steps,
                    paired=True,
                )
            )
        return episode_table(d, chunk, seed, s.configuration, s.trial, batches)

    def _run_tracked(self, chunk: Chunk, seed: int, s: ChunkSetup) -> pa.Table:
        """The chunk with drift and/or adaptation: the same users, trials and streams, and each episode's model error at its end."""
        d, graph, grid = self.design, self.design.graph, self.design.grid
        drift = Drift.parse(grid.drift) if grid.drift else None
        eta_um = d.noise_cells[chunk.cell][1]
        end = drift.end(s.p_um_given_ui, graph.mapping.interface, eta_um) if drift else s.p_um_given_ui
        sampler = UserSampler(graph, s.sampler.users, drift_to=end) if drift else s.sampler
        tables = InferenceTables(graph.mapping, s.p_ui_given_a, s.p_um_given_ui)
        batches, errors = [], []
        for policy in self.policies:
            rng = np.random.default_rng(s.steps)  # the same stream under every condition: paired episodes
            adaptive = (
                AdaptiveAssist(graph, policy, s.p_ui_given_a, s.p_um_given_ui, s.configuration, d.configuration_epsilon, ADAPT_OPTIONS)
                if grid.adapt
                else None
            )
            batch = run_episodes(
                sampler,
                s.starts,
                rng,
                users=s.configuration,
                assist=None if adaptive else table_assist(graph, DecisionTable(tables, policy, epsilon=d.configuration_epsilon)),
                lane_assist=adaptive,
                max_steps=grid.max_steps,
                paired=True,
                drift=drift.weight if drift else None,
            )
            final = adaptive.p_um if adaptive else s.p_um_given_ui[s.configuration]
            start, stop = s.p_um_given_ui[s.configuration], end[s.configuration]
            truth = drift.truth(start, stop, np.maximum(batch.total_steps.astype(np.int64) - 1, 0)) if drift else start
            batches.append(batch)
            errors.append(0.5 * np.abs(final - truth).sum(axis=-1).mean(axis=-1))
        return episode_table(d, chunk, seed, s.configuration, s.trial, batches, errors)


@dataclass(frozen=True, eq=False)
class ChunkSetup:
    """A chunk's models (one per configuration), its synthetic users, and per episode its configuration, trial and start state."""

    chunk: Chunk
    p_ui_given_a: np.ndarray
    p_um_given_ui: np.ndarray
    sampler: UserSampler
    configuration: np.ndarray
    trial: np.ndarray
    starts: np.ndarray
    steps: np.random.SeedSequence
    """Seed of the episodes' step draws; every condition starts a fresh generator from it."""


# --- processes ----------------------------------------------------------------

_WORKER: ChunkRunner | None = None


def _init_worker(grid_json: bytes, distortions: list[tuple[float, list[list[float]]]] | None) -> None:
    global _WORKER
    import msgspec

    given = None if distortions is None else {eta: np.array(rows, dtype=np.float64) for eta, rows in distortions}
    _WORKER = ChunkRunner(msgspec.json.decode(grid_json, type=Grid), given)


def _work(job: tuple[int, int, int, int, int, int]) -> tuple[int, bytes]:
    index, cell, block, lo, hi, seed = job
    assert _WORKER is not None
    return index, to_ipc(_WORKER.run(Chunk(index, cell, block, lo, hi), seed))


def default_jobs() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def execute(runner: ChunkRunner, chunks: list[Chunk], seed: int, jobs: int) -> Iterator[tuple[Chunk, pa.Table]]:
    """Run ``chunks``, in this process when ``jobs`` is 1, else in ``jobs`` spawned workers; yields each as it completes.

    Workers return Arrow IPC bytes, so nothing but plain bytes and ints crosses
    a process boundary.
    """
    if jobs < 1:
        raise ValueError(f"jobs must be >= 1 (got {jobs})")
    if jobs == 1 or len(chunks) == 1:
        for chunk in chunks:
            yield chunk, runner.run(chunk, seed)
        return
    by_index = {c.index: c for c in chunks}
    jobs_list = [(c.index, c.cell, c.block, c.lo, c.hi, seed) for c in chunks]
    grid = runner.design.grid
    distortions = [(eta, p.tolist()) for eta, p in runner.distortions(seed).items()] if grid.distortion == "interface" else None
    context = multiprocessing.get_context("spawn")  # no fork of a process that may hold threads (polars, zenoh)
    with context.Pool(min(jobs, len(chunks)), initializer=_init_worker, initargs=(grid.to_json(), distortions)) as pool:
        for index, data in pool.imap_unordered(_work, jobs_list):
            yield by_index[index], from_ipc(data)


def run_grid(
    grid: Grid, episodes_per_cell: int, *, seed: int = 0, jobs: int = 1, progress: Callable[[int], None] | None = None
) -> pa.Table:
    """Every episode of a grid as one table in chunk order, without writing anything (for notebooks and tests)."""
    runner = ChunkRunner(grid)
    chunks = plan(runner.design, episodes_per_cell)
    done: dict[int, pa.Table] = {}
    for chunk, table in execute(runner, chunks, seed, jobs):
        done[chunk.index] = table
        if progress:
            progress(table.num_rows)
    return pa.concat_tables([done[c.index] for c in chunks])
