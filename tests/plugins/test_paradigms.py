"""Motion paradigms as the teleoperation layer applies them: momentary, timed latch, self-stop latch, proportional."""

from __future__ import annotations

import warnings

import pytest

from teleassist.model.vocabulary import SNP_POINT_ROBOT
from teleassist.plugins import PARADIGMS, STOP, Drive, Momentary, RobotCommand, TimedLatch, load_interface, paradigm

S = 1_000_000_000
MS = 1_000_000
SWITCHES = frozenset({"Hard Puff", "Hard Sip"})
F = SNP_POINT_ROBOT


def cmd(action: str, event: int, *, magnitude: float = 1.0, end: bool = False) -> RobotCommand:
    return RobotCommand(interface="snp", action=action, event_id=event, magnitude=magnitude, end=end)


def test_momentary_moves_only_while_held_and_fresh() -> None:
    m = paradigm("momentary", mapping=F)
    assert m.step(cmd("Soft Puff", 1), t_ns=0) == Drive("Soft Puff", 1.0)
    assert m.tick(t_ns=150 * MS).moving  # a held command holds for max_silence_s (0.2 s) ...
    assert m.step(cmd("Soft Puff", 1), t_ns=150 * MS).moving  # ... and each repeat refreshes it
    assert m.tick(t_ns=340 * MS).moving
    assert m.step(cmd("", 1), t_ns=340 * MS) == STOP
    assert m.step(cmd("Soft Puff", 1), t_ns=340 * MS) == Drive("Soft Puff", 1.0)
    assert m.step(cmd("", 1, end=True), t_ns=400 * MS) == STOP
    assert not m.tick(t_ns=2 * S).moving


@pytest.mark.parametrize("name", PARADIGMS)
def test_a_dead_upstream_mid_event_stops_every_paradigm_and_late_commands_do_not_resume(name: str) -> None:
    m = paradigm(name, mapping=F, max_silence_s=0.2, latch_s=2.0, lo=0.0, hi=0.3)
    assert m.step(cmd("Soft Puff", 3, magnitude=0.2), t_ns=0).moving
    assert m.tick(t_ns=200 * MS).moving
    assert m.tick(t_ns=200 * MS + 1) == STOP  # no end ever came: stale after 0.2 s, whatever the paradigm
    assert m.tick(t_ns=600 * S) == STOP
    assert m.step(cmd("Soft Puff", 3, magnitude=0.2), t_ns=601 * S) == STOP  # a late burst of that event stays stopped
    m.step(cmd("", 3, end=True), t_ns=602 * S)
    assert m.step(cmd("Soft Puff", 4, magnitude=0.2), t_ns=603 * S).moving or name == "self_stop_latch"


def test_max_silence_is_configurable_per_interface() -> None:
    snp = load_interface("sip_and_puff")
    m = snp.motion(config=snp.config({"max_silence_s": 1.0}))
    m.step(cmd("Soft Puff", 1), t_ns=0)
    assert m.tick(t_ns=S).moving and not m.tick(t_ns=S + 1).moving
    with pytest.raises(ValueError, match="max_silence_s"):
        Momentary(mapping=F, max_silence_s=0.0)


def test_unknown_actions_stop_and_are_counted() -> None:
    m = paradigm("momentary", mapping=F)
    assert m.step(cmd("Soft Puff", 1), t_ns=0).moving
    assert m.step(cmd("Hard Puf", 1), t_ns=1) == STOP  # a typo never moves
    assert m.step(cmd("Forward", 2), t_ns=2) == STOP  # another interface's action neither
    assert m.rejected == 2
    latch = paradigm("self_stop_latch", mapping=F)
    latch.step(cmd("Soft Sip", 1), t_ns=0)
    latch.step(cmd("", 1, end=True), t_ns=1)
    assert latch.step(cmd("Hard Puf", 1), t_ns=2) == STOP and not latch.tick(t_ns=3).moving


def test_switch_actions_come_from_the_mapping_of_the_current_mode() -> None:
    from teleassist.model.vocabulary import POINT_ROBOT, ControlMapping

    # a custom mapping: in mode t the hard puff moves and the soft puff switches
    table = {m: dict(F.table[m]) for m in POINT_ROBOT.modes}
    table["t"] = {"move_p": "Hard Puff", "move_n": "Soft Sip", "mode_r": "Soft Puff", "mode_l": "Hard Sip"}
    custom = ControlMapping(F.interface, POINT_ROBOT, table)
    m = paradigm("momentary", mapping=custom)
    assert m.step(cmd("Hard Puff", 1), t_ns=0, mode="t").moving
    assert m.step(cmd("Soft Puff", 2), t_ns=1, mode="t").switch
    assert m.step(cmd("Hard Puff", 3), t_ns=2, mode="x").switch
    assert m.step(cmd("Soft Puff", 4), t_ns=3, mode="x").moving
    assert m.step(cmd("Soft Puff", 5), t_ns=4).switch  # without the mode, an action that switches anywhere only switches


def test_the_old_constructor_still_works_but_warns() -> None:
    with pytest.warns(DeprecationWarning, match="pass mapping="):
        m = Momentary(switches=SWITCHES)
    assert m.step(cmd("Hard Puff", 1), t_ns=0).switch and m.step(cmd("Soft Puff", 2), t_ns=1).moving
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        paradigm("timed_latch", mapping=F)  # the mapping form does not warn


def test_one_mode_switch_per_blow_then_locked_until_it_ends() -> None:
    m = paradigm("momentary", mapping=F)
    assert m.step(cmd("Soft Puff", 1), t_ns=0).moving  # the pass through the soft band
    assert m.step(cmd("Hard Puff", 1), t_ns=1) == Drive("Hard Puff", 0.0, switch=True)
    assert m.step(cmd("Hard Puff", 1), t_ns=2) == STOP
    assert m.step(cmd("Soft Puff", 1), t_ns=3) == STOP  # the way down: locked
    assert m.step(cmd("", 1, end=True), t_ns=4) == STOP
    assert m.step(cmd("Hard Puff", 2), t_ns=5).switch


@pytest.mark.parametrize("name", PARADIGMS)
def test_the_switch_lock_is_released_only_by_the_end_of_that_event(name: str) -> None:
    m = paradigm(name, mapping=F)
    assert m.step(cmd("Hard Puff", 5), t_ns=0).switch
    assert m.step(cmd("", 4), t_ns=1) == STOP  # a stale no-command of an older event ...
    assert not m.step(cmd("", 4, end=True), t_ns=2).switch  # ... and its end
    assert not m.step(cmd("Hard Puff", 5), t_ns=3).switch  # do not re-arm event 5
    assert m.step(cmd("Hard Sip", 6), t_ns=4).switch  # interleaved: event 6 switches once ...
    assert not m.step(cmd("Hard Puff", 5), t_ns=5).switch  # ... and 5 is still locked
    assert not m.step(cmd("Hard Sip", 6), t_ns=6).switch
    m.step(cmd("", 5, end=True), t_ns=7)
    assert not m.step(cmd("Hard Sip", 6), t_ns=8).switch  # 5's end does not unlock 6
    m.step(cmd("", 6, end=True), t_ns=9)
    assert m.step(cmd("Hard Puff", 7), t_ns=10).switch


def test_a_producer_without_event_ids_ends_its_event_with_a_no_command() -> None:
    m = paradigm("momentary", mapping=F)
    assert m.step(cmd("Hard Puff", 0), t_ns=0).switch
    assert not m.step(cmd("Hard Puff", 0), t_ns=1).switch  # held: still one switch
    assert m.step(cmd("", 0), t_ns=2) == STOP  # released: the unnumbered event ended
    assert m.step(cmd("Hard Puff", 0), t_ns=3).switch  # not locked forever


def test_proportional_rescales_the_magnitude() -> None:
    m = paradigm("proportional", mapping=F, lo=0.002, hi=0.3)
    assert m.step(cmd("Soft Sip", 1, magnitude=0.151), t_ns=0).speed == pytest.approx(0.5)
    assert m.step(cmd("Soft Sip", 1, magnitude=0.3), t_ns=0).speed == 1.0
    assert m.step(cmd("Soft Sip", 1, magnitude=0.002), t_ns=0) == STOP
    with pytest.raises(ValueError, match="need 0 <= lo < hi"):
        paradigm("proportional", mapping=F, lo=0.5, hi=0.3)


def test_timed_latch_keeps_moving_after_the_blow_until_the_timer_or_a_new_blow() -> None:
    m = paradigm("timed_latch", mapping=F, latch_s=2.0)
    m.step(cmd("Soft Puff", 1), t_ns=0)
    assert m.step(cmd("", 1, end=True), t_ns=S // 10).moving
    assert m.tick(t_ns=S).moving
    assert m.tick(t_ns=2 * S) == STOP
    m.step(cmd("Soft Sip", 2), t_ns=3 * S)
    m.step(cmd("", 2, end=True), t_ns=3 * S)
    assert m.step(cmd("Soft Puff", 3), t_ns=4 * S) == STOP  # a new blow stops the latch and is consumed
    assert m.step(cmd("", 3, end=True), t_ns=4 * S) == STOP
    assert m.step(cmd("Soft Puff", 4), t_ns=5 * S).moving


def test_timed_latch_releases_even_if_the_end_of_the_blow_is_lost() -> None:
    m = TimedLatch(mapping=F, latch_s=2.0, max_silence_s=5.0)  # silence limit above the latch, so the latch's own timer decides
    m.step(cmd("Soft Puff", 1), t_ns=0)
    for t in range(1, 20):  # the blow goes on with no command (e.g. deadband) and its end never arrives
        m.step(cmd("", 1), t_ns=t * 100 * MS)
    assert m.tick(t_ns=2 * S - 1).moving
    assert m.tick(t_ns=2 * S) == STOP
    assert m.tick(t_ns=600 * S) == STOP


def test_self_stop_latch_holds_until_the_user_stops_it() -> None:
    m = paradigm("self_stop_latch", mapping=F)
    m.step(cmd("Soft Sip", 1), t_ns=0)
    m.step(cmd("", 1, end=True), t_ns=1)
    assert m.tick(t_ns=3600 * S).moving
    assert m.step(cmd("Hard Puff", 2), t_ns=3600 * S) == STOP  # even a hard puff only stops: no switch while latched
    assert m.step(cmd("", 2, end=True), t_ns=3600 * S) == STOP
    assert m.step(cmd("Hard Puff", 3), t_ns=3601 * S).switch


@pytest.mark.parametrize("name", PARADIGMS)
def test_stop_always_stops(name: str) -> None:
    m = paradigm(name, mapping=F)
    m.step(cmd("Soft Puff", 1, magnitude=0.2), t_ns=0)
    m.step(cmd("", 1, end=True), t_ns=0)
    assert m.stop() == STOP and m.tick(t_ns=1) == STOP
    m.step(cmd("Soft Puff", 2, magnitude=0.2), t_ns=2)
    assert m.stop() == STOP
    assert m.step(cmd("Soft Puff", 2, magnitude=0.2), t_ns=3) == STOP  # the stopped event does not resume by itself


def test_interfaces_build_their_configured_paradigm() -> None:
    snp = load_interface("sip_and_puff")
    m = snp.motion(config=snp.config({"paradigm": "proportional"}))
    assert m.name == "proportional" and (m.lo, m.hi) == (0.002, 0.3)
    assert load_interface("joystick").motion().name == "momentary"
    assert (
        load_interface("head_array")
        .motion(config=load_interface("head_array").config({"paradigm": "timed_latch", "latch_s": 1.5}))
        .latch_ns
        == 1_500_000_000
    )
    with pytest.raises(ValueError, match="unknown motion paradigm 'cruise'"):
        paradigm("cruise", mapping=F)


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


def test_a_command_that_does_not_state_its_magnitude_does_not_move_a_proportional_paradigm() -> None:
    m = paradigm("proportional", mapping=F)
    assert m.step(RobotCommand(interface="snp", action="Soft Puff", event_id=1), t_ns=0) == STOP
    assert paradigm("momentary", mapping=F).step(RobotCommand(interface="snp", action="Soft Puff", event_id=1), t_ns=0).moving


@pytest.mark.parametrize("name", PARADIGMS)
def test_upstream_heartbeats_keep_a_silent_hold_fresh_but_never_revive_a_stale_one(name: str) -> None:
    """An event-driven device is silent while held steady: the host's heartbeats of a live upstream keep the hold."""
    m = paradigm(name, mapping=F, latch_s=5.0, hi=0.3)
    m.step(cmd("Soft Puff", 1, magnitude=0.2), t_ns=0)
    for t in range(1, 30):  # 3 s of steady holding, no command, a heartbeat every 100 ms
        assert m.alive(t_ns=t * 100 * MS).moving
    assert m.tick(t_ns=3100 * MS).moving
    assert m.tick(t_ns=3300 * MS) == STOP  # the heartbeats stopped (upstream dead): 0.2 s later nothing moves
    assert m.alive(t_ns=3400 * MS) == STOP  # and a heartbeat after that does not bring it back
    assert m.step(cmd("Soft Puff", 1, magnitude=0.2), t_ns=3500 * MS) == STOP


def test_an_interface_on_another_robot_takes_its_switches_from_that_robots_mapping() -> None:
    """On the arm the head array's side pads move (roll, yaw, y): its point-robot switches must not make them mode switches."""
    from teleassist.plugins import load_interface
    from teleassist.schemas import RobotCommand
    from teleassist.task.arm6 import default_mapping

    head = load_interface("head_array")
    arm = default_mapping(head.spec)
    m = head.motion(config=head.config(), mapping=arm)
    drive = m.step(RobotCommand(interface="head_array", event_id=1, action="Right", magnitude=1.0), t_ns=1, mode=arm.task.modes[0])
    assert drive.moving and not drive.switch
    drive = m.step(RobotCommand(interface="head_array", event_id=2, action="Switch", magnitude=1.0), t_ns=2, mode=arm.task.modes[0])
    assert drive.switch
