"""The 3-DoF point-robot task (paper §VI, domain notes §5): trials, the discrete graph, continuous dynamics, metrics.

- :mod:`~teleassist.task.trial`: :class:`Trial`, the seeded generator and the factor grid;
- :mod:`~teleassist.task.graph`: the discrete graph as integer arrays (:func:`build_graph`);
- :mod:`~teleassist.task.dynamics`: the continuous robot (:class:`PointRobot`);
- :mod:`~teleassist.task.metrics`: :class:`TrialOutcome`.
"""

from teleassist.task.dynamics import NO_INPUT, DynamicsParams, PointRobot, PointRobotState, RobotInput
from teleassist.task.graph import (
    MODE_L,
    MODE_R,
    MOVE_N,
    MOVE_P,
    NO_ACTION,
    UNREACHABLE,
    DiscreteState,
    PointRobotGraph,
    TaskGraph,
    build_graph,
)
from teleassist.task.metrics import SUCCESS_DISTANCE, TrialOutcome, manhattan_distance, trial_outcome
from teleassist.task.trial import CORNERS, GOAL_ORIENTATIONS, Trial, TrialError, make_trial, sample_trials, trial_grid

__all__ = [
    "CORNERS",
    "GOAL_ORIENTATIONS",
    "MODE_L",
    "MODE_R",
    "MOVE_N",
    "MOVE_P",
    "NO_ACTION",
    "NO_INPUT",
    "SUCCESS_DISTANCE",
    "UNREACHABLE",
    "DiscreteState",
    "DynamicsParams",
    "PointRobot",
    "PointRobotGraph",
    "PointRobotState",
    "RobotInput",
    "TaskGraph",
    "Trial",
    "TrialError",
    "TrialOutcome",
    "build_graph",
    "make_trial",
    "manhattan_distance",
    "sample_trials",
    "trial_grid",
    "trial_outcome",
]
