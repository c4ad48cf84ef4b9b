"""The robot plugin contract: what a robot declares, and the session object the robot service drives.

A robot plugin is registered under the entry-point group ``teleassist.robots``
and loaded by name with :func:`teleassist.plugins.load_robot`. It declares

- the tasks it can run (``tasks``: each a :class:`TaskSpec`, the control
  modes and task actions that an interface's mapping f and the assistance refer to),
- how an interface drives it (``mapping``: the interface's f onto one of those tasks),
- its trials (``trial_type``, a msgspec Struct that travels as JSON in
  :class:`~teleassist.schemas.TrialEvent`; ``trials`` draws a seeded schedule of them),

and opens a :class:`Robot` for one session. The robot service (the
``simulator`` stage) turns the commands after assistance into one
:class:`~teleassist.task.RobotInput` per physics step through the interface's
motion paradigm, runs the trial lifecycle and the watchdog, and asks the
robot to step, to report its state (pose, mode, a* and the action costs, so
the inference never has to ask) and to stop.

The host designs the contract (pluggy's rule): a robot never sees a Zenoh
session. A robot that talks to hardware over Zenoh (the ``ros2`` robot)
returns what it needs as data: :meth:`Robot.wiring` names the liveliness
tokens to declare and the key expressions to subscribe, :meth:`Robot.receive`
takes each sample that arrives on them, and :meth:`Robot.outbox` hands over
the puts (:class:`Put`: key, payload, attachment) to make after each step.
The host does the I/O. A simulated robot has no wiring and an empty outbox.

Growth rule: as for interfaces, the contract grows only by optional members
with a default in :class:`RobotPlugin`, and every plugin method is
keyword-only and is passed only the keywords it declares.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import msgspec

from teleassist.errors import PluginError
from teleassist.model.vocabulary import ControlMapping, TaskSpec
from teleassist.plugins._contract import call_accepting
from teleassist.schemas import RobotState
from teleassist.task.dynamics import RobotInput
from teleassist.task.metrics import TrialOutcome
from teleassist.task.trial import DEFAULT_TIME_LIMIT_S, Trial

if TYPE_CHECKING:
    from teleassist.plugins._registry import LoadedInterface, PluginInfo

ROBOT_GROUP = "teleassist.robots"
DEFAULT_ROBOT = "point_robot"
"""The robot a deployment drives when its robot service names none: the 2020 study's 3-DoF point robot."""
CLOCKS = ("lockstep", "wall")


@dataclass(frozen=True)
class Put:
    """One sample for the host to put on the bus: a key expression outside teleassist's own, its payload and attachment."""

    key: str
    payload: bytes
    attachment: bytes | None = None


@dataclass(frozen=True)
class Wiring:
    """What a robot needs of the bus besides its puts: liveliness tokens to declare and key expressions to subscribe."""

    tokens: tuple[str, ...] = ()
    subscriptions: tuple[str, ...] = ()


NO_WIRING = Wiring()


@runtime_checkable
class Robot(Protocol):
    """One robot for one session, driven by the robot service one physics step at a time.

    ``begin`` puts it at a trial's start (a real robot anchors the trial
    where it stands); ``step`` applies the input held for ``dt`` seconds;
    ``stop`` is the safety stop (a watchdog, a stale or refused command, the
    service stopping): it must leave the robot not moving, whatever it held.
    ``message`` is the state as the bus message, with a* and the action costs
    of the robot's discrete state in the trial, or ``optimal_known=False``
    when the robot cannot tell (then no assistance that needs a* acts).
    ``probe`` answers the optimal-action query for another state of the same
    trial (None when the asked state cannot be read). Nothing here may raise
    on bad input from the bus: :meth:`receive` counts and ignores it.
    """

    mapping: ControlMapping
    rejected: int
    """Samples from the bus refused by :meth:`receive` (a counter the host exports)."""

    def begin(self, trial: Any) -> None: ...

    def step(self, command: RobotInput, *, dt: float, t_ns: int) -> None: ...

    def stop(self, *, t_ns: int) -> None: ...

    def mode(self) -> str: ...

    def at_goal(self) -> bool: ...

    def timed_out(self) -> bool: ...

    def outcome(self) -> TrialOutcome: ...

    def message(self, trial_id: str = "") -> RobotState: ...

    def probe(self, asked: RobotState) -> RobotState | None: ...

    def wiring(self, *, zid: str) -> Wiring: ...

    def receive(self, key: str, payload: bytes, *, t_ns: int) -> None: ...

    def outbox(self) -> list[Put]: ...


class SimulatedRobot:
    """A :class:`Robot` around a simulated body with the point robot's API (``reset``, ``step``, ``at_goal``, ``timed_out``,
    ``outcome``, ``message``, ``probe``): the robot state is the body's immutable state value, stepped purely.

    The built-in ``point_robot`` and ``arm6`` are this class around
    :class:`~teleassist.task.PointRobot` and :class:`~teleassist.task.arm6_robot.ArmRobot`.
    """

    rejected = 0

    def __init__(self, body: Callable[[Any], Any], mapping: ControlMapping, *, robot: str) -> None:
        """``body(trial)``: the simulated robot of one trial."""
        self.mapping, self.robot = mapping, robot
        self._body_of = body
        self.body: Any = None
        self.state: Any = None

    def begin(self, trial: Any) -> None:
        self.body = self._body_of(trial)
        self.state = self.body.reset()

    def step(self, command: RobotInput, *, dt: float, t_ns: int) -> None:
        if self.body is not None:
            self.state = self.body.step(self.state, command, dt)

    def stop(self, *, t_ns: int) -> None:
        """Simulated motion lasts only while an input is held: nothing to undo (the host drops the input)."""

    def mode(self) -> str:
        return self.mapping.task.modes[self.state.mode] if self.state is not None else self.mapping.task.modes[0]

    def at_goal(self) -> bool:
        return bool(self.body.at_goal(self.state))

    def timed_out(self) -> bool:
        return bool(self.body.timed_out(self.state))

    def outcome(self) -> TrialOutcome:
        return self.body.outcome(self.state)  # type: ignore[no-any-return]

    def message(self, trial_id: str = "") -> RobotState:
        if self.body is None:
            return RobotState(x=0.0, y=0.0, theta=0.0, mode=self.mapping.task.modes[0], robot=self.robot)
        msg: RobotState = self.body.message(self.state, trial_id)
        msg.robot = self.robot
        return msg

    def probe(self, asked: RobotState) -> RobotState | None:
        return None if self.body is None else self.body.probe(asked)

    def wiring(self, *, zid: str) -> Wiring:
        return NO_WIRING

    def receive(self, key: str, payload: bytes, *, t_ns: int) -> None:
        """A simulated robot subscribes to nothing."""

    def outbox(self) -> list[Put]:
        return []


class NoConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A robot without settings."""


class RobotPlugin:
    """Base class with every optional member's default; a robot plugin must set ``name`` and implement ``tasks`` and ``open``."""

    name: ClassVar[str]
    config_type: ClassVar[type[msgspec.Struct]] = NoConfig
    trial_type: ClassVar[type[msgspec.Struct]] = Trial
    """The Struct a trial configuration decodes to (``TrialControl.config``, ``TrialEvent.config``)."""
    clocks: ClassVar[tuple[str, ...]] = CLOCKS
    """The robot service clocks it runs on: a real robot only on the wall clock."""
    time_limit_s: ClassVar[float] = DEFAULT_TIME_LIMIT_S
    """A trial's time limit when the schedule sets none (the point robot's 50 s, the 2020 study's)."""

    def tasks(self, *, config: Any) -> tuple[TaskSpec, ...]:
        raise NotImplementedError

    def mapping(self, *, interface: LoadedInterface, interface_config: Any, config: Any) -> ControlMapping:
        """The interface's default mapping onto the first of this robot's tasks that the interface declares."""
        own = tuple(call_accepting(self.tasks, config=config))
        for task in own:
            if task in interface.tasks:
                return interface.default_mapping(task=task, config=interface_config)
        raise PluginError(
            f"robot {self.name!r} runs {', '.join(t.name for t in own)}; interface {interface.name!r} maps onto "
            f"{', '.join(t.name for t in interface.tasks) or 'nothing'}"
        )

    def trial_type_of(self, *, config: Any) -> type[msgspec.Struct]:
        """The trial Struct under ``config`` (a robot whose task is a setting overrides it); default: ``trial_type``."""
        return self.trial_type

    def trials(self, *, config: Any, n: int, seed: int, time_limit_s: float, turns: Sequence[int]) -> list[Any]:
        """``n`` seeded trials for a generated schedule."""
        raise PluginError(f"robot {self.name!r} draws no trials of its own: use a trial set or the study's schedule")

    def knows_task(self, *, config: Any) -> bool:
        """Whether the robot can say where it is on the task (a* and the action costs); a robot without a state input cannot."""
        return True

    def open(self, *, config: Any, mapping: ControlMapping, dt: float) -> Robot:
        raise NotImplementedError


ROBOT_METHODS: dict[str, frozenset[str]] = {
    "tasks": frozenset({"config"}),
    "mapping": frozenset({"interface", "interface_config", "config"}),
    "trials": frozenset({"config", "n", "seed", "time_limit_s", "turns"}),
    "trial_type_of": frozenset({"config"}),
    "knows_task": frozenset({"config"}),
    "open": frozenset({"config", "mapping", "dt"}),
}
"""Method name -> the keyword arguments the host may pass (a stray one fails validation)."""
_ROBOT_REQUIRED = ("tasks", "open")


@dataclass(frozen=True)
class LoadedRobot:
    """A validated robot plugin: the host calls these methods, never the plugin object directly."""

    info: PluginInfo
    plugin: Any
    config_type: type[msgspec.Struct]
    trial_type: type[msgspec.Struct]
    clocks: tuple[str, ...] = field(default=CLOCKS)
    time_limit_s: float = DEFAULT_TIME_LIMIT_S

    @property
    def name(self) -> str:
        return self.info.name

    def _fn(self, method: str) -> Callable[..., Any]:
        fn = getattr(self.plugin, method, None)
        if callable(fn):
            return fn  # type: ignore[no-any-return]
        return getattr(RobotPlugin, method).__get__(self.plugin)  # type: ignore[no-any-return]

    def config(self, data: Any = None) -> msgspec.Struct:
        from teleassist.plugins._studies import validated_config

        return validated_config(self.config_type, data, f"robot {self.name!r}")  # type: ignore[no-any-return]

    def tasks(self, *, config: msgspec.Struct | None = None) -> tuple[TaskSpec, ...]:
        return tuple(call_accepting(self._fn("tasks"), config=self._cfg(config)))

    def mapping(self, *, interface: LoadedInterface, interface_config: Any = None, config: msgspec.Struct | None = None) -> ControlMapping:
        """The interface's f onto this robot; PluginError when the robot cannot be driven by it."""
        mapping = call_accepting(
            self._fn("mapping"), interface=interface, interface_config=interface.config(interface_config), config=self._cfg(config)
        )
        if not isinstance(mapping, ControlMapping) or mapping.interface != interface.spec:
            raise PluginError(f"robot {self.name!r}: mapping() for interface {interface.name!r} did not return its ControlMapping")
        if mapping.task not in self.tasks(config=config):
            raise PluginError(f"robot {self.name!r}: mapping() maps onto {mapping.task.name}, which is not one of its tasks")
        return mapping

    def trials(
        self, *, n: int, seed: int, time_limit_s: float, turns: Sequence[int] = (3,), config: msgspec.Struct | None = None
    ) -> list[Any]:
        out = list(
            call_accepting(self._fn("trials"), config=self._cfg(config), n=n, seed=seed, time_limit_s=time_limit_s, turns=tuple(turns))
        )
        kind = self.trial_type_of(config=config)
        wrong = [type(t).__name__ for t in out if not isinstance(t, kind)]
        if wrong:
            raise PluginError(f"robot {self.name!r}: trials() returned {', '.join(sorted(set(wrong)))}, not {kind.__name__}")
        return out

    def trial_type_of(self, *, config: msgspec.Struct | None = None) -> type[msgspec.Struct]:
        return call_accepting(self._fn("trial_type_of"), config=self._cfg(config))  # type: ignore[no-any-return]

    def decode_trial(self, document: str | bytes, *, config: msgspec.Struct | None = None) -> Any:
        """A trial configuration from its JSON; ValidationError, DecodeError or ConfigError when it is not one of this robot's."""
        return msgspec.json.decode(document, type=self.trial_type_of(config=config))

    def accepts(self, trial: Any, *, config: msgspec.Struct | None = None) -> bool:
        return isinstance(trial, self.trial_type_of(config=config))

    def knows_task(self, *, config: msgspec.Struct | None = None) -> bool:
        return bool(call_accepting(self._fn("knows_task"), config=self._cfg(config)))

    def open(self, *, mapping: ControlMapping, dt: float, config: msgspec.Struct | None = None) -> Robot:
        robot = call_accepting(self._fn("open"), config=self._cfg(config), mapping=mapping, dt=dt)
        missing = [
            m
            for m in ("begin", "step", "stop", "mode", "at_goal", "timed_out", "outcome", "message", "probe")
            if not callable(getattr(robot, m, None))
        ]
        if missing:
            raise PluginError(f"robot {self.name!r}: open() returned an object without {', '.join(missing)}")
        return _complete(robot)

    def _cfg(self, config: msgspec.Struct | None) -> msgspec.Struct:
        return self.config_type() if config is None else config


class _Completed:
    """A robot with the optional I/O members it omits filled in (no wiring, nothing to receive, an empty outbox)."""

    def __init__(self, robot: Any) -> None:
        self._robot = robot

    def __getattr__(self, name: str) -> Any:
        return getattr(self._robot, name)

    @property
    def rejected(self) -> int:
        return int(getattr(self._robot, "rejected", 0))

    def wiring(self, *, zid: str) -> Wiring:
        fn = getattr(self._robot, "wiring", None)
        return fn(zid=zid) if callable(fn) else NO_WIRING

    def receive(self, key: str, payload: bytes, *, t_ns: int) -> None:
        fn = getattr(self._robot, "receive", None)
        if callable(fn):
            fn(key, payload, t_ns=t_ns)

    def outbox(self) -> list[Put]:
        fn = getattr(self._robot, "outbox", None)
        return list(fn()) if callable(fn) else []


def _complete(robot: Any) -> Robot:
    if all(callable(getattr(robot, m, None)) for m in ("wiring", "receive", "outbox")) and isinstance(
        getattr(robot, "rejected", None), int
    ):
        return robot  # type: ignore[no-any-return]
    return _Completed(robot)  # type: ignore[return-value]


def validate_robot(obj: Any, *, info: PluginInfo) -> LoadedRobot:
    """Check a robot object against the contract (every problem at once) and wrap it."""
    from teleassist.plugins._registry import signature_problems

    who = f"robot plugin {info.name!r} ({info.package} {info.version}, {info.value})"
    problems: list[str] = []
    if getattr(obj, "name", None) != info.name:
        problems.append(f"its name attribute is {getattr(obj, 'name', None)!r}, not the entry-point name {info.name!r}")
    config_type = getattr(obj, "config_type", NoConfig)
    if not (inspect.isclass(config_type) and issubclass(config_type, msgspec.Struct)):
        problems.append(f"config_type must be a msgspec.Struct subclass, got {config_type!r}")
    else:
        try:
            msgspec.convert(msgspec.to_builtins(config_type()), config_type)
            msgspec.json.schema(config_type)
        except Exception as exc:
            problems.append(f"config_type() must build a valid default configuration with a JSON Schema: {exc}")
    trial_type = getattr(obj, "trial_type", Trial)
    if not (inspect.isclass(trial_type) and issubclass(trial_type, msgspec.Struct)):
        problems.append(f"trial_type must be a msgspec.Struct subclass, got {trial_type!r}")
    clocks = tuple(getattr(obj, "clocks", CLOCKS))
    if not clocks or not set(clocks) <= set(CLOCKS):
        problems.append(f"clocks must name some of {', '.join(CLOCKS)}, got {clocks!r}")
    for method in _ROBOT_REQUIRED:
        fn = getattr(obj, method, None)
        if not callable(fn) or getattr(type(obj), method, None) is getattr(RobotPlugin, method):
            problems.append(f"it has no {method}() method")
    for method, allowed in ROBOT_METHODS.items():
        fn = getattr(obj, method, None)
        if callable(fn):
            problems.extend(signature_problems(method, fn, allowed))
    if problems:
        raise PluginError(f"{who} is invalid: {'; '.join(problems)}")
    time_limit_s = getattr(obj, "time_limit_s", DEFAULT_TIME_LIMIT_S)
    if not (isinstance(time_limit_s, (int, float)) and 0 < time_limit_s <= 3600):
        problems.append(f"time_limit_s must be a number of seconds in (0, 3600], got {time_limit_s!r}")
    loaded = LoadedRobot(
        info=info, plugin=obj, config_type=config_type, trial_type=trial_type, clocks=clocks, time_limit_s=float(time_limit_s)
    )
    try:
        tasks = loaded.tasks()
        if not tasks or not all(isinstance(t, TaskSpec) for t in tasks):
            problems.append("tasks() must return a non-empty tuple of TaskSpec")
    except Exception as exc:  # the plugin's own code failed on its default configuration
        problems.append(f"tasks() fails on its default configuration: {type(exc).__name__}: {exc}")
    if problems:
        raise PluginError(f"{who} is invalid: {'; '.join(problems)}")
    return loaded
