"""The simulator service, the robot service: the robot plugin it hosts, the trial lifecycle, optimal-action queries and the watchdog.

It hosts one robot plugin (``robot``: the point robot by default, ``arm6``,
``ros2`` or a third-party one) and does the robot's I/O for it: the
liveliness tokens and subscriptions its wiring names, every sample that
arrives on them into :meth:`~teleassist.plugins.Robot.receive`, and its
outbox put on the bus after every event (a step, a stop, a state).
It applies the commands of its interface instance through the interface's
motion paradigm, publishes the robot state at a fixed rate (with a*, the
action costs and the time to the next waypoint, so the inference never has
to ask), runs the configured schedule of trials (``TrialEvent`` start,
success or timeout, end; ``AssistanceControl`` for each trial's condition;
``SessionEvent`` start and end) and answers ``query/optimal_action``. With
``schedule.trials = "study"`` it has no schedule of its own: each trial is a
``TrialControl`` from the study service on ``control/trial`` (start, or stop
early), and the study publishes the conditions and session events.

Two clocks:

- ``wall``: physics on the service's timer. Watchdog: while a motion is
  commanded, if any watched upstream service's heartbeat is older than
  ``watchdog_s``, the robot stops, whether or not commands still arrive (a
  policy whose inference died keeps sending its no-command placeholders,
  which must not keep a held motion going). A dead adapter, inference or
  policy, or a stalled one, is a stop. So is a command older than
  ``max_input_age_s`` since its raw sample (a pipeline that fell behind):
  it stops the robot instead of being applied, counted as stale.
- ``lockstep``: simulated time. Each state carries a frame number; the frame
  is integrated once the adapter's :class:`~teleassist.schemas.FrameAck`
  and as many commands as it counts have arrived, so the session is
  deterministic given the seed. A frame still unanswered after
  ``lockstep_timeout_s`` is closed with what came and the robot stops; no
  time passes while the pipeline is silent, so a dead upstream cannot move
  the robot. ``speed`` paces frames against the wall clock.
"""

from __future__ import annotations

import threading
import time
from array import array
from pathlib import Path

import zenoh
from prometheus_client import Counter, Gauge

from teleassist.bus import Event, Injected, Node, QueryReceived, RawSubscription, Received, Tick
from teleassist.runtime.service import Service
from teleassist.schemas import FrameAck, Header, Heartbeat, RobotCommand, RobotState, Stream, TrialControl, decoder, keys, stream_of
from teleassist.services.freshness import limit_for, max_age_ns, too_old
from teleassist.services.simulator.config import SimulatorConfig
from teleassist.services.simulator.factory import build_simulator

_NS = 1_000_000_000
_LATENCY_MAX = 4_000_000
"""Applied commands kept for ``latency_log`` (16 bytes each, at most 64 MB: 27 min at 2,500 commands/s); later ones are not recorded."""


class Simulator(Service[SimulatorConfig]):
    kind = "simulator"
    Config = SimulatorConfig

    def setup(self) -> None:
        cfg = self.config = limit_for(self.config, self.context.deployment)
        self.core = build_simulator(cfg, self.context.deployment)
        self.name = self.core.instance
        self.lockstep = cfg.clock == "lockstep"
        self.tick_s = 0.005 if self.lockstep else cfg.dt_s
        node = self.node
        self.pubs = {
            s: node.publisher(s, name)
            for s, name in ((Stream.STATE, None), (Stream.TRIAL, None), (Stream.CONTROL, "assistance"), (Stream.SESSION, None))
        }
        node.subscribe(Stream.COMMAND, name=self.name, latency=not self.lockstep)  # simulated origins are no wall-clock latency
        node.subscribe(Stream.HEARTBEAT)
        if self.core.external:  # the study service asks for each trial
            node.subscribe(Stream.CONTROL, name="trial")
        if self.lockstep:
            node.subscribe(Stream.SYNC, name=self.name)
        node.serve(keys.query_key(self.context.session, "optimal_action"))
        self._wire(node)
        self._state_decoder = decoder(Stream.STATE)
        registry = node.metrics.registry
        self.applied = Counter("teleassist_simulator_commands_applied_total", "Commands fed to the teleoperation layer.", registry=registry)
        self.refused = Counter(
            "teleassist_simulator_commands_refused_total",
            "Commands refused (wrong interface, unknown action, stale frame); each stops the robot.",
            registry=registry,
        )
        self.stale = Counter(
            "teleassist_simulator_commands_stale_total",
            "Wall-clock commands older than max_input_age_s since their raw sample; each stops the robot instead.",
            registry=registry,
        )
        self._max_age_ns = max_age_ns(cfg.max_input_age_s)
        self.watchdog_stops = Counter(
            "teleassist_simulator_watchdog_stops_total", "Stops because input went silent while the robot moved.", registry=registry
        )
        self.unanswered = Counter(
            "teleassist_simulator_frames_unanswered_total", "Lock-step frames closed by the timeout (the robot stopped).", registry=registry
        )
        self.trials = Gauge("teleassist_simulator_trials_done", "Trials finished in this session.", registry=registry)
        self.robot_rejected = Gauge(
            "teleassist_robot_samples_rejected",
            "Samples the robot refused on its own subscriptions (they do not decode).",
            registry=registry,
        )
        self.robot_puts = Counter(
            "teleassist_robot_puts_total", "Samples the robot put on its own keys (e.g. ROS 2 twists).", registry=registry
        )
        self.watch = set(cfg.watch)
        self.heartbeats: dict[str, int] = {}
        self.latencies = array("q")
        """(origin_ns, applied_ns) pairs, flat: a list of tuples costs ~120 bytes per command, memory that grows with traffic."""
        self.started = False
        self._last_step_ns = 0
        self._next_state_ns = 0
        self._next_control_ns = 0
        # lock-step: the frame awaiting its answer
        self.frame: RobotState | None = None
        self._ack: FrameAck | None = None
        self._commands: list[RobotCommand] = []
        self._frame_sent_ns = 0
        self._given_up = False
        self._wall0 = 0
        self._sim0 = 0

    # --- events ---------------------------------------------------------------------
    def _wire(self, node: Node) -> None:
        """The robot's own bus: its liveliness tokens and subscriptions, declared here (a robot plugin never sees the session)."""
        zs = node.zenoh_session
        wiring = self.core.robot.wiring(zid=str(zs.zid()))
        self._tokens = [zs.liveliness().declare_token(token) for token in wiring.tokens]
        for key in wiring.subscriptions:
            raw = node.subscribe_raw(key)
            threading.Thread(target=self._read_robot, args=(raw,), name=f"robot:{key}", daemon=True).start()
        self._robot_pubs: dict[str, zenoh.Publisher] = {}
        if wiring.tokens or wiring.subscriptions:
            self.log.info(
                "robot wired",
                extra={"fields": {"robot": self.config.robot, "tokens": len(wiring.tokens), "keys": ",".join(wiring.subscriptions)}},
            )

    def _read_robot(self, raw: RawSubscription) -> None:
        """Hand the samples of one of the robot's keys to the loop (they are no teleassist messages: undecoded), until the node closes."""
        while batch := raw.recv_batch():
            self.node.inject(Injected(batch))  # before the loop runs or after it ended: dropped, a state is fresh only briefly anyway

    def _flush(self) -> None:
        """Make the robot's puts (after every event: a step, a stop, a received state)."""
        for put in self.core.robot.outbox():
            pub = self._robot_pubs.get(put.key)
            if pub is None:
                pub = self._robot_pubs[put.key] = self.node.zenoh_session.declare_publisher(
                    put.key, congestion_control=zenoh.CongestionControl.DROP, express=True
                )
            pub.put(put.payload, attachment=put.attachment)
            self.robot_puts.inc()

    def handle(self, event: Event) -> None:
        self._handle(event)
        self._flush()

    def _handle(self, event: Event) -> None:
        now = time.time_ns()
        if isinstance(event, Received):
            msg = event.msg
            if isinstance(msg, RobotCommand):
                self._on_command(msg, now)
            elif isinstance(msg, FrameAck):
                if self.frame is not None and msg.frame == self.frame.frame and msg.interface == self.name:
                    self._ack = msg
                    self._maybe_advance(now)
            elif isinstance(msg, TrialControl):
                self._publish(self.core.request(msg))
            elif isinstance(msg, Heartbeat):
                if msg.state == "stopping":
                    self.heartbeats.pop(msg.instance, None)
                else:
                    self.heartbeats[msg.instance] = now
                    if not self.lockstep and msg.instance in self.watch and not self._stale(now):
                        self.core.teleop.alive(t_ns=now)  # every upstream beats: a held command stays fresh while the device is silent
        elif isinstance(event, Injected):  # the robot's own samples (see _read_robot)
            for key, payload, recv_ns in event.payload:
                self.core.robot.receive(key, payload, t_ns=recv_ns)
            self.robot_rejected.set(self.core.robot.rejected)
        elif isinstance(event, QueryReceived):
            self._answer(event)
        elif isinstance(event, Tick):
            self._tick(now)

    def _on_command(self, command: RobotCommand, now: int) -> None:
        if not self.lockstep:
            if too_old(command.origin_ns, command.frame, now, self._max_age_ns):
                self.core.stop()  # the pipeline fell behind: stop, never a late motion
                self.stale.inc()
            else:
                self._apply(command, now, now)
            return
        if self.frame is not None and command.frame == self.frame.frame:
            self._commands.append(command)
            self._maybe_advance(now)
        elif command.frame == 0 and not command.action:
            self.core.stop()  # a stop from outside the frames (an adapter shutting down) is always taken
        else:
            self.refused.inc()  # late (its frame was closed by the timeout) or answering no frame we sent

    def _apply(self, command: RobotCommand, t_ns: int, now: int) -> None:
        if self.core.apply(command, t_ns=t_ns):
            if self.config.latency_log and command.origin_ns and len(self.latencies) < 2 * _LATENCY_MAX:
                self.latencies.extend((command.origin_ns, time.time_ns()))  # the moment it took effect, before the bookkeeping
            self.applied.inc()
        else:
            self.refused.inc()

    def _tick(self, now: int) -> None:
        if not self.started:
            if not self._upstream_ready(now):
                return
            self.started = True
            self._publish(self.core.start())
            self._wall0, self._sim0 = now, self.core.clock_ns
            self._last_step_ns = now
            if self.lockstep:
                self._send_frame(now)
        if now >= self._next_control_ns and self.core.control is not None:
            self._next_control_ns = now + round(self.config.control_every_s * _NS)
            self.pubs[Stream.CONTROL].publish(self.core.control)
        if self.lockstep:
            self._maybe_advance(now)
            return
        self._watchdog(now)
        dt = self.core.dt_ns
        while now - self._last_step_ns >= dt:
            self._last_step_ns += dt
            if now - self._last_step_ns > 5 * dt:  # a stall: time jumps, it is not caught up in a burst
                self._last_step_ns = now
            self._publish(self.core.step(now_ns=self._last_step_ns))
        if now >= self._next_state_ns:
            self._next_state_ns = now + round(self.config.frame_s * _NS)
            self.pubs[Stream.STATE].publish(self.core.state(sim_ns=now))

    def _upstream_ready(self, now: int) -> bool:
        """Lock-step starts once every watched service is up (its heartbeat comes after its setup), so no answer goes missing."""
        return not self.lockstep or all(now - self.heartbeats.get(w, 0) < 2 * round(self.config.watchdog_s * _NS) for w in self.watch)

    def _stale(self, now: int) -> list[str]:
        """The watched upstream instances whose last heartbeat is older than the watchdog's limit."""
        limit = round(self.config.watchdog_s * _NS)
        return [w for w in self.watch if now - self.heartbeats.get(w, 0) > limit]

    def _watchdog(self, now: int) -> None:
        if not self.core.teleop.moving:
            return
        stale = self._stale(now)
        if stale:
            self.core.stop()
            self.watchdog_stops.inc()
            self.log.warning("watchdog: an upstream went silent; the robot stopped", extra={"fields": {"silent": ",".join(sorted(stale))}})

    # --- lock-step ---------------------------------------------------------------------
    def _send_frame(self, now: int) -> None:
        self.frame = self.core.begin_frame()
        self._ack, self._commands, self._frame_sent_ns, self._given_up = None, [], now, False
        self.pubs[Stream.STATE].publish(self.frame)

    def _maybe_advance(self, now: int) -> None:
        if self.frame is None or self.core.done:
            return
        answered = self._ack is not None and len(self._commands) >= self._ack.measured
        if not answered and not self._given_up:
            if now - self._frame_sent_ns < round(self.config.lockstep_timeout_s * _NS):
                return
            self._given_up = True
            self.unanswered.inc()
            self.log.warning("lock-step frame unanswered; closing it and stopping the robot", extra={"fields": {"frame": self.frame.frame}})
            self.core.stop()
        speed = self.config.speed
        if speed > 0 and now < self._wall0 + (self.core.clock_ns + self.core.frame_ns - self._sim0) / speed:
            return  # paced: the next tick advances it
        self.applied.inc(len(self._commands))
        self._publish(self.core.run_frame(self._commands))
        if self.core.done:  # the final state is a frame too (the pipeline answers it as any other), but time stops here
            self.pubs[Stream.STATE].publish(self.core.begin_frame())
            self.frame = None
            return
        self._send_frame(now)

    # --- output -------------------------------------------------------------------------
    def _publish(self, messages: list[Header]) -> None:
        for msg in messages:
            self.pubs[stream_of(msg)].publish(msg)
        self.trials.set(self.core.trials_done)

    def _answer(self, event: QueryReceived) -> None:
        asked = None
        if event.payload:
            try:
                asked = self._state_decoder.decode(event.payload)
            except Exception:
                self.node.metrics.decode_errors.labels(keys.metric_label(event.key_expr), "invalid").inc()
                asked = None
        reply = self.core.query(asked)
        reply.session, reply.source = self.context.session, self.context.instance
        self.node.reply(event, reply)

    def teardown(self) -> None:
        self.core.stop()
        self._flush()  # a robot of its own (ROS 2) gets its zero command before the session closes
        for token in self._tokens:
            token.undeclare()
        if not self.lockstep:  # the robot as it stopped (in lock-step the last frame said it)
            self.pubs[Stream.STATE].publish(self.core.state(sim_ns=time.time_ns()))
        if self.config.latency_log:
            Path(self.config.latency_log).write_bytes(self.latencies.tobytes())  # int64 pairs, native order
