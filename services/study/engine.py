"""The study engine: the active participant's session, the connected pages, the page keyboard and service health.

Everything here runs on the web loop's thread (see :mod:`.web`): browser
requests, bus messages handed over by the service, and timers. After every
change the engine publishes what the session returned, writes the session's
state file, re-arms the session's timer and pushes the new view to every page.

Bus conventions (documented in the README's "Running a study"):

- calibration prompts and responses on ``calibration/<instance>``, the user
  model on ``model/<instance>``, where ``<instance>`` is the adapter instance
  of the participant's interface;
- the condition of each trial on ``control/policy`` (AssistanceControl),
  the trial itself on ``control/trial`` (TrialControl), and the console's
  freeze of online adaptation on ``control/adaptation`` (AdaptationControl);
- session events and questionnaires on ``session/<study>`` and
  ``questionnaire/<study>``;
- keys pressed on the participant page go through the interface plugin's
  keyboard emulation and are published as raw samples on ``raw/<instance>``,
  exactly what a device backend would have sent the adapter.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import msgspec

from teleassist.errors import TeleassistError
from teleassist.lake.layout import write_atomic
from teleassist.plugins import KeyEvent, available, load_interface
from teleassist.runtime import health
from teleassist.runtime.health import judge
from teleassist.schemas import (
    AdaptationControl,
    AssistanceControl,
    AssistanceDecision,
    CalibrationPrompt,
    CalibrationResponse,
    Header,
    Heartbeat,
    MeasuredAction,
    RobotState,
    TrialControl,
    TrialEvent,
    UserModelAnnouncement,
    keys,
)
from teleassist.services.study import requests
from teleassist.services.study.config import StudyConfig
from teleassist.services.study.core import Environment, Session, check_participant_id
from teleassist.services.study.factory import build_environment
from teleassist.services.study.state import StateError, StateStore
from teleassist.task import Trial
from teleassist.task.trial import WORLD_SIZE

Publish = Callable[[Header, str | None], None]
"""Publish one message under a key-expression name (None: the service's own instance)."""

_json = msgspec.json.Encoder()
ROBOT_PERIOD_S = 1 / 30
HEALTH_PERIOD_S = 1.0
EXPECTED_SERVICES = ("adapter", "inference", "policy", "simulator", "logger")
"""The service kinds a study session needs; the console flags the missing ones."""


def trial_geometry(config: str) -> dict[str, Any] | None:
    """What the participant display draws, from a TrialEvent's configuration (None when it is not a point-robot trial)."""
    try:
        trial = msgspec.json.decode(config, type=Trial)
    except (msgspec.DecodeError, msgspec.ValidationError, TeleassistError):
        return None
    return {
        "waypoints": [list(p) for p in trial.waypoints],
        "turn_corner": trial.turn_corner,
        "goal_orientation": trial.goal_orientation,
        "start_orientation": trial.start_orientation,
        "time_limit_s": trial.time_limit_s,
        "world": list(WORLD_SIZE),
    }


class Client:
    """One connected page."""

    def __init__(self, ws: Any, role: str) -> None:
        self.ws = ws
        self.role = role
        self.held: set[str] = set()

    async def send(self, data: Any) -> None:
        if self.ws.closed:
            return
        with contextlib.suppress(ConnectionError, RuntimeError):
            await self.ws.send_str(_json.encode(data).decode())


@dataclass
class Seen:
    service: str
    instance: str
    state: str
    interval_s: float
    last: float
    pid: int
    uptime_s: float


class StudyApp:
    def __init__(
        self, config: StudyConfig, *, publish: Publish, alive: Callable[[], list[str]], log: logging.Logger, bus_session: str = "default"
    ) -> None:
        self.config = config
        self._publish_msg = publish
        self._alive_fn = alive
        self.log = log
        self.bus_session = bus_session
        self.store = StateStore(config.state_dir)
        self.interfaces = available("interface")
        """The installed interface plugins, listed once: entry points are scanned at start, not for every view."""
        self.active: Session | None = None
        self.clients: set[Client] = set()
        self.loop: asyncio.AbstractEventLoop | None = None
        self._timer: asyncio.TimerHandle | None = None
        self._tasks: list[asyncio.Task[Any]] = []
        self._keyboard: Any = None
        self._driving: asyncio.Task[Any] | None = None
        self._robot: dict[str, Any] | None = None
        self._robot_sent: dict[str, Any] | None = None
        self._trial: dict[str, Any] | None = None
        self._last_cue: tuple[str, int] | None = None
        self._interventions = 0
        self._seen: dict[str, Seen] = {}
        self._alive: list[str] = []
        self._envs: dict[str, Environment] = {}

    # --- lifecycle -----------------------------------------------------------------

    def attach(self, loop: asyncio.AbstractEventLoop) -> None:
        """Called on the web loop once it listens: resume the session that was active before a stop or crash."""
        self.loop = loop
        self._tasks += [loop.create_task(self._robot_feed()), loop.create_task(self._health_feed())]
        active = self._active_file()
        if active.is_file():
            participant = active.read_text().strip()
            try:
                self._activate(self.store.load(participant), resume=True)
            except (StateError, TeleassistError) as exc:
                self.log.error("could not resume the active session", extra={"fields": {"participant": participant, "error": str(exc)}})

    async def close(self) -> None:
        self._release_all()
        if self._timer is not None:
            self._timer.cancel()
        for task in [*self._tasks, *([self._driving] if self._driving else [])]:
            task.cancel()
        for client in list(self.clients):
            with contextlib.suppress(Exception):
                await client.ws.close()

    def _active_file(self) -> Any:
        return self.store.root / "active"

    # --- bus side ------------------------------------------------------------------

    def on_bus(self, msg: Any) -> None:
        """One message from the bus (on the web loop)."""
        try:
            if isinstance(msg, RobotState):
                self._robot = {
                    "type": "robot",
                    "trial_id": msg.trial_id,
                    "x": msg.x,
                    "y": msg.y,
                    "theta": msg.theta,
                    "mode": msg.mode,
                    "elapsed_s": msg.elapsed_s,
                    "moving": msg.moving,
                    "location": msg.location,
                }
            elif isinstance(msg, Heartbeat):
                self._seen[msg.instance] = Seen(
                    msg.service, msg.instance, msg.state, msg.interval_s, time.monotonic(), msg.pid, msg.uptime_s
                )
            elif isinstance(msg, MeasuredAction):
                # One per device sample: only a sample labelled in a phase 2 window changes the session (and is worth a view).
                if self.active is not None and (out := self.active.on_measured(msg)):
                    self._after(out)
            elif isinstance(msg, AssistanceDecision):
                self._decision(msg)
            elif isinstance(msg, TrialEvent):
                self._trial_event(msg)
        except Exception:
            self.log.exception("bus message handling failed")

    def _trial_event(self, msg: TrialEvent) -> None:
        if msg.kind == "start" or self._trial is None or self._trial.get("trial_id") != msg.trial_id:
            self._trial = {"type": "trial", "trial_id": msg.trial_id, "geometry": trial_geometry(msg.config)}
            self._interventions = 0
        self._trial = {**self._trial, "kind": msg.kind, "success": msg.success, "time_s": msg.time_s, "final_distance": msg.final_distance}
        self._broadcast(self._trial)
        if self.active is not None:
            now = time.time_ns()
            self._apply(lambda s: s.on_trial_event(msg, now))

    def _decision(self, msg: AssistanceDecision) -> None:
        if msg.outcome == "passed" or self.active is None:
            return
        key = (msg.interface, msg.event_id)
        if key == self._last_cue:  # one cue per blow or press, not one per sample
            return
        self._last_cue = key
        self._interventions += 1
        cue = self.active.state.cue
        self._broadcast(
            {
                "type": "cue",
                "outcome": msg.outcome,
                "measured": msg.measured,
                "output": msg.output,
                "show": cue != "off",
                "sound": cue == "sound",
                "count": self._interventions,
            }
        )

    # --- requests ------------------------------------------------------------------

    def connect(self, ws: Any, role: str) -> Client:
        client = Client(ws, role)
        self.clients.add(client)
        self._post(client, self.state_view())
        if self._trial is not None:
            self._post(client, self._trial)
        if self._robot is not None:
            self._post(client, self._robot)
        return client

    def disconnect(self, client: Client) -> None:
        self.clients.discard(client)
        if client.held:
            self._keys(client, [(k, False) for k in sorted(client.held)])

    def submit(self, data: bytes | str, *, role: str, client: Client | None) -> tuple[bool, str]:
        """Validate and apply one request; (False, why) when it was rejected, in which case nothing changed."""
        try:
            request = requests.decode_request(data)
        except requests.RequestError as exc:
            return False, str(exc)
        if role == "participant" and not isinstance(request, requests.PARTICIPANT_REQUESTS):
            return False, f"a {type(request).__name__} request can only come from the experimenter console"
        try:
            if isinstance(request, requests.Key):
                if client is not None:
                    self._keys(client, [(request.key, request.down)])
                return True, ""
            if isinstance(request, requests.ReleaseKeys):
                if client is not None:
                    self._keys(client, [(k, False) for k in sorted(client.held)])
                return True, ""
            if isinstance(request, requests.CreateParticipant):
                self._create(request)
                return True, ""
            if isinstance(request, requests.SelectParticipant):
                self._select(request.participant)
                return True, ""
            if self.active is None:
                return False, "no participant is selected: create or select one in the console first"
            now = time.time_ns()
            self._apply(lambda s: s.handle(request, now))
            return True, ""
        except TeleassistError as exc:
            return False, str(exc)

    def _create(self, request: requests.CreateParticipant) -> None:
        participant = check_participant_id(request.participant, self.config.participant_pattern)
        if self.store.exists(participant):
            raise TeleassistError(f"participant {participant} already exists; select it to resume the session")
        if request.interface not in self.interfaces:
            raise TeleassistError(f"no interface plugin {request.interface!r}; installed: {', '.join(self.interfaces)}")
        self._require_idle()
        env = self._env(request.interface)
        instance = self.config.instances.get(request.interface, request.interface)
        keys.check_segment(instance, "interface instance")
        session, out = Session.create(env, request, index=len(self.store.participants()), instance=instance, now_ns=time.time_ns())
        self.store.save(session.state)
        self._switch(session)
        self._after(out)

    def _select(self, participant: str) -> None:
        check_participant_id(participant, self.config.participant_pattern)
        if self.active is not None and self.active.state.participant == participant:
            raise TeleassistError(f"participant {participant} is already the active session")
        self._require_idle()
        self._activate(self.store.load(participant), resume=True)

    def _require_idle(self) -> None:
        s = self.active.state if self.active else None
        if s is not None and (s.open is not None or s.running is not None):
            raise TeleassistError(f"participant {s.participant} has a prompt or trial running: pause or stop it first")

    def _activate(self, state: Any, *, resume: bool) -> None:
        session = Session(state, self._env(state.interface))
        self._switch(session)
        self._after(session.resume(time.time_ns()) if resume else [])

    def _switch(self, session: Session) -> None:
        self._release_all()
        self.active = session
        self._keyboard = None
        self._active_file().parent.mkdir(parents=True, exist_ok=True)
        write_atomic(self._active_file(), lambda tmp: tmp.write_text(session.state.participant + "\n"))

    def _env(self, interface: str) -> Environment:
        if interface not in self._envs:
            self._envs[interface] = build_environment(self.config, interface, bus_session=self.bus_session)
        return self._envs[interface]

    # --- applying session changes -----------------------------------------------

    def _apply(self, fn: Callable[[Session], list[Header]]) -> None:
        session = self.active
        if session is None:
            return
        out = fn(session)
        self._after(out)

    def _after(self, out: list[Header]) -> None:
        session = self.active
        for msg in out:
            self._route(msg)
        if session is not None and session.dirty:
            self.store.save(session.state)
            session.dirty = False
        self._rearm()
        if out or session is not None:
            self._broadcast(self.state_view())

    def _route(self, msg: Header) -> None:
        instance = self.active.state.instance if self.active else None
        if isinstance(msg, AssistanceControl):
            name: str | None = "policy"
        elif isinstance(msg, TrialControl):
            name = "trial"
        elif isinstance(msg, AdaptationControl):
            name = "adaptation"
        elif isinstance(msg, (CalibrationPrompt, CalibrationResponse, UserModelAnnouncement)):
            name = instance
        else:
            name = None
        self._publish_msg(msg, name)

    def _rearm(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            self._timer = None
        if self.active is None or self.loop is None:
            return
        due = self.active.deadline()
        if due is not None:
            self._timer = self.loop.call_later(max(0.0, (due - time.time_ns()) / 1e9), self._on_timer)

    def _on_timer(self) -> None:
        self._timer = None
        try:
            now = time.time_ns()
            self._apply(lambda s: s.tick(now))
        except Exception:
            self.log.exception("session timer failed")

    # --- page keyboard -------------------------------------------------------------

    def _keys(self, client: Client, changes: list[tuple[str, bool]]) -> None:
        """Key changes from one page go through the interface's keyboard emulation (phase 2 and trials only)."""
        for key, down in changes:
            (client.held.add if down else client.held.discard)(key)
        session = self.active
        if session is None or not session.state.keyboard or session.state.stage not in ("phase2", "evaluation"):
            return
        kb = self._emulation(session)
        if kb is None:
            return
        now = time.time_ns()
        for key, down in changes:
            for sample in kb.handle(KeyEvent(key=key, down=down, t_ns=now)):
                self._publish_msg(sample, session.state.instance)
        if self._driving is None and self.loop is not None:
            self._driving = self.loop.create_task(self._drive(kb, session.state.instance))

    def _emulation(self, session: Session) -> Any:
        if self._keyboard is None:
            loaded = load_interface(session.state.interface)
            self._keyboard = loaded.keyboard(instance=session.state.instance)
        return self._keyboard

    async def _drive(self, kb: Any, instance: str) -> None:
        """The emulated device's clock: tick at its rate while keys are held or the pressure still moves.

        A late wake-up catches up tick by tick at the ticks' own times, so the
        emulated blow ramps in time as a real one does however busy the loop is.
        """
        period = round(1e9 / kb.rate_hz)
        due = time.time_ns()
        try:
            while True:
                now, moved = time.time_ns(), False
                for _ in range(max(1, min(250, (now - due) // period + 1))):  # at most a second of catching up
                    for sample in kb.tick(t_ns=due):
                        self._publish_msg(sample, instance)
                        moved = True
                    due += period
                due = max(due, now - period)
                if not moved and not any(c.held for c in self.clients):
                    return
                await asyncio.sleep(max(0.0, (due - time.time_ns()) / 1e9))
        finally:
            self._driving = None

    def _release_all(self) -> None:
        for client in self.clients:
            if client.held:
                self._keys(client, [(k, False) for k in sorted(client.held)])

    # --- feeds ---------------------------------------------------------------------

    def _post(self, client: Client, data: Any) -> None:
        if self.loop is not None:
            self.loop.create_task(client.send(data))

    def _broadcast(self, data: Any, role: str | None = None) -> None:
        for client in list(self.clients):
            if role is None or client.role == role:
                self._post(client, data)

    async def _robot_feed(self) -> None:
        while True:
            await asyncio.sleep(ROBOT_PERIOD_S)
            if self._robot is not None and self._robot is not self._robot_sent:
                self._robot_sent = self._robot
                self._broadcast(self._robot)

    async def _health_feed(self) -> None:
        assert self.loop is not None
        polled = 0.0
        while True:
            if time.monotonic() - polled > 2.0:
                polled = time.monotonic()
                with contextlib.suppress(Exception):
                    self._alive = await self.loop.run_in_executor(None, self._alive_fn)
            self._broadcast({"type": "health", **self.health_view()}, role="console")
            await asyncio.sleep(HEALTH_PERIOD_S)

    # --- views ---------------------------------------------------------------------

    def state_view(self) -> dict[str, Any]:
        s = self.active
        return {
            "type": "state",
            "session": s.view() if s else None,
            "participants": self.participants_view(),
            "interfaces": self.interfaces,
            "default_interface": self.config.interface,
            "conditions": list(self.config.conditions),
        }

    def participants_view(self) -> list[dict[str, Any]]:
        out = []
        for p in self.store.participants():
            try:
                st = self.store.load(p)
            except StateError:
                out.append({"participant": p, "stage": "unreadable", "interface": ""})
                continue
            out.append({"participant": p, "stage": st.stage, "interface": st.interface})
        return out

    def review_view(self) -> dict[str, Any]:
        if self.active is None:
            return {"ok": False, "error": "no participant is selected"}
        return {"participant": self.active.state.participant, **self.active.review_view()}

    def health_view(self) -> dict[str, Any]:
        """Every service seen by heartbeat or liveliness token: ok while its heartbeats are on time and its token is declared."""
        now = time.monotonic()
        alive = set()
        for key_expr in self._alive:
            parts = key_expr.split("/")
            if len(parts) >= 5:
                alive.add((parts[3], parts[4]))
        services = []
        for seen in sorted(self._seen.values(), key=lambda x: (x.service, x.instance)):
            age = now - seen.last
            token = not self._alive or (seen.service, seen.instance) in alive  # liveliness is polled: none yet is no verdict
            verdict = judge(token=token, state=seen.state, age_s=age, interval_s=seen.interval_s)
            note = "" if verdict == health.OK else "token gone" if verdict == health.NO_TOKEN else verdict
            services.append(
                {
                    "service": seen.service,
                    "instance": seen.instance,
                    "state": seen.state,
                    "age_s": round(age, 2),
                    "ok": not note,
                    "note": note,
                    "pid": seen.pid,
                }
            )
        beating = {(x["service"], x["instance"]) for x in services}
        for service, instance in sorted(alive - beating):
            services.append(
                {"service": service, "instance": instance, "state": "alive", "age_s": None, "ok": False, "note": "no heartbeat", "pid": 0}
            )
        present = {x["service"] for x in services if x["ok"]}
        return {"services": services, "missing": [k for k in EXPECTED_SERVICES if k not in present]}
