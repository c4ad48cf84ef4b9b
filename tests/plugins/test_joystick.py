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


def test_a_stick_deflected_at_start_is_locked_until_centred() -> None:
    """Neutral-at-start interlock: a stick already pushed (or stuck) when the adapter starts never moves the robot."""
    assert [(a.action, a.label) for a in run([s(0, 0.9, 0.0), s(10, 0.9, 0.0), s(20, 0.0, 0.0), s(30, 0.9, 0.0)])] == [
        ("", "Right (locked)"),
        ("", "Right (locked)"),
        ("", "Centre"),
        ("Right", "Right"),
    ]
    held = run([s(0, 0.0, 0.0, b1=1), s(10, 0.0, 0.0, b1=1), s(20, 0.0, 0.0), s(30, 0.0, 0.0, b1=1)])
    assert [(a.action, a.label) for a in held] == [
        ("", "Button 1 (locked)"),
        ("", "Button 1 (locked)"),
        ("", "Centre"),
        ("Button 1", "Button 1"),
    ]


def test_a_start_up_offset_is_never_adopted_as_the_centre() -> None:
    """The reported hazard: a stick resting at 0.15 at start became the centre, so releasing it to 0 drove Left forever."""
    out = run([s(0, 0.15, 0.0), s(20, 0.08, 0.0), s(40, 0.0, 0.0), *[s(40 + 20 * i, 0.0, 0.0) for i in range(1, 50)]])
    assert not any(a.action for a in out)
    d = PLUGIN.discretiser(instance="js")
    d.step(s(0, 0.15, 0.0))
    assert d.centre == (0.0, 0.0)
    # a stick with a known offset is configured, not guessed
    assert [a.action for a in run([s(0, 0.15, 0.0), s(10, 0.15, 0.0), s(20, 0.5, 0.0)], centre=[0.15, 0.0])] == ["", "", "Right"]


def test_drift_following_is_slow_bounded_and_never_turns_a_release_into_motion() -> None:
    # drift inside the deadzone, 0.0005 per 100 ms (0.005 /s) over 10 s: the centre follows, so the stick never leaves the deadzone
    drift = [s(0, 0, 0), *[s(i * 100, 0.0005 * i, 0.0) for i in range(1, 200)]]
    assert not any(a.action for a in run(drift))
    assert any(a.action for a in run([*drift, s(20_000, 0.06, 0.0)], recenter=False))
    # a slow push to 0.6 over 40 s: the capped follower cannot swallow it, and the release never reads as Left
    push = [s(0, 0, 0), *[s(i * 10, 0.6 * i / 4000, 0.0) for i in range(1, 4001)], *[s(40_000 + i * 10, 0.0, 0.0) for i in range(1, 100)]]
    out = run(push)
    assert "Right" in {a.action for a in out} and "Left" not in {a.action for a in out}
    assert not any(a.action for a in out[-99:])


def test_a_centre_estimate_that_would_leave_the_band_stops_until_centred() -> None:
    # a drift faster than anything real but slower than the cap, with a narrow band: the estimate hits the band edge
    cfg = {"recenter_band": 0.06, "recenter_rate": 0.05, "recenter_tau_s": 0.05}
    ramp = [s(0, 0, 0), *[s(i * 10, 0.0004 * i, 0.0) for i in range(1, 400)]]
    out = run(ramp, **cfg)
    labels = [a.label for a in out]
    assert "centre out of band" in labels and not any(a.action for a in out)
    after = labels[labels.index("centre out of band") + 1 :]
    assert after and all(label == "Right (locked)" for label in after)  # judged from the anchor again, and locked
    assert [a.action for a in run([*ramp, s(4000, 0.0, 0.0), s(4010, 0.5, 0.0)], **cfg)][-2:] == ["", "Right"]
    d = PLUGIN.discretiser(instance="js")
    d.recenter(0.1, 0.0)
    assert d.step(s(0, 0.11, 0.0))[0].action == ""
    with pytest.raises(ValueError, match="more than recenter_band"):
        d.recenter(0.3, 0.0)


def test_the_low_pass_filter_smooths_a_step() -> None:
    step = [s(0, 0, 0), *[s(4 * i, 0.8, 0.0) for i in range(1, 6)]]
    raw = [a.magnitude for a in run(step) if a.action]
    filtered = [a.magnitude for a in run(step, lowpass_hz=5.0) if a.action]
    assert raw[0] == pytest.approx(0.75 / 0.95) and filtered[0] < raw[0] / 2
    assert filtered == sorted(filtered)


def test_one_switch_per_press_and_no_motion_until_the_stick_is_centred() -> None:
    out = run(
        [
            s(0, 0, 0),
            s(10, 0.7, 0.0),
            s(20, 0.7, 0.0, b1=1),
            s(30, 0.7, 0.0, b1=1),
            s(40, 0.7, 0.0),
            s(50, 0, 0),
            s(60, -0.5, 0),
            s(70, 0, 0, b2=1),
        ]
    )
    assert [a.action for a in out] == ["", "Right", "", "Button 1", "", "", "", "", "Left", "", "Button 2"]
    assert [a.label for a in out][4:7] == ["Button 1 held", "Centre", "Right (locked)"]
    assert len({a.event_id for a in out if a.action.startswith("Button")}) == 2


@pytest.mark.parametrize("axes", [[math.nan, 0.0], [0.0, math.inf], [1.5, 0.0], [0.2], None])
def test_garbage_never_moves(axes: object) -> None:
    d = PLUGIN.discretiser(instance="js")
    d.step(s(0, 0.0, 0.0))
    d.step(s(1, 0.6, 0.0))
    out = d.step(JoystickSample(interface="js", axes=axes, buttons=[0, 0]))  # type: ignore[arg-type]
    assert [(a.action, a.label, a.end) for a in out] == [("", "invalid", True)]
    assert d.step(s(10, 0.6, 0.0))[0].action == ""  # motion resumes only from the centre
    assert d.rejected == 1


def test_a_button_held_through_garbage_does_not_switch_again() -> None:
    d = PLUGIN.discretiser(instance="js")
    actions = [a.action for a in d.step(s(0, 0, 0)) + d.step(s(10, 0, 0, b1=1))]
    actions += [a.action for a in d.step(JoystickSample(interface="js", axes=[math.nan, 0.0], buttons=[1, 0]))]
    actions += [a.action for a in d.step(s(30, 0, 0, b1=1)) + d.step(s(40, 0, 0)) + d.step(s(50, 0, 0, b1=1))]
    assert [a for a in actions if a] == ["Button 1", "Button 1"]  # the press before and the new one after the release, never the held one


def test_mode_sets_and_mappings() -> None:
    one_d = PLUGIN.default_mapping(task=POINT_ROBOT)
    assert (one_d.phi("x", "move_p"), one_d.phi("y", "move_n"), one_d.phi("t", "move_p"), one_d.phi("t", "mode_r")) == (
        "Right",
        "Back",
        "Left",
        "Button 1",
    )
    xy = PLUGIN.default_mapping(task=XY_THETA_ROBOT)
    assert (xy.phi("xy", "move_p2"), xy.action("t", "Left")) == ("Forward", "move_p")
    assert PLUGIN.plugin.task(config=PLUGIN.config({"mode_set": "xy_t"})) == XY_THETA_ROBOT
    with pytest.raises(ConfigError, match=r"inner deadzone 0.5 must be below the outer edge 0.4"):
        PLUGIN.config({"inner": 0.5, "outer": 0.4})


def test_from_device_flips_y_and_a_lost_device_is_centred() -> None:
    cfg = PLUGIN.config({"device_axes": [2, 3], "device_buttons": [4, 0]})
    sample = PLUGIN.from_device(DeviceState(device="js0", t_ns=5, axes=(0.0, 0.0, 0.5, 0.25), buttons=(1, 0, 0, 0, 1)), config=cfg)
    assert (sample.axes, sample.buttons, sample.origin_ns) == ([0.5, -0.25], [1, 1], 5)
    lost = PLUGIN.from_device(DeviceState(device="js0", t_ns=6, connected=False))
    assert (lost.axes, lost.buttons) == ([0.0, 0.0], [0, 0])
