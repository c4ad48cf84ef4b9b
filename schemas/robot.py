"""The robot's state and the trial lifecycle."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.schemas.header import Header
from teleassist.schemas.types import Count, Document, Finite, Name, NonNegative, Text


class RobotState(Header, tag="robot_state", kw_only=True):
    """The robot's continuous and discrete state, published at a fixed rate (a planar robot fills x, y, θ; an arm the whole pose and its gripper)."""

    trial_id: Name = ""
    """The running trial ("" between trials)."""
    x: Finite
    """Position x, world units."""
    y: Finite
    """Position y, world units."""
    theta: Finite
    """Heading, radians."""
    vx: Finite = 0.0
    """Velocity along x, units/s."""
    vy: Finite = 0.0
    """Velocity along y, units/s."""
    omega: Finite = 0.0
    """Angular velocity, rad/s."""
    mode: Name
    """Active mode: x, y or t on the point robot."""
    location: Name = ""
    """Discrete waypoint label p0 … pN+1 (the last waypoint reached)."""
    orientation: Finite = 0.0
    """Discrete orientation (the last snapped heading), radians."""
    moving: bool = False
    """True while a motion command is being applied."""
    elapsed_s: NonNegative = 0.0
    """Time since the trial's start marker, seconds."""
    frame: Count = 0
    """Lock-step frame number (1, 2, …) when the simulator runs on simulated time and waits for the pipeline's answer to each state; 0 on the wall clock."""
    sim_ns: Count = 0
    """The session clock at this state, ns: simulated time in lock-step (raw samples that answer it are stamped on this clock), the wall clock otherwise."""
    optimal_action: Name = ""
    """a*: the task's optimal action here, for the known-goal inference ("" at the goal or between trials)."""
    action_costs: Annotated[list[NonNegative], msgspec.Meta(max_length=32)] = []
    """Per task action (in the task's order): 1 + the optimal cost-to-go after it, the values of the full inference's prior p(a|s)."""
    time_to_next_s: NonNegative = 0.0
    """Seconds at full speed until the next waypoint (or the goal heading) along the motion the task allows here; 0 when none is allowed."""
    robot: Name = ""
    """The robot plugin that published this state (point_robot, arm6, ros2, ...); "" from a publisher that predates robot plugins (the point robot)."""
    z: Finite = 0.0
    """Position z (an arm's end effector: height, m); 0 on a planar robot."""
    roll: Finite = 0.0
    """Rotation about x, radians (an arm's end effector); 0 on a planar robot, whose heading is ``theta`` (= yaw)."""
    pitch: Finite = 0.0
    """Rotation about y, radians (an arm's end effector); 0 on a planar robot."""
    vz: Finite = 0.0
    """Velocity along z, units/s."""
    wx: Finite = 0.0
    """Angular velocity about x, rad/s (``omega`` is the rate about z)."""
    wy: Finite = 0.0
    """Angular velocity about y, rad/s."""
    gripper: Annotated[float, msgspec.Meta(ge=0.0, le=1.0)] = 0.0
    """Gripper closure, 0 open … 1 closed (an arm); 0 on a robot without one."""
    grasped: bool = False
    """True once the gripper holds the goal object (an arm's reach-and-grasp goal)."""
    optimal_known: bool = True
    """False when the robot cannot tell where it is on the task (a real robot without a state topic): a* and the action costs are unknown, so
    assistance that needs them gives no command."""


TrialEventKind = Literal["start", "end", "restart", "timeout", "success"]


class TrialEvent(Header, tag="trial_event", kw_only=True):
    """A trial lifecycle marker; ``end`` carries the outcome, ``timeout`` and ``success`` say why it ended."""

    kind: TrialEventKind
    """start, end, restart, timeout or success."""
    trial_id: Name
    """Unique id of this trial run."""
    participant: Name = ""
    """Pseudonymous participant id."""
    condition: Name = ""
    """Assistance condition: none, filter or corrective."""
    block: int = -1
    """Block index within the session (-1 = not in a block)."""
    trial: int = -1
    """Index of the trial configuration (the study's 0-35), or -1 for generated trials."""
    config: Document = ""
    """The trial configuration as JSON, so the lake is self-describing."""
    time_s: NonNegative = 0.0
    """Trial time so far (end: end marker - start marker), seconds."""
    final_distance: NonNegative = 0.0
    """Distance to the goal at the end: Manhattan in world units on the point robot; on an arm, Σ |pose − goal| over its six axes (m, rad)."""
    success: bool = False
    """Distance <= 0.1 and time <= the limit (on an arm: the goal grasped within the limit)."""
    mode_switches: Count = 0
    """Mode switches made by the user in this trial."""
    steps: Count = 0
    """Commands applied in this trial."""
    sim_ns: Count = 0
    """The trial clock at this event (the simulator's clock: simulated time in lock-step); 0 when not known."""


TrialAction = Literal["start", "stop"]


class TrialControl(Header, tag="trial_control", kw_only=True):
    """Ask the simulator to start a trial, or to stop the running one early (sent by the study runner).

    Published on ``teleassist/<session>/control/trial``. The simulator answers
    with :class:`TrialEvent` markers (``start``, then ``end`` with the outcome);
    the runner sets the assistance condition first with an
    :class:`~teleassist.schemas.AssistanceControl` for the same ``trial_id``.
    A ``stop`` for a trial that is not running changes nothing.
    """

    action: TrialAction
    """start: run the trial in ``config``; stop: end the running trial ``trial_id`` now (it ends unsuccessful)."""
    trial_id: Name
    """Unique id of this trial run, echoed in every TrialEvent and RobotState of it."""
    participant: Name = ""
    """Pseudonymous participant id."""
    condition: Name = ""
    """Assistance condition of the trial: none, filter or corrective."""
    block: int = -1
    """Block index within the session (-1 = not in a block)."""
    trial: int = -1
    """Index of the trial configuration (the study's 0-35), or -1 for generated trials."""
    config: Document = ""
    """start: the robot's trial as JSON (a :class:`teleassist.task.Trial` on the point robot; the same document TrialEvent carries)."""
    reason: Text = ""
    """stop: why the experimenter stopped it."""
