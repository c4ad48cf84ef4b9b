"""The synthetic user as an input source: a simulated person at the interface, closed loop on the robot state.

Like a person, the user looks at the robot (each :class:`~teleassist.schemas.RobotState`),
and when not busy and done reacting, intends an action a (a* from the
state, or a softmax over its action costs) and picks the interface action
φi ~ p(φi|a, mode) of their internal model. Their body then makes the
attempt: the interface plugin's generative model (the contract's
``generative`` hook: pressure traces for a sip-and-puff, stick deflections
for a joystick, pad contacts for a head array) turns φi into the raw
samples a device would send, and the adapter's real discretiser measures
φm from them. With ``distortion = "interface"`` (the default) the distortion
is the interface's own, at impairment ``eta_um``; with ``"noise"`` the user
draws φm ~ p(φm|φi) of the noise definition and attempts it cleanly (the
paper's synthetic user). A motion attempt is held until the robot should
have reached the next waypoint (``time_to_next_s`` in the state), plus an
overshoot.

After each attempt the user pauses for a reaction time. Every draw comes from
one seeded generator in a fixed order, so the same states give the same
samples: the lock-step pipeline is deterministic given the seed.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from teleassist.errors import ConfigError
from teleassist.plugins import GenerativeModel, LoadedInterface, RawSample
from teleassist.schemas import RobotState
from teleassist.services.adapter.config import SyntheticUserConfig
from teleassist.synthetic import SyntheticUser
from teleassist.synthetic.user import cumulative

_NS = 1_000_000_000


def person(plugin: LoadedInterface, config: object, instance: str, cfg: SyntheticUserConfig) -> GenerativeModel:
    """The plugin's generative model of this participant: impaired by ``eta_um``, or clean when the noise definition distorts."""
    impairment = cfg.eta_um if cfg.distortion == "interface" else 0.0
    model = plugin.generative(config=config, instance=instance, impairment=impairment)  # type: ignore[arg-type]
    if model is None:
        raise ConfigError(
            f"interface {plugin.name!r} has no generative model (the contract's generative hook), so the synthetic participant cannot drive it"
        )
    return model  # type: ignore[no-any-return]


class SyntheticUserSource:
    """One simulated participant producing raw samples in answer to robot states."""

    def __init__(self, user: SyntheticUser, body: GenerativeModel, config: SyntheticUserConfig, *, rng: np.random.Generator) -> None:
        self.user, self.body, self.config, self.rng = user, body, config, rng
        self.mapping = user.mapping
        self._ui = cumulative(user.p_ui_given_a)
        self._um = cumulative(user.p_um_given_ui)
        self._queue: deque[RawSample] = deque()
        self._trial = ""
        self._ready_ns = 0
        self._busy_ns = 0
        self.blows = 0
        """Attempts started so far."""

    @classmethod
    def from_config(
        cls, user: SyntheticUser, plugin: LoadedInterface, interface_config: object, instance: str, config: SyntheticUserConfig
    ) -> SyntheticUserSource:
        rng = np.random.default_rng(
            np.random.SeedSequence([config.seed, 1])
        )  # the model draws from [seed]; the behaviour from its own stream
        return cls(user, person(plugin, interface_config, instance, config), config, rng=rng)

    def respond(self, state: RobotState) -> list[RawSample]:
        """Lock-step: look at the state, then hand over the samples of the time before it."""
        self.observe(state)
        return self.due(state.sim_ns)

    def observe(self, state: RobotState) -> None:
        """React to the robot: perhaps start an attempt now."""
        now = state.sim_ns
        if state.trial_id != self._trial:
            self._trial = state.trial_id
            if state.trial_id:
                self._ready_ns = max(self._ready_ns, now + self._pause())
        if not state.trial_id or not state.optimal_action or now < max(self._ready_ns, self._busy_ns):
            return
        task = self.mapping.task
        try:
            mode, best = task.mode_index(state.mode), task.action_index(state.optimal_action)
        except ValueError:
            return  # a state this user cannot read: do nothing rather than guess
        action = self._intend(best, state.action_costs)
        phi = int(np.searchsorted(self._ui[mode, action], self.rng.random(), side="right"))
        if self.config.distortion == "noise":  # the noise definition distorts; the body attempts its φm cleanly
            phi = int(np.searchsorted(self._um[phi], self.rng.random(), side="right"))
        label = self.mapping.interface.actions[phi]
        moving = task.actions[action] not in task.mode_switches and label not in self._switch_labels(mode)
        hold = state.time_to_next_s + float(self.rng.uniform(*self.config.overshoot_s)) if moving else None
        samples = self.body.attempt(label, t0_ns=now, hold_s=hold, rng=self.rng)
        self._queue.extend(samples)
        self.blows += 1
        self._busy_ns = max((s.origin_ns for s in samples), default=now)
        self._ready_ns = self._busy_ns + self._pause()

    def due(self, now_ns: int) -> list[RawSample]:
        """The queued samples stamped before ``now_ns``, in order."""
        out = []
        while self._queue and self._queue[0].origin_ns < now_ns:
            out.append(self._queue.popleft())
        return out

    def _intend(self, best: int, action_costs: list[float]) -> int:
        """a*, or with a temperature a ~ softmax(-cost / temperature)."""
        task = self.mapping.task
        costs = np.asarray(action_costs, dtype=np.float64)
        if self.config.temperature == 0.0 or costs.shape != (len(task.actions),):
            return best
        weights = np.exp(-(costs - costs.min()) / self.config.temperature)
        return int(np.searchsorted(np.cumsum(weights / weights.sum()), self.rng.random(), side="right").clip(0, len(task.actions) - 1))

    def _switch_labels(self, mode: int) -> set[str]:
        task, m = self.mapping.task, self.mapping
        return {m.interface.actions[m.phi_of[mode, task.action_index(a)]] for a in task.mode_switches}

    def _pause(self) -> int:
        return round(float(self.rng.uniform(*self.config.pause_s)) * _NS)
