"""Head array: switch and proportional pads, reverse by auto-toggle or double-click, the SNP-like mapping, lost signal = stop."""

from __future__ import annotations

import math

import pytest

from teleassist.plugins import POINT_ROBOT, DeviceState, HeadArraySample, load_interface, play

MS = 1_000_000
PLUGIN = load_interface("head_array")


def s(ms: float, back: float = 0.0, left: float = 0.0, right: float = 0.0, switch: bool = False, ok: bool = True) -> HeadArraySample:
    return HeadArraySample(interface="ha", pads=[back, left, right], switch=switch, signal_ok=ok, origin_ns=int(ms * MS) + 1)


def presses(samples: list[HeadArraySample], **config: object) -> list[str]:
    """The command of each event (its first sample)."""
    d = PLUGIN.discretiser(config=PLUGIN.config(config), instance="ha")
    firsts: dict[int, str] = {}
    for p in play(samples, d):
        for a in p.actions:
            if a.action:
                firsts.setdefault(a.event_id, a.action)
    return list(firsts.values())


def back_push(t0: float, hold: float = 100.0) -> list[HeadArraySample]:
    return [s(t0, back=1.0), s(t0 + hold)]


def test_the_back_pad_drives_and_the_side_pads_and_switch_are_one_event_each() -> None:
    stream = [s(0), *back_push(10), s(200, left=1.0), s(210, left=1.0), s(300), s(400, switch=True), s(410, switch=True), s(500)]
    assert presses(stream) == ["Forward", "Left", "Switch"]
    d = PLUGIN.discretiser(instance="ha")
    assert [a.action for p in play(stream, d) for a in p.actions].count("Switch") == 1


def test_auto_toggle_reverses_a_second_push_within_the_window() -> None:
    stream = [s(0), *back_push(10), *back_push(1000), *back_push(1500), *back_push(5000)]
    assert presses(stream) == ["Forward", "Reverse", "Forward", "Forward"]
    assert presses([s(0), *back_push(10), *back_push(400)], toggle_s=0.25) == ["Forward", "Forward"]


def test_double_click_reverses_only_the_second_of_two_quick_pushes() -> None:
    stream = [s(0), *back_push(10, 50), *back_push(200, 300), *back_push(2000)]
    assert presses(stream, reverse="double_click") == ["Forward", "Reverse", "Forward"]


def test_proportional_pads_set_the_magnitude_from_the_threshold() -> None:
    d = PLUGIN.discretiser(config=PLUGIN.config({"pads": "proportional", "threshold": 0.2}), instance="ha")
    mags = [p.actions[-1].magnitude for p in play([s(0, back=0.1), s(10, back=0.6), s(20, back=1.0)], d)]
    assert mags == [0.0, pytest.approx(0.5), 1.0]


def test_the_strongest_pad_drives_and_moving_to_another_pad_starts_a_new_event() -> None:
    d = PLUGIN.discretiser(instance="ha")
    out = [a for p in play([s(0), s(5, back=1.0, left=0.6), s(10, left=1.0), s(20)], d) for a in p.actions]
    assert [(a.action, a.event_id, a.end) for a in out] == [
        ("", 0, False),
        ("Forward", 1, False),
        ("", 1, True),
        ("Left", 2, False),
        ("", 2, True),
    ]


def test_a_lost_signal_stops_and_nothing_resumes_until_everything_is_released() -> None:
    """Also: the direction is forgotten, so the push after the fault is Forward even within the auto-toggle window."""
    d = PLUGIN.discretiser(instance="ha")
    out = [
        a
        for p in play([s(0), s(5, back=1.0), s(10, back=1.0, ok=False), s(20, back=1.0), s(30, back=1.0), s(40), s(50, back=1.0)], d)
        for a in p.actions
    ]
    assert [(a.action, a.label, a.end) for a in out] == [
        ("", "Released", False),
        ("Forward", "Forward", False),
        ("", "signal lost", True),
        ("", "waiting for release", False),
        ("", "waiting for release", False),
        ("", "Released", False),
        ("Forward", "Forward", False),
    ]


def test_a_lost_device_is_a_lost_signal() -> None:
    sample = PLUGIN.from_device(DeviceState(device="ha0", t_ns=1, connected=False))
    assert sample.signal_ok is False
    pads = PLUGIN.from_device(
        DeviceState(device="ha0", t_ns=1, axes=(1.0, -1.0, 0.5), buttons=(0, 0, 0, 1)), config=PLUGIN.config({"source": "axes"})
    )
    assert (pads.pads, pads.switch) == ([1.0, 0.0, 0.5], True)


@pytest.mark.parametrize("rest", [0.0, -1.0])
def test_axis_pads_at_rest_never_push(rest: float) -> None:
    """A centred axis (0) and a pad resting at its configured rest read as proximity 0, and 0 is never active."""
    cfg = PLUGIN.config({"source": "axes", "pads": "proportional", "axis_rest": [rest, rest, rest]})
    at_rest = PLUGIN.from_device(DeviceState(device="ha0", t_ns=1, axes=(rest, rest, rest), buttons=(0, 0, 0, 0)), config=cfg)
    assert at_rest.pads == [0.0, 0.0, 0.0]
    short = PLUGIN.from_device(DeviceState(device="ha0", t_ns=1, axes=(0.0,), buttons=()), config=cfg)
    assert short.pads[1:] == [0.0, 0.0]  # pads the device does not report are at rest
    d = PLUGIN.discretiser(config=cfg, instance="ha")
    assert not any(a.action for a in d.step(at_rest) + d.step(at_rest))
    full = PLUGIN.from_device(DeviceState(device="ha0", t_ns=2, axes=(1.0, rest, rest), buttons=(0, 0, 0, 0)), config=cfg)
    assert [a.action for a in d.step(full)] == ["Forward"]


def test_a_centred_axis_with_the_default_threshold_is_not_a_push() -> None:
    """The reported hazard: axis 0 read as 0.5 proximity, exactly the default threshold, was Forward at full speed."""
    d = PLUGIN.discretiser(instance="ha")
    d.step(s(0))
    assert d.step(s(10, back=0.5))[0].action == ""  # at the threshold is not above it
    assert d.step(s(20, back=0.51))[0].action == "Forward"
    with pytest.raises(Exception, match=r"threshold 0.0 must be above 0"):
        PLUGIN.config({"threshold": 0.0})


def test_a_head_already_on_a_pad_at_start_does_nothing_until_released() -> None:
    d = PLUGIN.discretiser(instance="ha")
    out = [a for p in play([s(0, back=1.0), s(10, back=1.0), s(20, switch=True), s(30), s(40, back=1.0)], d) for a in p.actions]
    assert [(a.action, a.label) for a in out] == [
        ("", "waiting for release"),
        ("", "waiting for release"),
        ("", "waiting for release"),
        ("", "Released"),
        ("Forward", "Forward"),
    ]


@pytest.mark.parametrize("pads", [[math.nan, 0.0, 0.0], [0.0, 2.0, 0.0], [0.0, 0.0], None])
def test_garbage_never_moves(pads: object) -> None:
    d = PLUGIN.discretiser(instance="ha")
    d.step(s(0))
    d.step(s(0, back=1.0))
    out = d.step(HeadArraySample(interface="ha", pads=pads))  # type: ignore[arg-type]
    assert [(a.action, a.label, a.end) for a in out] == [("", "invalid", True)]
    assert d.step(s(10, back=1.0))[0].action == ""
    assert d.rejected == 1


def test_snp_like_mapping_for_the_one_axis_robot() -> None:
    f = PLUGIN.default_mapping(task=POINT_ROBOT)
    for mode in POINT_ROBOT.modes:
        assert [f.phi(mode, a) for a in POINT_ROBOT.actions] == ["Forward", "Reverse", "Right", "Left"]
    assert f.action("x", "Switch") is None


def test_a_reset_with_nothing_open_still_waits_for_a_release() -> None:
    d = PLUGIN.discretiser(instance="ha")
    d.step(s(0))
    assert d.reset(t_ns=MS) == []
    assert [(a.action, a.label) for a in d.step(s(10, back=1.0))] == [
        ("", "waiting for release")
    ]  # the device came back with a head on the pad
    d.step(s(20))
    assert [a.action for a in d.step(s(30, back=1.0))] == ["Forward"]
