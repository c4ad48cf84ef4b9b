"""Trials: the derived path, validation, JSON round trip, the factor grid and the seeded generator."""

from __future__ import annotations

import itertools
import math
from collections import Counter

import msgspec
import pytest

from teleassist.task import CORNERS, Trial, TrialError, make_trial, sample_trials, trial_grid


def test_three_turn_path_has_the_studys_segments() -> None:
    trial = make_trial(turns=3, corner="bottom_right", direction="x", start_mode="t", turn_corner=2)
    assert trial.waypoints == ((22.5, 5.0), (15.0, 5.0), (15.0, 10.0), (7.5, 10.0), (7.5, 15.0))
    assert trial.segment_axes == ("x", "y", "x", "y")


@pytest.mark.parametrize("turns", [1, 2, 3, 4])
@pytest.mark.parametrize("direction", ["x", "y"])
def test_path_alternates_axes_and_ends_on_the_goal(turns: int, direction: str) -> None:
    trial = make_trial(turns=turns, corner="top_right", direction=direction, start_mode="t", turn_corner=1)  # type: ignore[arg-type]
    points = trial.waypoints
    assert len(points) == turns + 2 and points[0] == trial.start and points[-1] == trial.goal
    for (a, b), axis in zip(itertools.pairwise(points), trial.segment_axes):
        moved = [abs(b[0] - a[0]) > 0, abs(b[1] - a[1]) > 0]
        assert moved == [axis == "x", axis == "y"]
    lengths = Counter(
        (axis, round(abs(b[0] - a[0]) + abs(b[1] - a[1]), 9)) for (a, b), axis in zip(itertools.pairwise(points), trial.segment_axes)
    )
    assert len({axis for axis, _ in lengths}) == len(lengths)  # equal lengths per axis


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"start_mode": "x"}, "first segment's mode"),
        ({"turn_corner": 0}, "turn_corner"),
        ({"turn_corner": 4}, "turn_corner"),
        ({"turns": 0}, "turns"),
        ({"start_mode": "z"}, "start_mode"),
        ({"goal": (7.5, 5.0)}, "differ in both"),
        ({"goal_orientation": 0.0}, "needs a rotation"),
        ({"time_limit_s": 0.0}, "time_limit_s"),
        ({"goal_orientation": math.nan}, "finite"),
    ],
)
def test_invalid_trials_are_rejected_with_the_field_named(change: dict, message: str) -> None:
    fields = dict(
        start=(22.5, 5.0), goal=(7.5, 15.0), turns=3, start_direction="x", start_mode="t", turn_corner=1, goal_orientation=math.pi / 2
    )
    with pytest.raises(TrialError, match=message):
        Trial(**{**fields, **change})


def test_trial_round_trips_through_json() -> None:
    trial = make_trial(turns=2, corner="top_left", direction="y", start_mode="x", turn_corner=2, goal_orientation=-math.pi / 2)
    assert msgspec.json.decode(trial.to_json(), type=Trial) == trial


def test_grid_covers_every_factor_combination_once() -> None:
    grid = trial_grid()
    # corners × directions × 2 valid start modes × N turn corners × 2 goal orientations, for N = 1, 2, 3
    assert len(grid) == sum(len(CORNERS) * 2 * 2 * n * 2 for n in (1, 2, 3))
    assert len({t.name for t in grid}) == len(grid)
    assert len(set(grid)) == len(grid)
    assert all(t.start_mode != t.start_direction and 1 <= t.turn_corner <= t.turns for t in grid)


def test_sampled_trials_are_seeded_and_cover_the_factors() -> None:
    first, again = sample_trials(7, 400), sample_trials(7, 400)
    assert first == again
    assert first != sample_trials(8, 400)
    assert {t.turns for t in first} == {1, 2, 3}
    assert {t.start for t in first} == set(CORNERS.values())
    assert {t.start_direction for t in first} == {"x", "y"}
    assert {t.start_mode for t in first} == {"x", "y", "t"}
    assert {t.goal_orientation for t in first} == {math.pi / 2, -math.pi / 2}
    assert {t.turn_corner for t in first if t.turns == 3} == {1, 2, 3}
    grid = set(trial_grid())
    assert all(t in grid for t in first)
