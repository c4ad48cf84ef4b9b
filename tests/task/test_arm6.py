"""The 6-DoF arm task: mode sets and mappings, the discrete graph, optimal plans against an independent tour count, the continuous arm."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from teleassist.errors import ConfigError
from teleassist.model.vocabulary import SIP_AND_PUFF
from teleassist.plugins.head_array import HEAD_ARRAY
from teleassist.plugins.joystick import JOYSTICK
from teleassist.synthetic import SyntheticUser, UserSampler, run_episodes
from teleassist.task.arm6 import (
    AXES,
    CLOSED_EMPTY,
    GRASPED,
    LOWER,
    MODE_SETS,
    OPEN,
    TOLERANCES,
    UPPER,
    ArmTrial,
    arm_trial_grid,
    build_arm_graph,
    default_mapping,
    make_arm_trial,
    mode_set,
    sample_arm_trials,
)
from teleassist.task.arm6_robot import ArmParams, ArmRobot
from teleassist.task.dynamics import RobotInput
from teleassist.task.graph import NO_ACTION, UNREACHABLE

MAPPINGS = {spec.name: default_mapping(spec) for spec in (SIP_AND_PUFF, JOYSTICK, HEAD_ARRAY)}
TRIALS = arm_trial_grid((0, 1, 2, 3, 4, 5, 6), 3, seed=5)
GRAPHS = {name: build_arm_graph(TRIALS, m) for name, m in MAPPINGS.items()}


def test_mode_sets_and_default_mappings() -> None:
    snp, joy, head = MAPPINGS["sip_and_puff"], MAPPINGS["joystick"], MAPPINGS["head_array"]
    assert snp.task.modes == ("x", "y", "z", "roll", "pitch", "yaw", "gripper") and snp.task.mode_switches == ("mode_r", "mode_l")
    assert snp.phi("yaw", "move_p") == "Soft Puff" and snp.phi("gripper", "mode_r") == "Hard Puff"
    assert joy.task.modes == ("xy", "z_yaw", "roll_pitch", "gripper") and joy.phi("xy", "mode_l") == "Button 2"
    assert head.task.mode_switches == ("mode_r",) and head.phi("z_yaw", "mode_r") == "Switch"
    for m in MAPPINGS.values():  # every pose axis and the gripper is moved in exactly one mode, both ways
        motion = [(d, s) for row in mode_set(m).motion.values() for d, s in row.values()]
        assert sorted(motion) == sorted((d, s) for d in range(7) for s in (-1, 1))
    assert set(MODE_SETS) == {"arm6", "arm6_pairs", "arm6_pairs_cycle"}
    with pytest.raises(ConfigError, match="no default arm mapping"):
        default_mapping(type(SIP_AND_PUFF)("sip_and_puff_2", SIP_AND_PUFF.actions))


def test_trials_are_seeded_in_bounds_and_move_exactly_their_axes() -> None:
    assert sample_arm_trials(5, 3, seed=1) == sample_arm_trials(5, 3, seed=1) != sample_arm_trials(5, 3, seed=2)
    for t in TRIALS:
        assert all(lo <= v <= hi for pose in (t.start, t.goal) for v, lo, hi in zip(pose, LOWER, UPPER))
        k = int(t.name.split("-")[1][1:])
        assert len(t.moving) == k and t.name.endswith("+".join(t.moving) or "grasp")
    rng = np.random.default_rng(0)
    assert make_arm_trial(rng, ["z", "yaw"]).moving == ("z", "yaw")
    with pytest.raises(ConfigError, match="distinct names"):
        make_arm_trial(rng, ["z", "z"])
    with pytest.raises(ConfigError, match="outside the bounds"):
        ArmTrial(start=(0.0,) * 6, goal=(0.3, 0, 0.2, 0, 0, 0))


@pytest.mark.parametrize("name", list(MAPPINGS))
def test_graph_semantics_are_the_point_robots(name: str) -> None:
    g, m = GRAPHS[name], MAPPINGS[name]
    s = np.arange(g.n_states)
    for phi in range(len(m.interface.actions)):
        a = m.action_of[g.mode, phi]
        assert np.array_equal(g.next_state_by_phi[:, phi], np.where(a >= 0, g.next_state[s, np.maximum(a, 0)], s))
    assert np.array_equal(g.next_state_by_phi[:, g.no_command], s)
    inner = ~g.is_goal & (g.cost_to_go != UNREACHABLE)
    succ = g.cost_to_go[g.next_state]
    assert np.array_equal(g.cost_to_go[inner], succ[inner].min(axis=1) + 1) and np.all(g.cost_to_go[g.is_goal] == 0)
    assert np.array_equal(g.optimal_action[inner], np.argmin(succ[inner], axis=1))  # first of ties: canonical order
    assert np.all(g.optimal_action[g.is_goal] == NO_ACTION)
    assert np.array_equal(g.optimal_phi[inner], m.phi_of[g.mode[inner], g.optimal_action[inner]])
    assert np.array_equal(g.is_goal, g.gripper == GRASPED) and np.all(g.sides[g.is_goal] == 0)
    assert list(g.is_mode_switch) == [a in m.task.mode_switches for a in m.task.actions]
    for i, t in enumerate(TRIALS):
        assert g.describe(int(g.start_state[i])) == (i, t.sides, OPEN, m.task.modes[0])
        assert g.state_index(i, t.sides, OPEN, 0) == g.start_state[i]


@pytest.mark.parametrize("name", list(MAPPINGS))
def test_optimal_plans_equal_the_shortest_mode_tour(name: str) -> None:
    """Independently of the graph: switches = the shortest tour from mode 0 through the modes of the moving axes to the gripper mode."""
    g, m = GRAPHS[name], MAPPINGS[name]
    modes = mode_set(m)
    n = len(m.task.modes)
    both_ways = len(m.task.mode_switches) == 2

    def hop(a: int, b: int) -> int:
        forward = (b - a) % n
        return min(forward, n - forward) if both_ways else forward

    owner = {d: m.task.mode_index(mode) for mode, row in modes.motion.items() for d, _ in row.values()}
    for i, t in enumerate(TRIALS):
        need = sorted({owner[AXES.index(a)] for a in t.moving})
        grip = owner[6]
        best = min(sum(hop(a, b) for a, b in itertools.pairwise([0, *order, grip])) for order in itertools.permutations(need))
        assert g.optimal_mode_switches(i) == best, t.name
        assert g.optimal_steps(i) == best + len(t.moving) + 1 == len(g.optimal_plan(i)), t.name


def test_errors_cost_steps_mode_errors_undo_axes_and_closing_early_must_be_reopened() -> None:
    g, m = GRAPHS["sip_and_puff"], MAPPINGS["sip_and_puff"]
    t = next(i for i, t in enumerate(TRIALS) if t.moving == ("x",))
    done = g.state_index(t, (0,) * 6, OPEN, "y")
    away = g.next_state[done, m.task.action_index("move_n")]  # y was at its goal: a motion there leaves it
    assert g.describe(int(away))[1] == (0, -1, 0, 0, 0, 0) and g.cost_to_go[away] == g.cost_to_go[done] + 1
    early = g.next_state[g.state_index(t, (1, 0, 0, 0, 0, 0), OPEN, "gripper"), m.task.action_index("move_p")]
    assert g.gripper[early] == CLOSED_EMPTY
    grasp = g.next_state[g.state_index(t, (0,) * 6, OPEN, "gripper"), m.task.action_index("move_p")]
    assert g.is_goal[grasp]


@pytest.mark.parametrize("name", list(MAPPINGS))
def test_the_exact_user_takes_the_optimal_plan(name: str) -> None:
    g = GRAPHS[name]
    batch = run_episodes(UserSampler(g, SyntheticUser.exact(MAPPINGS[name])), g.start_state, np.random.default_rng(0))
    assert batch.reached_goal.all()
    assert np.array_equal(batch.total_steps, g.cost_to_go[g.start_state])
    assert list(batch.mode_switches) == [g.optimal_mode_switches(i) for i in range(len(TRIALS))]


def drive_optimally(robot: ArmRobot, limit: int = 100_000):
    s, event = robot.reset(), 0
    for _ in range(limit):
        if robot.at_goal(s):
            return s
        a = robot.optimal_action(s)
        phi = int(robot.mapping.phi_of[s.mode, a])
        if a in [robot.mapping.task.action_index(x) for x in robot.mapping.task.mode_switches]:
            event += 1
            for end in (False, True):
                s = robot.step(s, RobotInput(phi=phi, event_id=event, end=end))
        else:
            s = robot.step(s, RobotInput(phi=phi, event_id=10**6))
    raise AssertionError("the optimal policy did not grasp")


@pytest.mark.parametrize("name", list(MAPPINGS))
def test_the_continuous_arm_on_the_optimal_policy_grasps_in_the_optimal_plan(name: str) -> None:
    for t in TRIALS[::4]:
        robot = ArmRobot(t, mapping=MAPPINGS[name])
        end = drive_optimally(robot)
        assert end.grasped and end.pose == t.goal
        assert (end.steps, end.mode_switches) == (robot.graph.optimal_steps(0), robot.graph.optimal_mode_switches(0))
        p = robot.params
        speed = [p.linear_speed] * 3 + [p.angular_speed] * 3
        motion = sum(abs(g - s) / v for s, g, v in zip(t.start, t.goal, speed))
        snapped = sum(tol / v for tol, v, s in zip(TOLERANCES, speed, t.sides) if s)  # the last tolerance of each axis is skipped
        held = end.elapsed_s - p.gripper_time_s - 2 * end.mode_switches * p.dt
        assert motion - snapped - p.dt <= held <= motion + (len(t.moving) + 2) * p.dt
        msg = robot.message(end, "t1")
        assert (msg.x, msg.y, msg.theta, msg.location, msg.optimal_action) == (t.goal[0], t.goal[1], t.goal[5], "6/6", "")


def test_the_continuous_arm_stops_at_its_bounds_switches_once_per_event_and_refuses_bad_input() -> None:
    t = ArmTrial(start=(0.25, 0, 0.3, 0, 0, 0), goal=(0.6, 0, 0.3, 0, 0, 0))
    robot = ArmRobot(t, params=ArmParams(dt=0.1))
    s = robot.reset()
    for _ in range(20):
        s = robot.step(s, RobotInput(phi=SIP_AND_PUFF.index("Soft Sip"), event_id=1))  # −x, away from the goal
    assert s.pose[0] == LOWER[0] and robot.step(s, RobotInput(phi=SIP_AND_PUFF.index("Soft Sip"), event_id=1)).velocity == (0.0,) * 6
    for _ in range(3):
        s = robot.step(s, RobotInput(phi=SIP_AND_PUFF.index("Hard Puff"), event_id=2))
    assert (s.mode, s.mode_switches) == (1, 1)
    s = robot.step(s, RobotInput(phi=SIP_AND_PUFF.index("Hard Puff"), event_id=2, end=True))
    assert robot.step(s, RobotInput(phi=SIP_AND_PUFF.index("Hard Puff"), event_id=3)).mode == 2
    with pytest.raises(ValueError, match="speed"):
        robot.step(s, RobotInput(phi=SIP_AND_PUFF.index("Soft Puff"), event_id=4, speed=math.nan))
    with pytest.raises(ValueError, match="not in sip_and_puff"):
        robot.step(s, RobotInput(phi=9, event_id=4))


def test_an_axis_that_reached_its_goal_holds_there_for_the_rest_of_that_event_and_a_new_event_moves_on() -> None:
    """A hand that holds on a little past the goal does not undo it, as the point robot stops at a waypoint."""
    t = ArmTrial(start=(0.3, 0, 0.3, 0, 0, 0), goal=(0.4, 0, 0.3, 0, 0, 0))
    robot = ArmRobot(t, params=ArmParams(dt=0.1))
    puff = SIP_AND_PUFF.index("Soft Puff")  # +x in mode x
    s = robot.reset()
    for _ in range(15):  # 1.5 s at 0.1 m/s: the goal is 1 s away
        s = robot.step(s, RobotInput(phi=puff, event_id=1))
    assert s.pose[0] == t.goal[0] and robot.sides(s)[0] == 0
    s = robot.step(s, RobotInput(phi=puff, event_id=1, end=True))
    for _ in range(3):  # the next blow the same way moves on, off the goal
        s = robot.step(s, RobotInput(phi=puff, event_id=2))
    assert s.pose[0] > t.goal[0] + TOLERANCES[0] and robot.sides(s)[0] == 1
