"""Joystick discretiser: deadzones rescaled from 0, radial or per axis, re-centring, low-pass, one switch per press, bad input."""

from __future__ import annotations

import math

import pytest

from teleassist.errors import ConfigError
from teleassist.plugins import POINT_ROBOT, DeviceState, JoystickSample, load_interface, play
from teleassist.plugins.joystick import XY_THETA_ROBOT, deadzone, direction

MS = 1_000_000
PLUGIN = load_interface("joystick")


def s(ms: float, x: float, y: float, b1: int = 0, b2: int = 0) -> JoystickSample:
    return JoystickSample(interface="js", axes=[x, y], buttons=[b1, b2], origin_ns=int(ms * MS) + 1)


def run(samples: list[JoystickSample], **config: object) -> list:
    d = PLUGIN.discretiser(config=PLUGIN.config(config), instance="js")
    return [a for p in play(samples, d) for a in p.actions]


def test_inner_and_outer_deadzones_rescale_from_zero() -> None:
    assert deadzone(0.04, 0.0, inner=0.05, outer=1.0, radial=True) == (0.0, 0.0)
    assert deadzone(0.05, 0.0, inner=0.05, outer=1.0, radial=True) == (0.0, 0.0)
    x, _ = deadzone(0.525, 0.0, inner=0.05, outer=1.0, radial=True)
    assert x == pytest.approx(0.5)
    assert deadzone(0.95, 0.0, inner=0.05, outer=0.9, radial=True)[0] == 1.0


def test_radial_and_axial_deadzones_differ_on_a_diagonal() -> None:
    # 0.04 on each axis: inside a 0.05 axial deadzone on both, but |v| = 0.057 is outside the radial one
    assert deadzone(0.04, 0.04, inner=0.05, outer=1.0, radial=False) == (0.0, 0.0)
    rx, ry = deadzone(0.04, 0.04, inner=0.05, outer=1.0, radial=True)
    assert rx > 0 and rx == pytest.approx(ry)
    ax, ay = deadzone(0.5, 0.02, inner=0.05, outer=1.0, radial=False)
    assert ay == 0.0 and ax == pytest.approx(0.45 / 0.95)


def test_the_dominant_axis_names_the_direction() -> None:
    assert direction(0.5, 0.2) == ("Right", 0.5)
    assert direction(-0.1, -0.3) == ("Back", 0.3)
    assert direction(0.3, 0.3)[0] == "Right"
    assert direction(0.0, 0.0) == ("", 0.0)


def test_a_deflection_is_one_event_ended_at_the_centre() -> None:
    out = run([s(0, 0, 0), s(10, 0.6, 0.1), s(20, 0.2, 0.7), s(30, 0.01, 0.0)])
    assert [(a.action, a.event_id, a.end) for a in out] == [("", 0, False), ("Right", 1, False), ("Forward", 1, False), ("", 1, True)]
    assert out[1].magnitude == pytest.approx((math.hypot(0.6, 0.1) - 0.05) / 0.95 * 0.6 / math.hypot(0.6, 0.1))


def test_recentring_adopts_the_resting_offset_and_follows_slow_drift() -> None:
    # a stick that rests at +0.08: without re-centring that is motion, with it that is the centre
    assert [a.action for a in run([s(0, 0.08, 0.0), s(10, 0.08, 0.0)], recenter=False)] == ["Right", "Right"]
    assert [a.action for a in run([s(0, 0.08, 0.0), s(10, 0.08, 0.0)])] == ["", ""]
    # drift inside the deadzone, 0.001 per 100 ms over 10 s: the centre follows it, so the stick never leaves the deadzone
    drift = [s(i * 100, 0.001 * i, 0.0) for i in range(100)]
    assert not any(a.action for a in run(drift))
    assert any(a.action for a in run(drift, recenter=False))
    d = PLUGIN.discretiser(instance="js")
    d.recenter(0.3, 0.0)
    assert d.step(s(0, 0.31, 0.0))[0].action == ""


def test_the_low_pass_filter_smooths_a_step() -> None:
    step = [s(0, 0, 0), *[s(4 * i, 0.8, 0.0) for i in range(1, 6)]]
    raw = [a.magnitude for a in run(step) if a.action]
    filtered = [a.magnitude for a in run(step, lowpass_hz=5.0) if a.action]
    assert raw[0] == pytest.approx(0.75 / 0.95) and filtered[0] < raw[0] / 2
    assert filtered == sorted(filtered)


def test_one_switch_per_press_and_no_motion_until_the_stick_is_centred() -> None:
    out = run([s(0, 0, 0), s(10, 0.7, 0.0), s(20, 0.7, 0.0, b1=1), s(30, 0.7, 0.0, b1=1), s(40, 0.7, 0.0), s(50, 0, 0), s(60, -0.5, 0), s(70, 0, 0, b2=1)])
    assert [a.action for a in out] == ["", "Right", "", "Button 1", "", "", "", "", "Left", "", "Button 2"]
    assert [a.label for a in out][4:7] == ["Button 1 held", "Centre", "Right (locked)"]
    assert len({a.event_id for a in out if a.action.startswith("Button")}) == 2


@pytest.mark.parametrize("axes", [[math.nan, 0.0], [0.0, math.inf], [1.5, 0.0], [0.2], None])
def test_garbage_never_moves(axes: object) -> None:
    d = PLUGIN.discretiser(instance="js")
    d.step(s(0, 0.6, 0.0))
    out = d.step(JoystickSample(interface="js", axes=axes, buttons=[0, 0]))  # type: ignore[arg-type]
    assert [(a.action, a.label, a.end) for a in out] == [("", "invalid", True)]
    assert d.step(s(10, 0.6, 0.0))[0].action == ""  # motion resumes only from the centre
    assert d.rejected == 1


def test_mode_sets_and_mappings() -> None:
    one_d = PLUGIN.default_mapping(task=POINT_ROBOT)
    assert (one_d.phi("x", "move_p"), one_d.phi("y", "move_n"), one_d.phi("t", "move_p"), one_d.phi("t", "mode_r")) == ("Right", "Back", "Left", "Button 1")
    xy = PLUGIN.default_mapping(task=XY_THETA_ROBOT)
    assert (xy.phi("xy", "move_p2"), xy.action("t", "Left")) == ("Forward", "move_p")
    assert PLUGIN.plugin.task(config=PLUGIN.config({"mode_set": "xy_t"})) == XY_THETA_ROBOT
    with pytest.raises(ConfigError, match="inner deadzone 0.5 must be below the outer edge 0.4"):
        PLUGIN.config({"inner": 0.5, "outer": 0.4})


def test_from_device_flips_y_and_a_lost_device_is_centred() -> None:
    cfg = PLUGIN.config({"device_axes": [2, 3], "device_buttons": [4, 0]})
    sample = PLUGIN.from_device(DeviceState(device="js0", t_ns=5, axes=(0.0, 0.0, 0.5, 0.25), buttons=(1, 0, 0, 0, 1)), config=cfg)
    assert (sample.axes, sample.buttons, sample.origin_ns) == ([0.5, -0.25], [1, 1], 5)
    lost = PLUGIN.from_device(DeviceState(device="js0", t_ns=6, connected=False))
    assert (lost.axes, lost.buttons) == ([0.0, 0.0], [0, 0])
