"""Keyboard emulations (key events in, raw samples out) and calibration recipes."""

from __future__ import annotations

import itertools

import msgspec
import pytest

from teleassist.plugins import POINT_ROBOT, KeyEvent, load_interface, play
from teleassist.plugins.sip_and_puff.keyboard import STEP

MS = 1_000_000


def drive(name: str, keys: list[tuple[int, str, bool]], until_ms: int) -> list:
    """Press and release keys at the given times (ms) while ticking at the emulation's rate; return all raw samples."""
    plugin = load_interface(name)
    kb = plugin.keyboard()
    step = int(1000 / kb.rate_hz)
    events = sorted(keys)
    samples = []
    for t in range(0, until_ms, step):
        while events and events[0][0] <= t:
            _, key, down = events.pop(0)
            samples += kb.handle(KeyEvent(key=key, down=down, t_ns=t * MS))
        samples += kb.tick(t_ns=t * MS)
    return samples


def test_key_events_arrive_as_json_from_a_browser() -> None:
    event = msgspec.json.decode(b'{"key": "ArrowUp", "down": true, "t_ns": 5}', type=KeyEvent)
    assert event == KeyEvent(key="ArrowUp", down=True, t_ns=5)


def test_sip_and_puff_keyboard_ramps_like_the_breeze_and_releases() -> None:
    samples = drive("sip_and_puff", [(0, "Shift", True), (0, "ArrowUp", True), (800, "ArrowUp", False)], 1200)
    pressures = [s.pressure for s in samples]
    assert min(pressures) == pytest.approx(-0.75)  # the middle of the default hard band
    steps = {round(abs(b - a), 6) for a, b in itertools.pairwise(pressures) if a != b}
    assert max(steps) <= round(STEP, 6)
    assert samples[-1].buttons == [0, 0] and samples[-1].pressure == 0.0
    d = load_interface("sip_and_puff").discretiser()
    firsts = list(dict.fromkeys(a.action for p in play(samples, d) for a in p.actions if a.action))
    assert firsts == ["Soft Puff", "Hard Puff"]  # a hard blow passes the soft band, as a real one does
    samples = drive("sip_and_puff", [(0, "4", True), (400, "4", False)], 800)
    d = load_interface("sip_and_puff").discretiser()
    assert {a.action for p in play(samples, d) for a in p.actions} == {"", "Soft Sip"}


def test_the_steady_device_sends_nothing() -> None:
    kb = load_interface("sip_and_puff").keyboard()
    kb.handle(KeyEvent(key="3", down=True, t_ns=0))
    for t in range(1, 100):
        kb.tick(t_ns=t * 4 * MS)
    assert kb.tick(t_ns=10**9) == []


def test_joystick_keyboard() -> None:
    samples = drive(
        "joystick", [(0, "ArrowLeft", True), (50, "Shift", True), (100, "ArrowLeft", False), (150, " ", True), (200, " ", False)], 300
    )
    assert [(s.axes, s.buttons) for s in samples] == [
        ([0.0, 0.0], [0, 0]),
        ([-1.0, 0.0], [0, 0]),
        ([-0.5, 0.0], [0, 0]),
        ([0.0, 0.0], [0, 0]),
        ([0.0, 0.0], [1, 0]),
        ([0.0, 0.0], [0, 0]),
    ]


def test_head_array_keyboard_rehearses_a_lost_signal() -> None:
    samples = drive("head_array", [(0, "ArrowDown", True), (50, "Escape", True), (100, "Escape", False), (150, "ArrowDown", False)], 200)
    assert [(s.pads[0], s.signal_ok) for s in samples] == [(0.0, True), (1.0, True), (1.0, False), (1.0, True), (0.0, True)]
    d = load_interface("head_array").discretiser()
    assert [a.action for p in play(samples, d) for a in p.actions] == ["", "Forward", "", "", ""]


@pytest.mark.parametrize("name", ["sip_and_puff", "joystick", "head_array"])
def test_calibration_recipes_follow_the_study_protocol(name: str) -> None:
    plugin = load_interface(name)
    recipe = plugin.calibration(task=POINT_ROBOT)
    phase1 = recipe.prompts(phase=1, participant="P01", interface=name, seed=3)
    phase2 = recipe.prompts(phase=2, participant="P01", interface=name, seed=3)
    assert len(phase1) == 6 * 12 and {p.block for p in phase1} == set(range(6))
    assert all(
        {(p.mode, p.target) for p in phase1 if p.block == b} == {(m, a) for m in POINT_ROBOT.modes for a in POINT_ROBOT.actions}
        for b in range(6)
    )
    assert len(phase2) == 15 * len(plugin.spec) and {p.target for p in phase2} == set(plugin.spec.actions)
    assert [p.prompt_id for p in phase1] == list(range(72))
    assert recipe.prompts(phase=1, participant="P01", interface=name, seed=3) == phase1
    assert recipe.prompts(phase=1, participant="P01", interface=name, seed=4) != phase1


def test_the_sip_and_puff_recipe_uses_the_study_pictures_and_keys() -> None:
    recipe = load_interface("sip_and_puff").calibration(task=POINT_ROBOT)
    assert recipe.keys == {"1": "Hard Puff", "2": "Hard Sip", "3": "Soft Puff", "4": "Soft Sip"}
    assert {(i.mode, i.action): i.text for i in recipe.phase1}[("t", "move_p")] == "counterclockwise"
    assert recipe.phase2_window_s == 4.0 and recipe.requeue_unanswered
