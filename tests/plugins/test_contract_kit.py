"""The contract kit on every built-in interface, and proof that it catches a plugin that breaks a rule."""

from __future__ import annotations

import math

import pytest

from teleassist.plugins import InterfaceTraits, Momentary, SipPuffSample, measured
from teleassist.plugins.sip_and_puff import SipAndPuff, SipPuffDiscretiser
from teleassist.plugins.testing import RULES, ContractViolation, InterfaceContract, assert_conforms, check_interface, corruptions


class TestSipAndPuff(InterfaceContract):
    plugin = "sip_and_puff"


class TestJoystick(InterfaceContract):
    plugin = "joystick"


class TestHeadArray(InterfaceContract):
    plugin = "head_array"


def test_every_rule_has_a_test_method_and_is_written_down() -> None:
    import teleassist.plugins.testing as kit

    methods = {m for m in dir(InterfaceContract) if m.startswith("test_")}
    for rule, title, _ in RULES:
        assert f"test_{rule.lower()}_{title}" in methods
        assert f"\n{rule} " in kit.__doc__


class _MovesOnGarbage(SipPuffDiscretiser):
    def step(self, sample):  # type: ignore[override]
        if not isinstance(getattr(sample, "pressure", None), float) or math.isnan(sample.pressure):
            return [measured(None, instance=self.instance, action="Soft Puff", label="guess", event_id=self.event_id)]
        return super().step(sample)


class _Careless(SipAndPuff):
    def discretiser(self, *, config, instance):  # type: ignore[override]
        return _MovesOnGarbage(config, instance=instance)


def test_the_kit_fails_a_plugin_that_guesses_motion_from_garbage() -> None:
    failed = {r.rule: r.detail for r in check_interface(_Careless()) if not r.ok}
    assert set(failed) == {"C6", "C12"}  # the guess does not even end the blow, so the rest of it carries on too
    assert "garbage produced the command ['Soft Puff']" in failed["C6"]


class _ResumesMidBlow(SipPuffDiscretiser):
    def _cut(self, label, t_ns):  # type: ignore[no-untyped-def]
        return self._end(None, label, t_ns)  # the pre-fix behaviour: end the blow, but arm no interlock


class _Resumes(SipAndPuff):
    def discretiser(self, *, config, instance):  # type: ignore[override]
        return _ResumesMidBlow(config, instance=instance)


def test_the_kit_fails_a_plugin_whose_blow_resumes_after_garbage_or_a_reset() -> None:
    failed = {r.rule: r.detail for r in check_interface(_Resumes()) if not r.ok}
    assert set(failed) == {"C12"}
    assert "nothing may resume until neutral" in failed["C12"]
    with pytest.raises(ContractViolation, match=r"^C6 garbage: "):
        assert_conforms(_Careless())


class _HoldsForever(SipAndPuff):
    """A motion paradigm without hold-until-stale: a held command never expires (the pre-fix momentary)."""

    def motion(self, *, config, mapping=None):  # type: ignore[override]
        m = super().motion(config=config, mapping=mapping)
        m._expire = lambda t_ns: None  # type: ignore[method-assign]
        return m


class _MovesOnAnything(SipAndPuff):
    def motion(self, *, config, mapping=None):  # type: ignore[override]
        with pytest.warns(DeprecationWarning):
            return Momentary(switches=frozenset({"Hard Puff", "Hard Sip"}))  # no mapping: an unknown action moves


def test_the_kit_fails_a_paradigm_that_holds_a_command_forever_or_moves_on_unknown_actions() -> None:
    failed = {r.rule: r.detail for r in check_interface(_HoldsForever()) if not r.ok}
    assert set(failed) == {"C10"} and "(hold-until-stale)" in failed["C10"]
    failed = {r.rule: r.detail for r in check_interface(_MovesOnAnything()) if not r.ok}
    assert set(failed) == {"C10"} and "an action outside the mapping was acted on" in failed["C10"]


def test_a_plugin_that_does_not_load_fails_c1_only() -> None:
    results = check_interface("no_such_interface")
    assert [(r.rule, r.ok) for r in results] == [("C1", False)]
    assert "no interface plugin 'no_such_interface'" in results[0].detail


def test_corruptions_cover_every_numeric_field() -> None:
    sample = SipPuffSample(interface="x", pressure=-0.2, buttons=[1, 0])
    kinds = [what for what, _ in corruptions(sample)]
    assert "pressure=nan" in kinds and "pressure=inf" in kinds and "buttons[0]=nan" in kinds and "None" in kinds


class _ForgetsAfterALostDevice(SipPuffDiscretiser):
    def reset(self, *, t_ns):  # type: ignore[no-untyped-def]
        return [self._cut("reset", t_ns)] if self._in_blow else []  # arms the interlock only when a blow is still open


class _Forgets(SipAndPuff):
    def discretiser(self, *, config, instance):  # type: ignore[override]
        return _ForgetsAfterALostDevice(config, instance=instance)


def test_the_kit_fails_a_plugin_whose_device_comes_back_mid_blow_and_opens_a_new_event() -> None:
    """A lost device reads as a release, so the blow is closed before the host's reset: the reset must still arm the interlock."""
    failed = {r.rule: r.detail for r in check_interface(_Forgets()) if not r.ok}
    assert set(failed) == {"C12"} and "after a lost device" in failed["C12"]


class _StuckPedal(SipPuffDiscretiser):
    """After every blow, a timer releases a command that nothing ever ends: the device went quiet, the robot did not."""

    _stuck_at: int | None = None

    def step(self, sample):  # type: ignore[no-untyped-def]
        out = super().step(sample)
        if any(a.end for a in out):
            self._stuck_at = out[-1].origin_ns + 100_000_000
        return out

    def deadline(self):  # type: ignore[no-untyped-def]
        return self._stuck_at

    def tick(self, *, t_ns):  # type: ignore[no-untyped-def]
        if self._stuck_at is None or t_ns < self._stuck_at:
            return []
        self._stuck_at = None
        self.event_id += 1
        return [measured(None, instance=self.instance, action="Soft Puff", label="stuck", event_id=self.event_id, t_ns=t_ns)]


class _Stuck(SipAndPuff):
    def discretiser(self, *, config, instance):  # type: ignore[override]
        return _StuckPedal(config, instance=instance)


def test_the_kit_runs_every_stream_to_the_end_of_its_timers_and_catches_a_stuck_pedal() -> None:
    failed = {r.rule: r.detail for r in check_interface(_Stuck()) if not r.ok}
    assert {"C8", "C14"} <= set(failed)
    assert "after releasing the key, 'Soft Puff' is still in force" in failed["C8"]


class _ResyncsOnARepeat(SipPuffDiscretiser):
    """Takes the device re-sending, right after a reset, the state it held before it for a resync, and carries on with the blow."""

    _held: tuple[float, tuple[int, ...]] | None = None
    _just_reset = False

    def step(self, sample):  # type: ignore[no-untyped-def]
        valid = self._valid(sample)
        if valid and self._just_reset and (sample.pressure, tuple(sample.buttons)) == self._held:
            self._await_neutral = False
        self._just_reset = False
        out = super().step(sample)
        if valid and not self._await_neutral:
            self._held = (sample.pressure, tuple(sample.buttons))
        return out

    def reset(self, *, t_ns):  # type: ignore[no-untyped-def]
        self._just_reset = True
        return super().reset(t_ns=t_ns)


class _Resyncs(SipAndPuff):
    def discretiser(self, *, config, instance):  # type: ignore[override]
        return _ResyncsOnARepeat(config, instance=instance)


def test_the_kit_checks_the_interlock_while_the_device_repeats_its_held_state_after_a_reset() -> None:
    failed = {r.rule: r.detail for r in check_interface(_Resyncs()) if not r.ok}
    assert set(failed) == {"C12"} and "a reset, then the device repeating its held state" in failed["C12"]


class _SwitchesUndeclared(SipAndPuff):
    def traits(self):  # type: ignore[override]
        return InterfaceTraits.from_spec(self.spec)


class _MotionDeclaredASwitch(SipAndPuff):
    def traits(self):  # type: ignore[override]
        return InterfaceTraits.from_spec(self.spec, switches=frozenset({"Hard Puff", "Hard Sip", "Soft Puff"}))


def test_the_kit_checks_the_traits_against_the_mappings_mode_switches() -> None:
    failed = {r.rule: r.detail for r in check_interface(_SwitchesUndeclared()) if not r.ok}
    assert failed == {
        "C13": "task point_robot: the default mapping switches mode with Hard Puff, Hard Sip, which traits().switches does not list"
    }
    failed = {r.rule: r.detail for r in check_interface(_MotionDeclaredASwitch()) if not r.ok}
    assert failed == {"C13": "task point_robot: traits().switches lists Soft Puff, which the default mapping moves with"}


class _Confused(SipAndPuff):
    def generative(self, *, config, instance, impairment):  # type: ignore[override]
        person = super().generative(config=config, instance=instance, impairment=impairment)

        class Person:
            def attempt(self, intended, *, t0_ns, hold_s, rng):  # type: ignore[no-untyped-def]
                return person.attempt("Soft Sip", t0_ns=t0_ns, hold_s=hold_s, rng=rng)

        return Person()


class _NeverLetsGo(SipAndPuff):
    def generative(self, *, config, instance, impairment):  # type: ignore[override]
        person = super().generative(config=config, instance=instance, impairment=impairment)

        class Person:
            def attempt(self, intended, *, t0_ns, hold_s, rng):  # type: ignore[no-untyped-def]
                return person.attempt(intended, t0_ns=t0_ns, hold_s=hold_s, rng=rng)[:-3]  # no ramp down, no release event

        return Person()


class _Unseeded(SipAndPuff):
    def generative(self, *, config, instance, impairment):  # type: ignore[override]
        import numpy as np

        person = super().generative(config=config, instance=instance, impairment=impairment)

        class Person:
            def attempt(self, intended, *, t0_ns, hold_s, rng):  # type: ignore[no-untyped-def]
                return person.attempt(intended, t0_ns=t0_ns, hold_s=hold_s, rng=np.random.default_rng())

        return Person()


@pytest.mark.parametrize(
    ("plugin", "message"),
    [
        (_Confused(), "attempt 1 at 'Hard Puff' (impairment 0.0): the discretiser measured 'Soft Sip'"),
        (_NeverLetsGo(), "attempt 1 at 'Hard Puff' (impairment 0.0): 'Soft Puff' is still in force after the attempt and its timers"),
        (_Unseeded(), "attempts at 'Hard Puff' (impairment 0.0): the same seed gave other samples"),
    ],
)
def test_the_kit_exercises_the_generative_model(plugin: SipAndPuff, message: str) -> None:
    failed = {r.rule: r.detail for r in check_interface(plugin) if not r.ok}
    assert failed.get("C14") == message
