"""Continuous point-robot dynamics: path constraint, cyclic mode switches, one switch per blow, snapping, outcome."""

from __future__ import annotations

import math

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teleassist.model.vocabulary import POINT_ROBOT, SIP_AND_PUFF, SNP_POINT_ROBOT
from teleassist.schemas import RobotState, TrialEvent, encode
from teleassist.task import NO_INPUT, DynamicsParams, PointRobot, PointRobotState, RobotInput, Trial, make_trial, trial_grid

GRID = trial_grid()
HP, HS, SP, SS = (SIP_AND_PUFF.index(a) for a in ("Hard Puff", "Hard Sip", "Soft Puff", "Soft Sip"))


def drive_optimally(robot: PointRobot, state: PointRobotState) -> PointRobotState:
    """Hold f(a*) of the current state until the discrete state changes, one blow per discrete step."""
    event = 0
    while not robot.at_goal(state):
        phi = int(SNP_POINT_ROBOT.phi_of[state.mode, robot.optimal_action(state)])
        here, event = robot.discrete_state(state), event + 1
        for _ in range(10_000):
            state = robot.step(state, RobotInput(phi, event))
            if robot.discrete_state(state) != here:
                break
        state = robot.step(state, RobotInput(NO_INPUT, event, end=True))
    return state


def on_path(robot: PointRobot, s: PointRobotState) -> bool:
    points = robot.waypoints
    a = points[s.location]
    if s.location == len(points) - 1:
        return (s.x, s.y) == a
    b = points[s.location + 1]
    within = min(a[0], b[0]) <= s.x <= max(a[0], b[0]) and min(a[1], b[1]) <= s.y <= max(a[1], b[1])
    return within and (s.x == a[0] or s.y == a[1])


inputs = st.lists(
    st.tuples(st.integers(NO_INPUT, len(SIP_AND_PUFF) - 1), st.integers(0, 6), st.booleans(), st.integers(1, 40)),
    min_size=1,
    max_size=60,
)


@settings(max_examples=60, deadline=None)
@given(trial_index=st.integers(0, len(GRID) - 1), commands=inputs)
def test_any_input_keeps_the_robot_on_its_path(trial_index: int, commands: list[tuple[int, int, bool, int]]) -> None:
    trial = GRID[trial_index]
    robot = PointRobot(trial)
    s = robot.reset()
    lo, hi = sorted((trial.start_orientation, trial.goal_orientation))
    for phi, event, end, repeat in commands:
        for _ in range(repeat):
            before = s
            s = robot.step(s, RobotInput(phi, event, end))
            assert on_path(robot, s)
            assert s.location >= before.location
            assert lo <= s.theta <= hi and (not s.oriented or s.theta == trial.goal_orientation)
            assert (
                s.theta == trial.start_orientation
                or (s.location == trial.turn_corner and s.mode == POINT_ROBOT.mode_index("t"))
                or s.oriented
            )
            # mode switches are cyclic, one step at a time, and counted
            assert (s.mode - before.mode) % 3 in (0, 1, 2)
            assert s.mode_switches - before.mode_switches == int(s.mode != before.mode)
            # velocity only along the active mode's axis and forward
            if s.mode == POINT_ROBOT.mode_index("t"):
                assert s.vx == s.vy == 0 and s.omega * trial.rotation_sign >= 0
            else:
                assert (
                    s.omega == 0
                    and (s.vx == 0 or s.mode == POINT_ROBOT.mode_index("x"))
                    and (s.vy == 0 or s.mode == POINT_ROBOT.mode_index("y"))
                )
            assert s.steps >= before.steps


@pytest.mark.parametrize("trial", GRID[::11], ids=lambda t: t.name)
def test_driving_the_optimal_plan_reaches_the_goal_in_the_optimal_counts(trial) -> None:
    robot = PointRobot(trial)
    s = drive_optimally(robot, robot.reset())
    outcome = robot.outcome(s)
    assert outcome.success and outcome.final_distance == 0.0
    assert outcome.mode_switches == robot.graph.optimal_mode_switches()
    assert outcome.steps == robot.graph.optimal_steps()
    length = sum(abs(b[0] - a[0]) + abs(b[1] - a[1]) for a, b in zip(trial.waypoints, trial.waypoints[1:]))
    ideal = length / 3.9 + abs(trial.goal_orientation - trial.start_orientation) / 1.56
    switch_ticks = outcome.mode_switches * 2 * 0.01  # the switching tick and the end-of-blow tick
    assert ideal - 0.1 <= outcome.time_s - switch_ticks <= ideal + 0.01 * (trial.turns + 2) * 2


def test_a_held_hard_puff_switches_once_and_locks_its_blow() -> None:
    robot = PointRobot(make_trial(turns=3, start_mode="y"))  # first segment x, towards -x: Soft Sip moves
    s = robot.reset()
    for _ in range(50):
        s = robot.step(s, RobotInput(HP, event_id=1))
    assert (POINT_ROBOT.modes[s.mode], s.mode_switches) == ("t", 1)
    # the ramp down of the same blow passes through the soft band: locked, nothing happens
    for phi in (SS, SP, SS):
        s2 = robot.step(s, RobotInput(phi, event_id=1))
        assert (s2.x, s2.y, s2.theta, s2.mode) == (s.x, s.y, s.theta, s.mode)
    s = robot.step(s, RobotInput(NO_INPUT, event_id=1, end=True))
    s = robot.step(s, RobotInput(HP, event_id=2))
    assert (POINT_ROBOT.modes[s.mode], s.mode_switches) == ("x", 2)
    s = robot.step(s, RobotInput(HS, event_id=3))
    assert (POINT_ROBOT.modes[s.mode], s.mode_switches) == ("t", 3)
    s = robot.step(s, RobotInput(HS, event_id=4))
    assert POINT_ROBOT.modes[s.mode] == "y"


def test_end_of_blow_releases_the_lock_even_without_new_event_ids() -> None:
    robot = PointRobot(make_trial(turns=1, start_mode="y"))
    s = robot.reset()
    s = robot.step(s, RobotInput(HS))  # y -> x
    s = robot.step(s, RobotInput(SS))
    assert s.x == robot.trial.start[0]
    s = robot.step(s, RobotInput(end=True))
    s = robot.step(s, RobotInput(SS))  # x towards the goal at smaller x
    assert s.x == pytest.approx(robot.trial.start[0] - 3.9 * 0.01) and s.vx == -3.9


def test_snapping_at_waypoints_and_goal_orientation() -> None:
    trial = make_trial(turns=1, start_mode="y", turn_corner=1)
    params = DynamicsParams(dt=0.02)
    robot = PointRobot(trial, params=params)
    corner = trial.waypoints[1]
    s = PointRobotState(
        x=corner[0] + 0.1 + 3.9 * 0.02, y=corner[1], theta=0.0, mode=POINT_ROBOT.mode_index("x"), location=0, oriented=False
    )
    s = robot.step(s, RobotInput(SS))
    assert (s.x, s.y, s.location) == (corner[0], corner[1], 1)  # within 0.1: snapped onto the corner exactly
    s = PointRobotState(x=corner[0] + 0.2 + 3.9 * 0.02, y=corner[1], theta=0.0, mode=s.mode, location=0, oriented=False)
    s = robot.step(s, RobotInput(SS))
    assert s.location == 0 and s.x == pytest.approx(corner[0] + 0.2)
    t = POINT_ROBOT.mode_index("t")
    s = PointRobotState(x=corner[0], y=corner[1], theta=math.pi / 2 - 0.1 - 1.56 * 0.02 - 1e-9, mode=t, location=1, oriented=False)
    s = robot.step(s, RobotInput(SP))  # Soft Puff in t is clockwise: away from the goal, zeroed
    assert s.omega == 0 and not s.oriented
    s = robot.step(s, RobotInput(SS))
    assert not s.oriented and s.omega == pytest.approx(1.56)
    s = robot.step(s, RobotInput(SS))
    assert s.oriented and s.theta == trial.goal_orientation
    s = robot.step(s, RobotInput(SS))
    assert s.omega == 0 and s.theta == trial.goal_orientation


def test_the_physics_step_is_configurable() -> None:
    trial = make_trial(turns=2, direction="y", start_mode="t", turn_corner=2)
    coarse = PointRobot(trial, params=DynamicsParams(dt=0.05))
    fine = PointRobot(trial)
    a, b = drive_optimally(coarse, coarse.reset()), drive_optimally(fine, fine.reset())
    assert (a.x, a.y, a.theta, a.steps) == (b.x, b.y, b.theta, b.steps)
    assert a.elapsed_s == pytest.approx(b.elapsed_s, abs=0.05 * 2 * (a.steps + 1))  # a coarse step spends whole steps per blow
    with pytest.raises(ValueError, match="dt"):
        DynamicsParams(dt=0.0)
    with pytest.raises(ValueError, match="interface action index"):
        fine.step(fine.reset(), RobotInput(7))


def test_outcome_fails_past_the_time_limit_and_away_from_the_goal() -> None:
    trial = make_trial(turns=1, start_mode="y")
    robot = PointRobot(trial)
    s = drive_optimally(robot, robot.reset())
    late = PointRobotState(**{**{f: getattr(s, f) for f in s.__slots__}, "elapsed_s": 50.5})
    assert not robot.outcome(late).success and robot.timed_out(late)
    start = robot.outcome(robot.reset())
    assert not start.success and start.final_distance == pytest.approx(25.0)


def test_state_becomes_a_valid_robot_state_message() -> None:
    trial = make_trial(turns=3, start_mode="t", turn_corner=1)
    robot = PointRobot(trial)
    s = robot.reset()
    s = robot.step(s, RobotInput(HP, 1))  # t -> x
    s = robot.step(s, RobotInput(end=True, event_id=1))
    s = robot.step(s, RobotInput(SS, 2))
    msg = robot.message(s, trial_id="t1")
    back = msgspec.msgpack.decode(encode(msg), type=RobotState)
    assert back == msg
    assert (back.mode, back.location, back.moving, back.vx) == ("x", "p0", True, -3.9)
    assert back.orientation == trial.start_orientation


def test_outcome_fills_a_trial_end_event() -> None:
    trial = make_trial(turns=2, direction="y", start_mode="x", turn_corner=1)
    robot = PointRobot(trial)
    outcome = robot.outcome(drive_optimally(robot, robot.reset()))
    event = TrialEvent(kind="end", trial_id="t9", config=trial.to_json(), **outcome.event_fields())
    back = msgspec.msgpack.decode(encode(event), type=TrialEvent)
    assert (back.success, back.mode_switches, back.steps, back.final_distance) == (True, 4, 8, 0.0)
    assert msgspec.json.decode(back.config, type=Trial) == trial


def test_the_switch_lock_is_released_only_by_the_end_of_the_switching_event() -> None:
    robot = PointRobot(make_trial(turns=3, start_mode="y"))
    s = robot.step(robot.reset(), RobotInput(HP, event_id=5))  # y -> t, event 5 locked
    assert POINT_ROBOT.modes[s.mode] == "t"
    s = robot.step(s, RobotInput(NO_INPUT, event_id=4, end=True))  # a stale end of another event
    s = robot.step(s, RobotInput(HP, event_id=5))
    assert (POINT_ROBOT.modes[s.mode], s.mode_switches) == ("t", 1)  # not re-armed
    s = robot.step(s, RobotInput(HS, event_id=6))  # an interleaved event switches once (t -> y) ...
    s = robot.step(s, RobotInput(HP, event_id=5))  # ... and 5 is still locked
    assert (POINT_ROBOT.modes[s.mode], s.mode_switches, s.locked_events) == ("y", 2, (5, 6))
    s = robot.step(s, RobotInput(NO_INPUT, event_id=5, end=True))
    s = robot.step(s, RobotInput(HS, event_id=6))
    assert (s.mode_switches, s.locked_events, s.locked_event) == (2, (6,), 6)  # 5's end leaves 6 locked


def test_a_producer_without_event_ids_ends_its_event_with_no_input() -> None:
    robot = PointRobot(make_trial(turns=1, start_mode="y"))
    s = robot.step(robot.reset(), RobotInput(HS))  # event 0: y -> x
    s = robot.step(s, RobotInput(HS))
    assert s.mode_switches == 1  # held: one switch
    s = robot.step(s, RobotInput(NO_INPUT))  # released
    s = robot.step(s, RobotInput(HS))
    assert s.mode_switches == 2  # not locked forever
