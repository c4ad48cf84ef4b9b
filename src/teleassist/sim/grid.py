"""The simulation study's grid: its factors, the two presets, and the design compiled from it.

A :class:`Grid` names every factor of the study (paper §VI, Table I; domain
notes §7) and how each one is applied:

- **Cells.** Assistance × noise in p(φi|a) × noise in p(φm|φi). Every cell runs
  ``episodes_per_cell`` episodes. The noise levels η go through a named noise
  definition (:mod:`teleassist.model.noise`): ``paper`` is the footnote's
  (1 − η)·one-hot + η/|Φ|, ``argallab-2020`` the 2020 code's (true entry 1,
  every other entry U(0, 1)·η, then normalised).
- **Configurations.** The trial factors listed in ``crossed`` (a subset of
  :data:`FACTORS`) and ε are crossed into K configurations, and a cell's
  episodes are dealt out to them in rounds of K, each round visiting every
  configuration once in its own seeded random order, so a cell is balanced
  over them: 4,800 episodes over the 2020 grid's 480 configurations are 10
  per configuration (and a partial round is a random, unbiased subset).
- **Drawn factors.** The trial factors not in ``crossed`` are drawn per
  episode, uniformly among the trials that match the episode's configuration
  (every valid combination is equally likely, so each factor is uniform).
- **One user model per configuration.** Each noise cell draws one synthetic
  model per configuration (this is what "drawn once per configuration" means
  for the random ``argallab-2020`` definition); the synthetic user and the
  assistance use the same model, as in the paper.

The two presets:

- ``paper``: Table I. Turns {1, 2, 3} crossed; assistance {none, filter,
  corrective}; η {.1, .3, .5, .7} in both models with the ``paper`` noise
  definition. The paper lists no other factor, so the start corner, start
  direction, start mode, turn corner and goal orientation are drawn per
  episode, and ε is the study's 0.9. Note that with this definition in both
  models the known-goal posterior prefers φm to f(a*) exactly when η_ui > η_um
  (at η_ui = η_um the two tie and the canonical order decides), so assistance
  never acts in those cells.
- ``argallab-2020``: the original study's grid with its noise definition and
  its extra factors crossed: turns × start corner (4) × start direction (2) ×
  start mode (the 2 valid ones) × goal orientation (±π/2) × ε {.5, .6, .7, .8,
  .9} = 480 configurations; the turn corner, which it does not list, is drawn.

``task`` names what the episodes run on (:mod:`teleassist.sim.tasks`): the
point robot by default, or ``arm6``, the 6-DoF arm, with ``interface`` one
of the built-in interfaces (its default mode set) and its own trial factor
``moving_axes``; the preset ``arm6`` crosses it with the 2020 study's noise
definition. On the point robot ``interface`` is any interface plugin with a
default mapping onto it (the built-ins: sip_and_puff, joystick, head_array).

``distortion`` says where p(φm|φi) comes from. ``noise`` (the paper's way):
the noise definition at η_um, like p(φi|a). ``interface``: the interface's own
distortion, derived from its generative model (the plugin contract's
``generative`` hook) through its real discretiser by Monte Carlo
(:func:`teleassist.synthetic.distortion.interface_distortion`,
``distortion_attempts`` seeded attempts per φi), with η_um the impairment of
the model's person (each interface's module says what η does: pressure
control, stick direction error and drift, neighbouring pads, ...). One matrix
per η_um level, seeded by the run's seed and the level, is every
configuration's (a sub-grid draws the same); p(φi|a) still follows the noise
definition at η_ui, and the user and the assistance share both.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import msgspec
import numpy as np

from teleassist.errors import ConfigError, PluginError
from teleassist.model.assistance import DEFAULT_EPSILON, PAPER_CONDITIONS
from teleassist.model.noise import NOISE_MODELS
from teleassist.model.vocabulary import POINT_ROBOT, SNP_POINT_ROBOT, ControlMapping
from teleassist.sim.table import EPISODE_SCHEMA
from teleassist.sim.tasks import ARM6_TASK, POINT_ROBOT_FACTORS, SimTask
from teleassist.synthetic.drift import Drift
from teleassist.synthetic.episodes import DEFAULT_MAX_STEPS
from teleassist.task.graph import TaskGraph, build_graph
from teleassist.task.trial import CORNERS, GOAL_ORIENTATIONS, MODES, Trial, trial_grid

Factor = Literal["turns", "start_corner", "start_direction", "start_mode", "turn_corner", "goal_orientation", "moving_axes", "axes"]
FACTORS: tuple[Factor, ...] = POINT_ROBOT_FACTORS  # type: ignore[assignment]
"""The point robot's trial factors a grid can cross; the rest are drawn per episode (each task's: ``SimTask.factors``)."""

NOISE_LEVELS = (0.1, 0.3, 0.5, 0.7)


class Grid(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Every factor of a simulation study; see the module docstring for how each is applied."""

    name: str
    """A label recorded with the results, e.g. the preset's name."""
    noise: str = "paper"
    """Noise definition of both synthetic distributions: ``paper`` or ``argallab-2020``."""
    noise_ui_a: tuple[float, ...] = NOISE_LEVELS
    """Levels η of the noise in p(φi|a), the internal model; 0 = exact, 1 = as noisy as the definition goes."""
    noise_um_ui: tuple[float, ...] = NOISE_LEVELS
    """Levels η of the noise in p(φm|φi), the input distortion."""
    assistance: tuple[str, ...] = PAPER_CONDITIONS
    """Assistance policies by plugin name (entry-point group ``teleassist.assistance``)."""
    epsilon: tuple[float, ...] = (DEFAULT_EPSILON,)
    """Entropy thresholds ε (normalised entropy), always crossed."""
    turns: tuple[int, ...] = (1, 2, 3)
    start_corners: tuple[str, ...] = tuple(CORNERS)
    start_directions: tuple[str, ...] = ("x", "y")
    start_modes: tuple[str, ...] = MODES
    """Start modes allowed; a trial never starts in its first segment's mode, so each direction keeps the other two."""
    goal_orientations: tuple[float, ...] = GOAL_ORIENTATIONS
    """Goal headings, radians."""
    crossed: tuple[Factor, ...] = ("turns",)
    """Trial factors crossed into configurations; the others are drawn per episode."""
    temperature: float = 0.0
    """Policy temperature of the synthetic user: 0 = the optimal action every step (the paper's user)."""
    max_steps: int = DEFAULT_MAX_STEPS
    """Step cap of an episode (the paper's 200)."""
    task: str = "point_robot"
    """What the episodes run on: ``point_robot`` (the paper's) or ``arm6`` (:mod:`teleassist.sim.tasks`)."""
    interface: str = "sip_and_puff"
    """The interface plugin whose default mapping drives the task."""
    distortion: Literal["noise", "interface"] = "noise"
    """Where p(φm|φi) comes from: the noise definition at η_um, or the interface's generative model impaired by η_um (see above)."""
    distortion_attempts: int = 400
    """distortion = interface: Monte Carlo attempts per interface action and η_um level."""
    moving_axes: tuple[int, ...] = (2, 4, 6)
    """arm6: numbers of pose axes a trial's goal differs on, one level each."""
    arm_trials: int = 16
    """arm6: trials drawn by the seeded generator per level of ``moving_axes``."""
    trial_seed: int = 0
    """arm6: seed of the trial generator (the grid's trials do not depend on the run's seed)."""
    drift: str = ""
    """Drift of the users' true p(φm|φi) over an episode's steps, ``eta:+D@T`` or ``shift:A@T`` (:mod:`teleassist.synthetic.drift`); "" = none."""
    adapt: bool = False
    """Adapt each episode's p(φm|φi) online from its own steps (:mod:`teleassist.sim.adaptive`) instead of keeping the calibrated one."""

    def validate(self) -> Grid:
        """Raise :class:`ConfigError` naming the first field that cannot be simulated; returns self."""
        where = f"grid {self.name!r}"
        if self.noise not in NOISE_MODELS:
            raise ConfigError(f"{where}: unknown noise definition {self.noise!r}; expected one of {', '.join(NOISE_MODELS)}")
        for field in ("noise_ui_a", "noise_um_ui", "epsilon"):
            levels = getattr(self, field)
            if not levels:
                raise ConfigError(f"{where}: {field} needs at least one level")
            if len(set(levels)) != len(levels):
                raise ConfigError(f"{where}: {field} lists a level twice")
            if not all(math.isfinite(v) and 0.0 <= v <= 1.0 for v in levels):
                raise ConfigError(f"{where}: every {field} level must be in [0, 1] (got {list(levels)})")
        for field in ("assistance", "turns", "start_corners", "start_directions", "start_modes", "goal_orientations", "crossed"):
            values = getattr(self, field)
            if field != "crossed" and not values:
                raise ConfigError(f"{where}: {field} needs at least one level")
            if len(set(values)) != len(values):
                raise ConfigError(f"{where}: {field} lists a value twice")
        if self.task not in SIM_TASKS:
            raise ConfigError(f"{where}: unknown task {self.task!r}; expected one of {', '.join(SIM_TASKS)}")
        task = SIM_TASKS[self.task]
        if task.interfaces is not None and self.interface not in task.interfaces:
            raise ConfigError(
                f"{where}: task {self.task} has no default mapping for interface {self.interface!r}; one of {', '.join(task.interfaces)}"
            )
        if task.interfaces is None or self.distortion == "interface":
            self._check_plugin(where, task)
        if not 10 <= self.distortion_attempts <= 100_000:
            raise ConfigError(f"{where}: distortion_attempts must be in 10 … 100000 (got {self.distortion_attempts})")
        if not self.moving_axes or len(set(self.moving_axes)) != len(self.moving_axes) or not all(0 <= k <= 6 for k in self.moving_axes):
            raise ConfigError(f"{where}: moving_axes must be distinct numbers in 0 … 6 (got {list(self.moving_axes)})")
        if not 1 <= self.arm_trials <= 1000 or self.trial_seed < 0:
            raise ConfigError(f"{where}: arm_trials must be in 1 … 1000 and trial_seed >= 0 (got {self.arm_trials}, {self.trial_seed})")
        if any(n < 1 for n in self.turns):
            raise ConfigError(f"{where}: turns must be >= 1 (got {list(self.turns)})")
        for field, known in (
            ("start_corners", tuple(CORNERS)),
            ("start_directions", ("x", "y")),
            ("start_modes", MODES),
            ("crossed", task.factors),
        ):
            unknown = [v for v in getattr(self, field) if v not in known]
            if unknown:
                raise ConfigError(f"{where}: unknown {field} {unknown[0]!r}; expected some of {', '.join(known)}")
        if not all(math.isfinite(g) and g != 0.0 for g in self.goal_orientations):
            raise ConfigError(f"{where}: goal_orientations must be finite and differ from the start heading 0")
        if not (math.isfinite(self.temperature) and self.temperature >= 0):
            raise ConfigError(f"{where}: temperature must be a finite number >= 0 (got {self.temperature!r})")
        if not 1 <= self.max_steps <= np.iinfo(np.int16).max:
            raise ConfigError(f"{where}: max_steps must be in 1 … {np.iinfo(np.int16).max} (got {self.max_steps})")
        if self.drift:
            try:
                Drift.parse(self.drift)
            except ConfigError as exc:
                raise ConfigError(f"{where}: {exc}") from None
        return self

    def _check_plugin(self, where: str, task: SimTask) -> None:
        from teleassist.plugins import load_interface

        try:
            plugin = load_interface(self.interface)
        except PluginError as exc:
            raise ConfigError(f"{where}: {exc}") from None
        if task.interfaces is None and POINT_ROBOT not in plugin.tasks:
            raise ConfigError(f"{where}: interface {self.interface!r} has no default mapping onto the point robot")
        if self.distortion == "interface" and not plugin.drivable:
            raise ConfigError(
                f"{where}: interface {self.interface!r} has no generative model (the contract's generative hook), so its "
                "distortion cannot be derived; use distortion = noise"
            )

    @property
    def tracks_model(self) -> bool:
        """Whether the episodes carry the assistance model's error against the true distortion (drift or adaptation on)."""
        return bool(self.drift) or self.adapt

    def to_json(self) -> bytes:
        return msgspec.json.encode(self)


PRESETS: dict[str, Grid] = {
    "paper": Grid(name="paper", noise="paper", crossed=("turns",)),
    "argallab-2020": Grid(
        name="argallab-2020",
        noise="argallab-2020",
        epsilon=(0.5, 0.6, 0.7, 0.8, 0.9),
        crossed=("turns", "start_corner", "start_direction", "start_mode", "goal_orientation"),
    ),
    "arm6": Grid(name="arm6", task="arm6", noise="argallab-2020", crossed=("moving_axes",)),
}
"""The studies by name (see the module docstring)."""


def preset(name: str) -> Grid:
    try:
        return PRESETS[name]
    except KeyError:
        raise ConfigError(f"unknown preset {name!r}; expected one of {', '.join(PRESETS)}") from None


def load_grid(path: Path) -> Grid:
    """A grid from a TOML or JSON file holding :class:`Grid` fields (or a ``simulation.json`` manifest, whose ``grid`` is used)."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read grid file {path}: {exc.strerror}") from None
    try:
        data = msgspec.toml.decode(raw) if path.suffix == ".toml" else msgspec.json.decode(raw)
        if isinstance(data, dict) and "grid" in data:
            data = data["grid"]
        return msgspec.convert(data, Grid).validate()
    except (msgspec.DecodeError, msgspec.ValidationError) as exc:
        raise ConfigError(f"grid file {path}: {exc}") from None


def trial_factors(trial: Trial) -> dict[Factor, object]:
    """The factor values of a trial, by factor name."""
    corner = next(name for name, point in CORNERS.items() if point == tuple(trial.start))
    return {
        "turns": trial.turns,
        "start_corner": corner,
        "start_direction": trial.start_direction,
        "start_mode": trial.start_mode,
        "turn_corner": trial.turn_corner,
        "goal_orientation": trial.goal_orientation,
    }


@dataclass(frozen=True, eq=False)
class Design:
    """A grid compiled against the task: the trials, their graph, the configurations and who may be drawn in each.

    Configuration k (0 … K-1) is the k-th distinct combination of the crossed
    factors (in the deterministic order of :func:`~teleassist.task.trial_grid`)
    crossed with ε, ε varying fastest. ``candidates[offsets[k]:offsets[k + 1]]``
    are the indices of the trials an episode of configuration k draws from.
    """

    grid: Grid
    graph: TaskGraph
    trial_columns: dict[str, np.ndarray]
    """Per trial of the graph: every factor of the task, ``trial`` (its name), ``optimal_steps`` and ``optimal_mode_switches``."""
    configuration_epsilon: np.ndarray
    """(K,) ε of each configuration."""
    configuration_key: tuple[tuple[object, ...], ...]
    """(K,) values of the crossed factors of each configuration, in ``grid.crossed`` order."""
    candidates: np.ndarray
    offsets: np.ndarray
    noise_cells: tuple[tuple[float, float], ...]
    """(η_ui, η_um) of every noise cell, η_ui outer."""
    task: SimTask

    @property
    def n_configurations(self) -> int:
        return int(self.configuration_epsilon.shape[0])

    @property
    def n_candidates(self) -> np.ndarray:
        return np.diff(self.offsets)

    @classmethod
    def build(cls, grid: Grid) -> Design:
        grid.validate()
        task = SIM_TASKS[grid.task]
        trials, factors, graph = task.compile(grid)
        columns: dict[str, np.ndarray] = {name: np.array([f[name] for f in factors]) for name in task.factors}
        columns["trial"] = np.array([t.name for t in trials])
        columns["optimal_steps"] = graph.cost_to_go[graph.start_state].astype(np.int16)
        columns["optimal_mode_switches"] = np.array([graph.optimal_mode_switches(i) for i in range(len(trials))], dtype=np.int16)
        for column in columns.values():
            column.setflags(write=False)
        groups: dict[tuple[object, ...], list[int]] = {}
        for i, f in enumerate(factors):
            groups.setdefault(tuple(f[name] for name in grid.crossed), []).append(i)
        keys = [key for key in groups for _ in grid.epsilon]
        members = [groups[key] for key in groups for _ in grid.epsilon]
        offsets = np.concatenate([[0], np.cumsum([len(m) for m in members])]).astype(np.int64)
        return cls(
            grid=grid,
            graph=graph,
            trial_columns=columns,
            configuration_epsilon=np.array([eps for _ in groups for eps in grid.epsilon], dtype=np.float64),
            configuration_key=tuple(keys),
            candidates=np.concatenate([np.array(m, dtype=np.int32) for m in members]),
            offsets=offsets,
            noise_cells=tuple((a, b) for a in grid.noise_ui_a for b in grid.noise_um_ui),
            task=task,
        )


def _point_robot(grid: Grid) -> tuple[list[Trial], list[dict[str, object]], TaskGraph]:
    trials = [
        t
        for t in trial_grid(
            grid.turns, corners=grid.start_corners, directions=grid.start_directions, goal_orientations=grid.goal_orientations
        )  # type: ignore[arg-type]
        if t.start_mode in grid.start_modes
    ]
    if not trials:
        raise ConfigError(f"grid {grid.name!r}: no trial fits its start directions and start modes")
    factors: list[dict[str, object]] = [trial_factors(t) for t in trials]  # type: ignore[misc]
    return trials, factors, build_graph(trials, point_robot_mapping(grid.interface))


def point_robot_mapping(interface: str) -> ControlMapping:
    """The interface plugin's default mapping onto the point robot (sip-and-puff's is the study's)."""
    if interface == SNP_POINT_ROBOT.interface.name:
        return SNP_POINT_ROBOT
    from teleassist.plugins import load_interface

    return load_interface(interface).default_mapping(task=POINT_ROBOT)


SIM_TASKS: dict[str, SimTask] = {
    "point_robot": SimTask("point_robot", POINT_ROBOT_FACTORS, "turns", EPISODE_SCHEMA, _point_robot, None),
    ARM6_TASK.name: ARM6_TASK,
}
"""Every task a grid can name."""


def with_levels(grid: Grid, **overrides: Sequence[object] | str | float | int | None) -> Grid:
    """``grid`` with the given fields replaced (None leaves a field as it is), validated."""
    changes = {k: (tuple(v) if isinstance(v, list | tuple) else v) for k, v in overrides.items() if v is not None}
    try:
        return msgspec.convert(msgspec.to_builtins(msgspec.structs.replace(grid, **changes)), Grid).validate()
    except msgspec.ValidationError as exc:
        raise ConfigError(f"grid {grid.name!r}: {exc}") from None
