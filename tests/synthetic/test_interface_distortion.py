"""An interface's own p(φm|φi): its generative model through its real discretiser, and what one attempt measured."""

from __future__ import annotations

import numpy as np
import pytest

from teleassist.plugins import attempt_action, load_interface, measured, play
from teleassist.schemas import HeadArraySample, SipPuffSample
from teleassist.synthetic.distortion import interface_distortion

BUILTINS = ["sip_and_puff", "joystick", "head_array"]


@pytest.mark.parametrize("name", BUILTINS)
def test_a_clean_person_is_measured_as_meant_and_impairment_spreads_the_rows(name: str) -> None:
    plugin = load_interface(name)
    clean = interface_distortion(plugin, impairment=0.0, attempts=30, seed=1)
    assert np.array_equal(clean.counts, 30 * np.eye(len(plugin.spec.actions), dtype=np.int64)) and not clean.silent.any()
    mild, severe = (interface_distortion(plugin, impairment=eta, attempts=150, seed=1).matrix() for eta in (0.1, 1.0))
    assert np.allclose(mild.sum(axis=1), 1.0) and np.diag(severe).mean() < np.diag(mild).mean() - 0.2


def test_the_monte_carlo_is_seeded() -> None:
    plugin = load_interface("joystick")
    a, b, c = (interface_distortion(plugin, impairment=0.6, attempts=50, seed=s) for s in (4, 4, 5))
    assert np.array_equal(a.counts, b.counts) and not np.array_equal(a.counts, c.counts)
    seq = np.random.SeedSequence(9)
    assert np.array_equal(
        interface_distortion(plugin, impairment=0.6, attempts=20, seed=seq).counts,
        interface_distortion(plugin, impairment=0.6, attempts=20, seed=seq).counts,
    )  # a sequence handed twice repeats


def test_each_interfaces_errors_are_its_own() -> None:
    """The neighbours each interface confuses: a stick drifts to the neighbouring direction, never into a button; a head lands on a neighbouring pad."""
    js = load_interface("joystick")
    p = interface_distortion(js, impairment=0.8, attempts=200, seed=2).counts
    right, left, fwd, button = (js.spec.index(a) for a in ("Right", "Left", "Forward", "Button 1"))
    assert p[right, fwd] > p[right, left] and p[right, button] == 0 and p[button, right] == 0
    ha = load_interface("head_array")
    q = interface_distortion(ha, impairment=0.8, attempts=200, seed=2).counts
    lpad, rpad = ha.spec.index("Left"), ha.spec.index("Right")
    assert q[lpad, rpad] == 0 and q[lpad, ha.spec.index("Forward")] > 0  # the side pads are not neighbours; the back pad is


def test_what_one_attempt_measured() -> None:
    snp = load_interface("sip_and_puff")
    levels = [-0.1, -0.25, -0.6, -1.0, -0.6, -0.25, -0.1]  # a hard puff through the soft band both ways
    blow = [SipPuffSample(interface="s", pressure=v, buttons=[1, 0], origin_ns=(i + 1) * 4_000_000) for i, v in enumerate(levels)]
    blow.append(SipPuffSample(interface="s", pressure=0.0, buttons=[0, 0], origin_ns=40_000_000))
    actions = [a for p in play(blow, snp.discretiser()) for a in p.actions]
    assert next(a.action for a in actions if a.action) == "Soft Puff" and attempt_action(actions) == "Hard Puff"

    ha = load_interface("head_array")

    def pad(ms: int, back: float) -> HeadArraySample:
        return HeadArraySample(interface="h", pads=[back, 0.0, 0.0], origin_ns=ms * 1_000_000)

    tap_then_push = [pad(0, 0), pad(20, 1), pad(60, 0), pad(160, 1), pad(900, 1), pad(920, 0)]  # auto-toggle: the tap, then reverse
    actions = [a for p in play(tap_then_push, ha.discretiser()) for a in p.actions]
    assert {a.action for a in actions} - {""} == {"Forward", "Reverse"} and attempt_action(actions) == "Reverse"
    assert attempt_action([measured(None, instance="x", label="Zero Band")]) == ""
