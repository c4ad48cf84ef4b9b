"""The simulator's core: the robot (a robot plugin's session object), its teleoperation layer and the trial lifecycle, as a pure state machine.

- :class:`Teleop` turns robot commands (after assistance) into robot inputs
  through the interface's motion paradigm (``plugin.motion()``): a mode
  switch is one input, a motion is held until the paradigm says stop. A bad
  command (an action outside Φ) stops the robot.
- :class:`SimulatorCore` runs the schedule: before each trial it sets the
  robot at the start, publishes the trial's :class:`~teleassist.schemas.AssistanceControl`
  and waits ``inter_trial_s``; then ``start``, physics steps until the goal
  (``success``) or the time limit (``timeout``), and ``end`` with the outcome.

Time is the caller's: the wall-clock service steps it on its timer; in
lock-step, :meth:`SimulatorCore.run_frame` integrates one frame with the
commands that answered it. A command answering frame *k* descends from raw
samples of the frame before; it takes effect one frame period after its
origin, so the timing inside a blow (the pass through the soft band on the
way to a hard puff) survives. Nothing here reads a clock, so a seeded
session is a pure function of its inputs.
"""

from __future__ import annotations

from dataclasses import dataclass

import msgspec

from teleassist.errors import ConfigError
from teleassist.model.vocabulary import ControlMapping
from teleassist.plugins import STOP, Drive, MotionParadigm, Robot, accepting
from teleassist.schemas import AssistanceControl, Header, RobotCommand, RobotState, SessionEvent, TrialControl, TrialEvent
from teleassist.services.interfaces import Served
from teleassist.services.simulator.config import SimulatorConfig
from teleassist.services.simulator.schedule import STUDY, ScheduledTrial
from teleassist.task import RobotInput

_NS = 1_000_000_000


class Teleop:
    """Commands → the motion paradigm → the input held during each physics step."""

    def __init__(self, paradigm: MotionParadigm, mapping: ControlMapping, instance: str) -> None:
        self.paradigm, self.instance = paradigm, instance
        self._step = accepting(paradigm.step, "t_ns", "mode")
        self.labels = mapping.interface.actions
        self._held: Drive = STOP
        self._held_event = 0
        self._switch: RobotInput | None = None
        self._open_event: int | None = None
        """The event of the last command, until its end: commands of the event open when a trial starts are ignored."""
        self._ignored_event: int | None = None
        self.rejected = 0
        """Commands refused: another interface instance or an action outside Φ."""

    @property
    def moving(self) -> bool:
        """True while a motion is commanded (held or latched)."""
        return self._held.moving

    def apply(self, command: RobotCommand, *, t_ns: int, active: bool = True, mode: str | None = None) -> bool:
        """Feed one command to the paradigm (only noted when not ``active``, between trials); False (and a stop) when refused.

        ``mode`` is the robot's mode, for paradigms that tell motion from switches per mode.
        """
        if command.interface != self.instance or (command.action and command.action not in self.labels):
            self.rejected += 1
            self.stop()
            return False
        self._open_event = None if command.end else command.event_id
        if not active:
            return True
        if command.event_id == self._ignored_event:
            if command.end:
                self._ignored_event = None
            return True
        drive = self._step(command, t_ns=t_ns, mode=mode)
        self._take(drive, command.event_id)
        return True

    def alive(self, *, t_ns: int) -> None:
        """The upstream is alive at ``t_ns`` (a heartbeat, an answered frame): paradigms that hold a command until it goes stale keep it fresh."""
        alive = getattr(self.paradigm, "alive", None)  # an optional capability: older paradigms have no staleness of their own
        if alive is not None:
            self._take(alive(t_ns=t_ns), self._held_event)

    def tick(self, *, t_ns: int) -> None:
        """Let time-based paradigms (the timed latch) release."""
        if self._switch is None:
            self._take(self.paradigm.tick(t_ns=t_ns), self._held_event)

    def input(self) -> RobotInput:
        """The input of the next physics step (a mode switch is used once)."""
        if self._switch is not None:
            switch, self._switch = self._switch, None
            return switch
        if self._held.moving:
            return RobotInput(phi=self.labels.index(self._held.phi), event_id=self._held_event, speed=self._held.speed)
        return RobotInput()

    def stop(self) -> None:
        """Stop now and drop any latch or pending switch (watchdog, lost input, a new trial)."""
        self.paradigm.stop()
        self._held, self._switch = STOP, None

    def new_trial(self) -> None:
        """Stop, and ignore the rest of a blow that began before the trial did."""
        self.stop()
        self._ignored_event = self._open_event

    def _take(self, drive: Drive, event_id: int) -> None:
        if drive.phi and drive.phi not in self.labels:
            self.rejected += 1
            self.stop()
        elif drive.switch:
            self._switch = RobotInput(phi=self.labels.index(drive.phi), event_id=event_id)
            self._held = STOP
        else:
            self._held, self._held_event = drive, event_id


@dataclass
class _Running:
    scheduled: ScheduledTrial
    trial_id: str
    """The schedule's id, with the round appended when a repeating schedule comes round again (ids stay unique in a session)."""


class SimulatorCore:
    """One robot (a robot plugin's :class:`~teleassist.plugins.Robot`) working through a schedule of trials."""

    def __init__(self, config: SimulatorConfig, *, interface: Served, schedule: list[ScheduledTrial], epoch_ns: int) -> None:
        """``interface``: the served interface (its robot, its mapping onto that robot and its motion paradigm); ``epoch_ns``: the
        session clock at start."""
        self.plugin, self.instance, self.participant, self.protocol = (
            interface.plugin,
            interface.instance,
            config.participant,
            config.schedule.trials,
        )
        self.external = self.protocol == STUDY
        """Trials come one by one as TrialControl requests (the study service runs the protocol, its session events and conditions)."""
        self.mapping = interface.mapping
        self.teleop = Teleop(interface.plugin.motion(config=interface.config, mapping=self.mapping), self.mapping, self.instance)
        self.schedule, self.epsilon, self.repeat = schedule, config.epsilon, config.repeat
        self.robot_plugin, self.robot_config = interface.robot.plugin, interface.robot.config
        self.robot: Robot = self.robot_plugin.open(config=self.robot_config, mapping=self.mapping, dt=config.dt_s)
        self.dt_s = config.dt_s
        self.dt_ns = round(config.dt_s * _NS)
        self.frame_ns = round(config.frame_s * _NS)
        if self.frame_ns % self.dt_ns:
            raise ConfigError(f"simulator: frame_s = {config.frame_s} must be a whole number of physics steps dt_s = {config.dt_s}")
        self.inter_trial_ns = round(config.inter_trial_s * _NS)
        self.clock_ns = epoch_ns
        self.frame = 0
        self.phase = "idle"
        self.control: AssistanceControl | None = None
        self._next = 0
        self._round = 0
        self._gap_left_ns = 0
        self._run: _Running | None = None
        self.trials_done = 0

    # --- lifecycle ------------------------------------------------------------------
    @property
    def done(self) -> bool:
        return self.phase == "done"

    @property
    def running(self) -> _Running | None:
        """The trial in progress (None between trials)."""
        return self._run if self.phase == "running" else None

    def start(self) -> list[Header]:
        """The session's start marker and the first trial's setting (nothing for an external schedule: the study announces its session)."""
        if self.external:
            return []
        order = list(dict.fromkeys((s.block, s.condition) for s in self.schedule))
        out: list[Header] = [
            SessionEvent(
                kind="start",
                participant=self.participant,
                interface=self.instance,
                protocol=self.protocol,
                block_order=[c for _, c in order][:64],
            )
        ]
        return out + self._next_trial()

    def _next_trial(self) -> list[Header]:
        if self.external:  # wait at the end pose for the next request
            self.phase = "idle"
            self.teleop.stop()
            return []
        if self._next >= len(self.schedule) and self.repeat and self.schedule:
            self._next, self._round = 0, self._round + 1
        if self._next >= len(self.schedule):
            self.phase = "done"
            self.teleop.stop()
            return [SessionEvent(kind="end", participant=self.participant, interface=self.instance, protocol=self.protocol)]
        scheduled = self.schedule[self._next]
        self._next += 1
        self.robot.begin(scheduled.trial)
        trial_id = scheduled.trial_id if self._round == 0 else f"{scheduled.trial_id}.{self._round}"
        self._run = _Running(scheduled, trial_id)
        self.teleop.stop()
        self.phase, self._gap_left_ns = "gap", self.inter_trial_ns
        self.control = AssistanceControl(policy=scheduled.condition, epsilon=self.epsilon, trial_id=trial_id)
        return [self.control]

    def request(self, msg: TrialControl) -> list[Header]:
        """An external schedule's request: start the trial in ``msg.config`` (after the pause between trials), or stop the running one.

        A start while another trial is active ends that one first (unsuccessful); a request that does
        not decode, or a stop for another trial, changes nothing and returns no message.
        """
        if not self.external:
            return []
        if msg.action == "stop":
            if self._run is None or self.phase not in ("gap", "running") or self._run.trial_id != msg.trial_id:
                return []
            return self._abort()
        try:
            trial = self.robot_plugin.decode_trial(msg.config, config=self.robot_config)
        except (msgspec.DecodeError, msgspec.ValidationError, ConfigError):
            return []
        out = self._abort() if self.phase in ("gap", "running") else []
        scheduled = ScheduledTrial(self.trials_done + 1, msg.trial_id, msg.block, msg.condition, trial, msg.trial)
        self.robot.begin(trial)
        self.participant = msg.participant or self.participant
        self._run = _Running(scheduled, msg.trial_id)
        self.teleop.stop()
        self.phase, self._gap_left_ns = "gap", self.inter_trial_ns
        return out

    def _abort(self) -> list[Header]:
        """End the active trial now, unsuccessful unless it happens to be at the goal (a start marker first if it had none)."""
        assert self._run is not None
        out: list[Header] = [] if self.phase == "running" else [self._event("start")]
        self.phase = "running"
        outcome = self.robot.outcome().event_fields()
        out += [self.state(), self._event("end", **outcome)]
        self.trials_done += 1
        return out + self._next_trial()

    def _event(self, kind: str, **fields: object) -> TrialEvent:
        assert self._run is not None
        s = self._run.scheduled
        return TrialEvent(
            kind=kind,
            trial_id=self._run.trial_id,
            participant=self.participant,
            condition=s.condition,
            block=s.block,
            trial=s.index,  # type: ignore[arg-type]
            config=s.trial.to_json(),
            sim_ns=self.clock_ns,
            **fields,  # type: ignore[arg-type]
        )

    # --- commands and time ---------------------------------------------------------
    def apply(self, command: RobotCommand, *, t_ns: int) -> bool:
        """One command into the teleoperation layer (noted but not acted on between trials); False when refused (the robot stops)."""
        run = self.running
        mode = self.robot.mode() if run is not None else None
        return self.teleop.apply(command, t_ns=t_ns, active=run is not None, mode=mode)

    def stop(self) -> None:
        """Stop the robot now (the watchdog, a stale command, the service stopping): no input held, and the robot's own safety stop."""
        self.teleop.stop()
        self.robot.stop(t_ns=self.clock_ns)

    def step(self, *, now_ns: int | None = None) -> list[Header]:
        """One physics step of ``dt``; ``now_ns`` sets the clock (wall), else it advances by ``dt`` (simulated)."""
        self.clock_ns = self.clock_ns + self.dt_ns if now_ns is None else now_ns
        if self.phase == "gap":
            self._gap_left_ns -= self.dt_ns
            if self._gap_left_ns <= 0:
                self.phase = "running"
                self.teleop.new_trial()
                return [self._event("start")]
            return []
        run = self.running
        if run is None:
            return []
        self.robot.step(self.teleop.input(), dt=self.dt_s, t_ns=self.clock_ns)
        self.teleop.tick(t_ns=self.clock_ns)
        if self.robot.at_goal():
            return self._finish("success")
        if self.robot.timed_out():
            return self._finish("timeout")
        return []

    def _finish(self, why: str) -> list[Header]:
        assert self._run is not None
        outcome = self.robot.outcome().event_fields()
        # the final pose goes to the lake before the markers: the next state is already the next trial's start
        out: list[Header] = [self.state(), self._event(why, **outcome), self._event("end", **outcome)]
        self.trials_done += 1
        return out + self._next_trial()

    def run_frame(self, commands: list[RobotCommand]) -> list[Header]:
        """Lock-step: integrate the current frame, each command taking effect one frame period after its origin."""
        start = self.clock_ns
        pending = sorted(enumerate(commands), key=lambda ic: (ic[1].origin_ns + self.frame_ns, ic[0]))
        out: list[Header] = []
        for j in range(self.frame_ns // self.dt_ns):
            step_end = start + (j + 1) * self.dt_ns
            while pending and pending[0][1].origin_ns + self.frame_ns < step_end:
                command = pending.pop(0)[1]
                self.apply(command, t_ns=command.origin_ns + self.frame_ns)
            self.teleop.alive(t_ns=start + j * self.dt_ns)  # the pipeline answered this frame: its upstream is alive
            out += self.step()
        for _, command in pending:  # none normally: origins lie in the frame before
            self.apply(command, t_ns=self.clock_ns)
        return out

    # --- views ----------------------------------------------------------------------
    def begin_frame(self) -> RobotState:
        """Lock-step: number the next frame and return its state."""
        self.frame += 1
        return self.state()

    def state(self, *, sim_ns: int | None = None) -> RobotState:
        """The robot state to publish (``sim_ns`` overrides the clock, e.g. with the wall clock)."""
        run = self._run
        msg = self.robot.message(run.trial_id if run is not None and self.phase == "running" else "")
        msg.frame, msg.sim_ns = self.frame, self.clock_ns if sim_ns is None else sim_ns
        if self.phase != "running":
            msg.optimal_action, msg.time_to_next_s = "", 0.0
        return msg

    def query(self, asked: RobotState | None) -> RobotState:
        """Answer an optimal-action query: the current state, or the robot's a* and action costs for ``asked``'s discrete state in the current trial."""
        current = self.state()
        if asked is None or self._run is None:
            return current
        reply = msgspec.structs.replace(asked, optimal_action="", action_costs=[], time_to_next_s=0.0)
        found = self.robot.probe(asked)
        if found is not None:
            reply.optimal_action, reply.action_costs = found.optimal_action, found.action_costs
        return reply
