"""Per-trial metrics of the point-robot task: time, final Manhattan distance to the goal, success, mode switches, steps."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from teleassist.task.trial import Trial

SUCCESS_DISTANCE = 0.1
"""A trial succeeds when the final Manhattan distance to the goal is at most this, world units (domain notes §5)."""


def manhattan_distance(trial: Trial, x: float, y: float) -> float:
    """|x − goal x| + |y − goal y|, world units."""
    return abs(x - trial.goal[0]) + abs(y - trial.goal[1])


@dataclass(frozen=True, slots=True)
class TrialOutcome:
    """The metrics of one finished trial; the field names are those of :class:`~teleassist.schemas.TrialEvent`."""

    time_s: float
    """Trial time, seconds (end marker − start marker; not capped)."""
    final_distance: float
    """Manhattan distance to the goal position at the end, world units."""
    success: bool
    """final_distance <= 0.1 and time_s <= the trial's limit."""
    mode_switches: int
    """Mode switches the robot made on the user's (possibly corrected) commands."""
    steps: int
    """Discrete transitions made: mode switches, waypoints reached and the rotation (the optimal plan's count is 10 for N = 3)."""

    def event_fields(self) -> dict[str, float | bool | int]:
        """Keyword arguments for ``TrialEvent(kind="end", ..., **outcome.event_fields())``."""
        return asdict(self)


def trial_outcome(trial: Trial, *, x: float, y: float, time_s: float, mode_switches: int, steps: int) -> TrialOutcome:
    """The outcome of a trial that ended at (x, y) after ``time_s`` seconds."""
    distance = manhattan_distance(trial, x, y)
    return TrialOutcome(
        time_s=time_s,
        final_distance=distance,
        success=distance <= SUCCESS_DISTANCE and time_s <= trial.time_limit_s,
        mode_switches=mode_switches,
        steps=steps,
    )
