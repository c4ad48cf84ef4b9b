"""Motion paradigms as the teleoperation layer applies them: momentary, timed latch, self-stop latch, proportional."""

from __future__ import annotations

import pytest

from teleassist.plugins import STOP, Drive, RobotCommand, load_interface, paradigm

S = 1_000_000_000
SWITCHES = frozenset({"Hard Puff", "Hard Sip"})


def cmd(action: str, event: int, *, magnitude: float = 1.0, end: bool = False) -> RobotCommand:
    return RobotCommand(interface="snp", action=action, event_id=event, magnitude=magnitude, end=end)


def test_momentary_moves_only_while_held() -> None:
    m = paradigm("momentary", switches=SWITCHES)
    assert m.step(cmd("Soft Puff", 1), t_ns=0) == Drive("Soft Puff", 1.0)
    assert m.tick(t_ns=S).moving
    assert m.step(cmd("", 1), t_ns=S) == STOP
    assert m.step(cmd("Soft Puff", 1), t_ns=S) == Drive("Soft Puff", 1.0)
    assert m.step(cmd("", 1, end=True), t_ns=S) == STOP
    assert not m.tick(t_ns=2 * S).moving


def test_one_mode_switch_per_blow_then_locked_until_it_ends() -> None:
    m = paradigm("momentary", switches=SWITCHES)
    assert m.step(cmd("Soft Puff", 1), t_ns=0).moving  # the pass through the soft band
    assert m.step(cmd("Hard Puff", 1), t_ns=1) == Drive("Hard Puff", 0.0, switch=True)
    assert m.step(cmd("Hard Puff", 1), t_ns=2) == STOP
    assert m.step(cmd("Soft Puff", 1), t_ns=3) == STOP  # the way down: locked
    assert m.step(cmd("", 1, end=True), t_ns=4) == STOP
    assert m.step(cmd("Hard Puff", 2), t_ns=5).switch


def test_proportional_rescales_the_magnitude() -> None:
    m = paradigm("proportional", switches=SWITCHES, lo=0.002, hi=0.3)
    assert m.step(cmd("Soft Sip", 1, magnitude=0.151), t_ns=0).speed == pytest.approx(0.5)
    assert m.step(cmd("Soft Sip", 1, magnitude=0.3), t_ns=0).speed == 1.0
    assert m.step(cmd("Soft Sip", 1, magnitude=0.002), t_ns=0) == STOP
    with pytest.raises(ValueError, match="need 0 <= lo < hi"):
        paradigm("proportional", switches=SWITCHES, lo=0.5, hi=0.3)


def test_timed_latch_keeps_moving_after_the_blow_until_the_timer_or_a_new_blow() -> None:
    m = paradigm("timed_latch", switches=SWITCHES, latch_s=2.0)
    m.step(cmd("Soft Puff", 1), t_ns=0)
    assert m.step(cmd("", 1, end=True), t_ns=S // 10).moving
    assert m.tick(t_ns=S).moving
    assert m.tick(t_ns=2 * S) == STOP
    m.step(cmd("Soft Sip", 2), t_ns=3 * S)
    m.step(cmd("", 2, end=True), t_ns=3 * S)
    assert m.step(cmd("Soft Puff", 3), t_ns=4 * S) == STOP  # a new blow stops the latch and is consumed
    assert m.step(cmd("", 3, end=True), t_ns=4 * S) == STOP
    assert m.step(cmd("Soft Puff", 4), t_ns=5 * S).moving


def test_self_stop_latch_holds_until_the_user_stops_it() -> None:
    m = paradigm("self_stop_latch", switches=SWITCHES)
    m.step(cmd("Soft Sip", 1), t_ns=0)
    m.step(cmd("", 1, end=True), t_ns=1)
    assert m.tick(t_ns=3600 * S).moving
    assert m.step(cmd("Hard Puff", 2), t_ns=3600 * S) == STOP  # even a hard puff only stops: no switch while latched
    assert m.step(cmd("", 2, end=True), t_ns=3600 * S) == STOP
    assert m.step(cmd("Hard Puff", 3), t_ns=3601 * S).switch


@pytest.mark.parametrize("name", ["momentary", "timed_latch", "self_stop_latch", "proportional"])
def test_stop_always_stops(name: str) -> None:
    m = paradigm(name, switches=SWITCHES)
    m.step(cmd("Soft Puff", 1, magnitude=0.2), t_ns=0)
    m.step(cmd("", 1, end=True), t_ns=0)
    assert m.stop() == STOP and m.tick(t_ns=1) == STOP


def test_interfaces_build_their_configured_paradigm() -> None:
    snp = load_interface("sip_and_puff")
    m = snp.motion(config=snp.config({"paradigm": "proportional"}))
    assert m.name == "proportional" and (m.lo, m.hi) == (0.002, 0.3)
    assert load_interface("joystick").motion().name == "momentary"
    assert load_interface("head_array").motion(config=load_interface("head_array").config({"paradigm": "timed_latch", "latch_s": 1.5})).latch_ns == 1_500_000_000
    with pytest.raises(ValueError, match="unknown motion paradigm 'cruise'"):
        paradigm("cruise", switches=SWITCHES)


def test_raw_to_task_action_the_way_the_teleoperation_layer_chains_it() -> None:
    """Keyboard → raw samples → discretiser → command (no assistance) → paradigm → f(mode): a hard puff switches x→y once."""
    from teleassist.plugins import POINT_ROBOT, KeyEvent, command_of, play

    snp = load_interface("sip_and_puff")
    kb, disc, motion, f = snp.keyboard(), snp.discretiser(), snp.motion(), snp.default_mapping(task=POINT_ROBOT)
    samples = kb.handle(KeyEvent(key="1", down=True, t_ns=0))
    for i in range(1, 150):
        samples += kb.tick(t_ns=i * 4_000_000)
    samples += kb.handle(KeyEvent(key="1", down=False, t_ns=600_000_000))
    for i in range(151, 300):
        samples += kb.tick(t_ns=i * 4_000_000)
    mode, moved = "x", []
    for played in play(samples, disc):
        for action in played.actions:
            drive = motion.step(command_of(action), t_ns=action.origin_ns)
            if drive.switch:
                assert f.action(mode, drive.phi) == "mode_r"
                mode = POINT_ROBOT.modes[(POINT_ROBOT.modes.index(mode) + 1) % 3]
            elif drive.moving:
                moved.append(f.action(mode, drive.phi))
    assert mode == "y"  # exactly one switch for the whole blow
    assert set(moved) == {"move_p"}  # the pass through the soft band on the way up moved +x (no ramp window by default)
