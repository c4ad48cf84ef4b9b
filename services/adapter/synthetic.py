"""The synthetic user as an input source: a simulated person at the interface, closed loop on the robot state.

Like a person, the user looks at the robot (each :class:`~teleassist.schemas.RobotState`),
and when not blowing and done reacting, intends an action a (a* from the
state, or a softmax over its action costs), picks the interface action
φi ~ p(φi|a, mode) of their internal model, and their body produces
φm ~ p(φm|φi). What reaches the adapter is not φm but the raw samples of it:

- a sip-and-puff gets the pressure trace of one blow
  (:func:`teleassist.synthetic.blow_trace`, shaped like the study's device
  recordings); a motion blow is held until the robot should have reached the
  next waypoint (``time_to_next_s`` in the state), plus an overshoot;
- any other interface is driven through its keyboard emulation: the key
  bound to φm is pressed and released.

After each blow the user pauses for a reaction time. Every draw comes from
one seeded generator in a fixed order, so the same states give the same
samples: the lock-step pipeline is deterministic given the seed.
"""

from __future__ import annotations

from collections import deque
from typing import Protocol

import numpy as np

from teleassist.errors import ConfigError
from teleassist.plugins import KeyEvent, LoadedInterface, RawSample, SipPuffSample
from teleassist.schemas import RobotState
from teleassist.services.adapter.config import SyntheticUserConfig
from teleassist.synthetic import SyntheticUser, blow_trace
from teleassist.synthetic.pressure import BLOWS
from teleassist.synthetic.user import cumulative

_NS = 1_000_000_000
MAX_KEY_TAIL_S = 2.0
"""How long a keyboard emulation may keep sending after its key is released (a ramp down)."""


class RawSynth(Protocol):
    """Turns one measured interface action into the raw samples a device would send for it."""

    def blow(self, phi: str, *, t0_ns: int, hold_s: float | None, rng: np.random.Generator) -> list[RawSample]: ...


class PressureSynth:
    """Sip-and-puff blows with the study's device timing and quantisation."""

    def __init__(self, plugin: LoadedInterface, instance: str) -> None:
        self.spec, self.instance = plugin.spec, instance

    def blow(self, phi: str, *, t0_ns: int, hold_s: float | None, rng: np.random.Generator) -> list[RawSample]:
        trace = blow_trace(phi, rng, hold_s=hold_s, interface=self.spec)
        return list(trace.samples(self.instance, t0_ns=t0_ns, device="synthetic"))


class KeyboardSynth:
    """Any interface with a keyboard emulation: press the key bound to φm, hold it, release it."""

    def __init__(self, plugin: LoadedInterface, config: object, instance: str, tap_s: tuple[float, float]) -> None:
        self.keyboard = plugin.keyboard(config=config, instance=instance)  # type: ignore[arg-type]
        if self.keyboard is None:
            raise ConfigError(f"interface {plugin.name!r} has no keyboard emulation, so the synthetic user cannot drive it")
        self.key = {what: key for key, what in self.keyboard.bindings.items()}
        missing = [phi for phi in plugin.spec.actions if phi not in self.key]
        if missing:
            raise ConfigError(
                f"interface {plugin.name!r}: its keyboard emulation binds no key to {', '.join(missing)}, so the synthetic user cannot issue them"
            )
        self.period_ns = max(1, round(_NS / self.keyboard.rate_hz))
        self.tap_s = tap_s

    def blow(self, phi: str, *, t0_ns: int, hold_s: float | None, rng: np.random.Generator) -> list[RawSample]:
        hold = float(rng.uniform(*self.tap_s)) if hold_s is None else hold_s
        kb, key = self.keyboard, self.key[phi]
        out = list(kb.handle(KeyEvent(key=key, down=True, t_ns=t0_ns)))
        up_ns = t0_ns + round(hold * _NS)
        t = t0_ns + self.period_ns
        while t < up_ns:
            out += kb.tick(t_ns=t)
            t += self.period_ns
        out += kb.handle(KeyEvent(key=key, down=False, t_ns=up_ns))
        t = up_ns + self.period_ns
        while t < up_ns + MAX_KEY_TAIL_S * _NS:
            tail = kb.tick(t_ns=t)
            if not tail:
                break
            out += tail
            t += self.period_ns
        return out


def raw_synth(plugin: LoadedInterface, config: object, instance: str, *, tap_s: tuple[float, float] = (0.1, 0.3)) -> RawSynth:
    """Realistic pressure traces for a sip-and-puff, the keyboard emulation for anything else."""
    if plugin.raw_type is SipPuffSample and set(plugin.spec.actions) <= set(BLOWS):
        return PressureSynth(plugin, instance)
    return KeyboardSynth(plugin, config, instance, tap_s)


class SyntheticUserSource:
    """One simulated participant producing raw samples in answer to robot states."""

    def __init__(self, user: SyntheticUser, synth: RawSynth, config: SyntheticUserConfig, *, rng: np.random.Generator) -> None:
        self.user, self.synth, self.config, self.rng = user, synth, config, rng
        self.mapping = user.mapping
        self._ui = cumulative(user.p_ui_given_a)
        self._um = cumulative(user.p_um_given_ui)
        self._queue: deque[RawSample] = deque()
        self._trial = ""
        self._ready_ns = 0
        self._busy_ns = 0
        self.blows = 0
        """Blows started so far."""

    @classmethod
    def from_config(
        cls, user: SyntheticUser, plugin: LoadedInterface, interface_config: object, instance: str, config: SyntheticUserConfig
    ) -> SyntheticUserSource:
        synth = raw_synth(plugin, interface_config, instance, tap_s=config.tap_s)
        rng = np.random.default_rng(
            np.random.SeedSequence([config.seed, 1])
        )  # the model draws from [seed]; the behaviour from its own stream
        return cls(user, synth, config, rng=rng)

    def respond(self, state: RobotState) -> list[RawSample]:
        """Lock-step: look at the state, then hand over the samples of the time before it."""
        self.observe(state)
        return self.due(state.sim_ns)

    def observe(self, state: RobotState) -> None:
        """React to the robot: perhaps start a blow now."""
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
        phi_i = int(np.searchsorted(self._ui[mode, action], self.rng.random(), side="right"))
        phi_m = int(np.searchsorted(self._um[phi_i], self.rng.random(), side="right"))
        label = self.mapping.interface.actions[phi_m]
        moving = task.actions[action] not in task.mode_switches and label not in self._switch_labels(mode)
        hold = state.time_to_next_s + float(self.rng.uniform(*self.config.overshoot_s)) if moving else None
        samples = self.synth.blow(label, t0_ns=now, hold_s=hold, rng=self.rng)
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
