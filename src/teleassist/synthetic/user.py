"""A synthetic user of the paper's generative model (Fig. 2): a ~ p(a|s), φi ~ p(φi|a), φm ~ p(φm|φi).

The user is data: its two distributions as arrays in canonical order (modes
and actions of the mapping's task, e.g. :data:`~teleassist.model.vocabulary.POINT_ROBOT`; Φ of the
interface) and a policy temperature. Temperature 0 is the optimal user of the
paper's simulation study (a is the greedy optimal action); a temperature
τ > 0 draws a from a softmax over the negative cost-to-go of each action's
successor, so a user who is worse at planning makes detours as well as
interface errors.

:class:`UserSampler` binds one or many users to a :class:`~teleassist.task.TaskGraph`
as cumulative tables, so one call draws (a, φi, φm) for hundreds of thousands
of episodes, each with its own user, by inverse-CDF lookups on three uniforms
per episode. The draws of one step are always ``rng.random((n, 3))``: a
seeded Generator gives the same actions every time, and one episode drawn
through :meth:`UserSampler.draw_one` consumes exactly what a batch of one does.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple, Protocol

import numpy as np

from teleassist.errors import ConfigError
from teleassist.model.vocabulary import SNP_POINT_ROBOT, ControlMapping
from teleassist.task.graph import UNREACHABLE, TaskGraph

ROW_SUM_TOLERANCE = 1e-6


class UserDistributions(Protocol):
    """What a user model must offer to drive a synthetic user: the two distributions as arrays.

    ``p_ui_given_a[mode, action, φi]`` is the internal model, ``p_um_given_ui[φi, φm]``
    the input distortion, both in canonical order. Any object with these two
    attributes works (the model package's user model, or a plain namespace).
    """

    @property
    def p_ui_given_a(self) -> np.ndarray: ...

    @property
    def p_um_given_ui(self) -> np.ndarray: ...


def _distribution(array: np.ndarray, shape: tuple[int, ...], what: str) -> np.ndarray:
    p = np.array(array, dtype=np.float64)
    if p.shape != shape:
        raise ConfigError(f"{what} must have shape {shape} (got {p.shape})")
    if not np.all(np.isfinite(p)) or np.any(p < 0):
        raise ConfigError(f"{what} must be finite and non-negative")
    sums = p.sum(axis=-1)
    if np.any(np.abs(sums - 1.0) > ROW_SUM_TOLERANCE):
        worst = np.unravel_index(np.argmax(np.abs(sums - 1.0)), sums.shape)
        raise ConfigError(f"{what}: row {tuple(int(i) for i in worst)} sums to {sums[worst]:.9g}, not 1")
    p /= sums[..., None]
    p.setflags(write=False)
    return p


@dataclass(frozen=True, eq=False)
class SyntheticUser:
    """One simulated person: internal model, input distortion and how optimally they plan."""

    p_ui_given_a: np.ndarray
    """[mode, action, φi]: the user's internal model of the control mapping."""
    p_um_given_ui: np.ndarray
    """[φi, φm]: the input distortion; φm is Φ, optionally followed by the interface's deadband labels (a model fitted with ``--deadband class``)."""
    temperature: float = 0.0
    """0 = the optimal policy; > 0 = softmax over −(1 + cost-to-go of the successor) / temperature."""
    name: str = ""
    mapping: ControlMapping = SNP_POINT_ROBOT

    def __post_init__(self) -> None:
        n_phi = len(self.mapping.interface.actions)
        shape = (len(self.mapping.task.modes), len(self.mapping.task.actions), n_phi)
        object.__setattr__(self, "p_ui_given_a", _distribution(self.p_ui_given_a, shape, f"user {self.name!r}: p_ui_given_a"))
        n_measured = n_phi + len(self.mapping.interface.deadband_labels)
        columns = (
            n_measured if np.shape(self.p_um_given_ui) == (n_phi, n_measured) else n_phi
        )  # deadband columns are allowed, in declaration order
        object.__setattr__(self, "p_um_given_ui", _distribution(self.p_um_given_ui, (n_phi, columns), f"user {self.name!r}: p_um_given_ui"))
        if not (np.isfinite(self.temperature) and self.temperature >= 0):
            raise ConfigError(f"user {self.name!r}: temperature must be a finite number >= 0 (got {self.temperature!r})")

    @classmethod
    def from_model(
        cls, model: UserDistributions, *, temperature: float = 0.0, name: str = "", mapping: ControlMapping = SNP_POINT_ROBOT
    ) -> SyntheticUser:
        """A synthetic user that behaves as ``model`` describes."""
        return cls(np.asarray(model.p_ui_given_a), np.asarray(model.p_um_given_ui), temperature=temperature, name=name, mapping=mapping)

    @classmethod
    def exact(cls, mapping: ControlMapping = SNP_POINT_ROBOT, *, temperature: float = 0.0) -> SyntheticUser:
        """The noise-free user: knows f exactly and issues what they intend."""
        n_phi = len(mapping.interface.actions)
        p_ui = np.eye(n_phi)[mapping.phi_of]
        return cls(p_ui, np.eye(n_phi), temperature=temperature, name="exact", mapping=mapping)

    @property
    def measured_labels(self) -> tuple[str, ...]:
        """The labels of φm's columns: Φ, then the deadband labels when the distortion has them (they carry no command)."""
        spec = self.mapping.interface
        return spec.actions + spec.deadband_labels[: self.p_um_given_ui.shape[1] - len(spec.actions)]

    def p_um_given_a(self) -> np.ndarray:
        """[mode, action, φm] = Σ_φi p(φm|φi) p(φi|a): what the interface measures for each intended action."""
        return self.p_ui_given_a @ self.p_um_given_ui


def policy_table(graph: TaskGraph, temperature: float = 0.0) -> np.ndarray:
    """p(a|s) as ``[state, action]``.

    Temperature 0 puts all mass on the greedy optimal action (canonical tie
    order). Goal states, where episodes stop, and states without a path to the
    goal get a uniform row so every row is a distribution.
    """
    n_actions = graph.next_state.shape[1]
    policy = np.full((graph.n_states, n_actions), 1.0 / n_actions)
    live = (graph.optimal_action >= 0) & (graph.cost_to_go != UNREACHABLE)
    if temperature == 0:
        policy[live] = np.eye(n_actions)[graph.optimal_action[live]]
        return policy
    costs = graph.action_costs()[live]
    logits = -(costs - costs.min(axis=1, keepdims=True)) / temperature
    weights = np.exp(logits)  # exp(-inf) = 0: actions into dead ends are never drawn
    policy[live] = weights / weights.sum(axis=1, keepdims=True)
    return policy


def cumulative(p: np.ndarray) -> np.ndarray:
    """Row-wise CDFs for inverse-CDF draws: the last entry with mass and all after it are exactly 1.

    With ``index = (u >= cdf).sum()`` for u in [0, 1), an entry of zero
    probability is then never drawn, even when the cumulative sum rounds.
    """
    cdf = np.cumsum(p, axis=-1)
    cdf /= cdf[..., -1:]
    k = p.shape[-1]
    last = k - 1 - np.argmax(p[..., ::-1] > 0, axis=-1)
    cdf[np.arange(k) >= last[..., None]] = 1.0
    return cdf


class UserDraw(NamedTuple):
    """One step of draws for a batch of episodes (int8 arrays of equal length)."""

    action: np.ndarray
    phi_i: np.ndarray
    phi_m: np.ndarray


class UserSampler:
    """Users bound to a task graph: draws (a, φi, φm) for many episodes at once.

    ``users`` is one user or a sequence; an episode's ``user`` index picks its
    row block, so a whole study grid (every noise level, every trial) can step
    as one batch. Users of equal temperature share one policy table (it only
    depends on the graph and the temperature), so thousands of users on a
    large graph cost their small distortion tables, not a policy copy each.
    """

    def __init__(self, graph: TaskGraph, users: SyntheticUser | Sequence[SyntheticUser], *, drift_to: np.ndarray | None = None) -> None:
        """``drift_to`` (users, Φ, measured): each user's distortion at the end of a drift (:mod:`teleassist.synthetic.drift`)."""
        self.graph = graph
        self.users: tuple[SyntheticUser, ...] = (users,) if isinstance(users, SyntheticUser) else tuple(users)
        if not self.users:
            raise ConfigError("a UserSampler needs at least one user")
        for user in self.users:
            if user.mapping is not graph.mapping and user.mapping != graph.mapping:
                m = graph.mapping
                raise ConfigError(
                    f"user {user.name!r} uses another control mapping than the task graph's {m.interface.name}->{m.task.name}"
                )
        self.n_actions = len(graph.mapping.task.actions)
        self.n_phi = len(graph.mapping.interface.actions)
        widths = {u.p_um_given_ui.shape[1] for u in self.users}
        if len(widths) > 1:
            raise ConfigError(f"users of one UserSampler must share their measured labels (some have {sorted(widths)} distortion columns)")
        self.n_measured = widths.pop()
        """Measured labels φm is drawn over (|Φ|, or more when the users' distortion has deadband columns, which carry no command)."""
        self.n_modes = len(graph.mapping.task.modes)
        temperatures = sorted({u.temperature for u in self.users})
        self._policy = np.concatenate([cumulative(policy_table(graph, t)) for t in temperatures])
        self._policy_block = np.array([temperatures.index(u.temperature) for u in self.users], dtype=np.intp) * graph.n_states
        self._ui = np.concatenate([cumulative(u.p_ui_given_a).reshape(-1, self.n_phi) for u in self.users])
        self._um = np.concatenate([cumulative(u.p_um_given_ui) for u in self.users])
        self._mode = graph.mode.astype(np.intp)
        self._um_end: np.ndarray | None = None
        if drift_to is not None:
            end = np.asarray(drift_to, dtype=np.float64)
            if end.shape != (len(self.users), self.n_phi, self.n_measured):
                raise ConfigError(f"drift_to has shape {end.shape}, expected {(len(self.users), self.n_phi, self.n_measured)}")
            self._um_end = np.concatenate([cumulative(_distribution(row, row.shape, "drift end point")) for row in end])
            self._um_end.setflags(write=False)
        for table in (self._policy, self._policy_block, self._ui, self._um):
            table.setflags(write=False)

    def draw(
        self,
        states: np.ndarray,
        rng: np.random.Generator,
        users: np.ndarray | None = None,
        *,
        uniforms: np.ndarray | None = None,
        drift: float = 0.0,
    ) -> UserDraw:
        """One step for every episode: ``states`` are graph states, ``users`` indices into :attr:`users` (default all 0).

        ``uniforms`` (n, 3) in [0, 1) replaces the draw from ``rng``, for callers
        that hand every episode its own stream (see ``run_episodes(paired=True)``).
        ``drift`` in [0, 1] draws φm from (1 - drift)·D0 + drift·D1 (D1 the
        sampler's ``drift_to``) with the same uniform: the mixture's CDF is the
        mixture of the CDFs.
        """
        states = np.asarray(states, dtype=np.intp)
        u = rng.random((states.shape[0], 3)) if uniforms is None else uniforms
        users = np.zeros_like(states) if users is None else np.asarray(users, dtype=np.intp)
        action = (u[:, 0:1] >= self._policy[self._policy_block[users] + states]).sum(axis=1)
        ui_row = (users * self.n_modes + self._mode[states]) * self.n_actions + action
        phi_i = (u[:, 1:2] >= self._ui[ui_row]).sum(axis=1)
        um_row = users * self.n_phi + phi_i
        if drift == 0.0:
            cdf = self._um[um_row]
        elif self._um_end is None:
            raise ConfigError("this sampler has no drift end point (drift_to)")
        else:
            cdf = (1.0 - drift) * self._um[um_row] + drift * self._um_end[um_row]
        phi_m = (u[:, 2:3] >= cdf).sum(axis=1)
        return UserDraw(action.astype(np.int8), phi_i.astype(np.int8), phi_m.astype(np.int8))

    def draw_one(self, state: int, rng: np.random.Generator, user: int = 0) -> tuple[int, int, int]:
        """One step of one episode, by scalar lookups; consumes the same three uniforms as a batch of one."""
        u0, u1, u2 = rng.random(3)
        action = int(np.searchsorted(self._policy[self._policy_block[user] + state], u0, side="right"))
        phi_i = int(np.searchsorted(self._ui[(user * self.n_modes + int(self._mode[state])) * self.n_actions + action], u1, side="right"))
        phi_m = int(np.searchsorted(self._um[user * self.n_phi + phi_i], u2, side="right"))
        return action, phi_i, phi_m
