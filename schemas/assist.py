"""Messages of the assistance path: inference result, assistance decision and robot command."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.schemas.header import Header
from teleassist.schemas.types import Count, Name, Text, Unit

Labels = Annotated[list[Name], msgspec.Meta(max_length=64)]
Distribution = Annotated[list[Unit], msgspec.Meta(max_length=64)]


class InferenceResult(Header, tag="inference", kw_only=True):
    """The posterior over the intended interface action for one measured action (paper eq. 6 or its known-goal form)."""

    interface: Name
    """Interface instance name."""
    event_id: Count = 0
    """Blow or press id of the measured action."""
    measured: Name
    """φm, the measured interface action."""
    inferred: Name
    """φ_inferred: argmax of the posterior (ties go to the first label in canonical order)."""
    labels: Labels
    """The interface's Φ in canonical order; posterior[k] is the probability of labels[k]."""
    posterior: Distribution
    """p(φi | φm) in the known-goal form, or p(a | φm) pushed through f in the full form."""
    entropy: Unit
    """Normalised entropy of the posterior: -Σ p log2 p / log2 |Φ|."""
    mode: Name = ""
    """The robot mode the inference used."""
    optimal_action: Name = ""
    """a* supplied by the task in the known-goal form; empty otherwise."""
    form: Literal["known_goal", "full", "interface"] = "known_goal"
    """Which form of the inference produced the posterior: known_goal and full from p(φm | φi) and the task, interface from the blow's raw samples alone."""
    model: Name = ""
    """Id of the user model used (participant/interface/version)."""
    measured_seq: Count = 0
    """``seq`` of the :class:`~teleassist.schemas.MeasuredAction` this result answers (same interface instance): the policy joins on it."""
    evidence: Unit = 1.0
    """p(φm | a*, mode) (full form: Σ_a p(a) p(φm | a, mode); interface form: 1); 0 means the model deems φm impossible, and no policy intervenes."""


Outcome = Literal["passed", "filtered", "corrected"]


class AssistanceDecision(Header, tag="decision", kw_only=True):
    """What the assistance policy did with one measured action, and why."""

    interface: Name
    """Interface instance name."""
    event_id: Count = 0
    """Blow or press id of the measured action."""
    policy: Name
    """The assistance plugin that decided (none, filter, corrective, …)."""
    epsilon: Unit
    """The entropy threshold ε in force."""
    measured: Name
    """φm as measured."""
    inferred: Name = ""
    """φ_inferred from the inference result ("" when no inference was needed)."""
    entropy: Unit = 1.0
    """Normalised entropy of the posterior the decision used."""
    outcome: Outcome
    """passed (φm unchanged), filtered (blocked) or corrected (replaced)."""
    output: Name
    """The interface action passed on; "" means no command."""
    reason: Text = ""
    """A sentence that explains the outcome."""


class RobotCommand(Header, tag="command", kw_only=True):
    """The interface action the robot acts on after assistance.

    The simulator's teleoperation layer maps it to a task action through f with
    the robot's *current* mode, as the study's teleoperation node did.
    """

    interface: Name
    """Interface instance name."""
    event_id: Count = 0
    """Blow or press id; one mode switch per event."""
    action: Name
    """The interface action to act on; "" is an explicit stop / no command."""
    magnitude: Unit = 0.0
    """Command strength for proportional paradigms (1 = full speed); a command that does not state it has 0 (no proportional motion)."""
    end: bool = False
    """True when the blow or press ended: motion stops."""
    outcome: Outcome = "passed"
    """How assistance treated the measured action this command descends from."""
    frame: Count = 0
    """The lock-step frame of the measured action this command descends from; 0 on the wall clock."""


class AssistanceControl(Header, tag="assistance_control", kw_only=True):
    """Switch the policy service's plugin or threshold, e.g. per trial by the study runner."""

    policy: Name
    """Name of an installed assistance plugin."""
    epsilon: Unit = 0.9
    """Entropy threshold ε."""
    trial_id: Name = ""
    """The trial this setting is for ("" = until changed)."""


class AdaptationControl(Header, tag="adaptation_control", kw_only=True):
    """Freeze (or resume) the online adaptation of a participant's model in the inference service, e.g. from the study console."""

    participant: Name
    """Whose adaptation (the inference service serving another participant ignores it)."""
    interface: Name
    """The interface plugin the model is for."""
    frozen: bool = True
    """True: stop adapting, the model in use stays as it is; False: adapt again (where the service's configuration allows it)."""
    reason: Text = ""
    """Why, for the log (e.g. "frozen from the console")."""
