"""Motion paradigms: how a stream of robot commands becomes motion, as pure objects.

The simulator's teleoperation layer feeds every :class:`~teleassist.schemas.RobotCommand`
(after assistance) to the interface's paradigm and acts on the :class:`Drive`
it returns: ``phi`` is the interface action to map through f with the
robot's current mode ("" = stand still), ``speed`` in [0, 1], and
``switch`` is True exactly once per mode-switching blow or press.

A paradigm is built from the :class:`~teleassist.model.vocabulary.ControlMapping`
(``mapping=``): it then knows which actions move and which switch the mode
(per mode, when the caller passes ``mode=`` to :meth:`~MotionParadigm.step`),
and stops on anything else: a misspelt or foreign action never moves the robot.

Rules shared by every paradigm (domain notes §3):

- one mode switch per event: the first switch action of an event switches;
  that event id is then locked (no motion, no further switch) until the end
  marker *of that same id* arrives, whatever other ids arrive in between;
  a producer that does not number its events (event id 0) ends one with a
  no-command;
- "" (no command, deadband, filtered), ``end`` and any unknown input stop;
- hold-until-stale: a command holds for at most ``max_silence_s`` (0.2 s by
  default, the simulator watchdog's limit) after the upstream was last heard
  from. When an open event goes silent that long, :meth:`~MotionParadigm.tick`
  returns STOP, any latch is dropped and the event stays locked until its end,
  so a burst of late commands from a dead or partitioned upstream never
  resumes motion. Devices are event-driven (silent while held steady), so the
  host reports that the upstream is alive with :meth:`Momentary.alive` (on
  each of its heartbeats), or repeats the held command;
- :meth:`MotionParadigm.stop` (watchdog, lost signal) stops, drops any latch and
  locks the open event the same way.

Momentary moves only while a motion command is held (the 2020 study).
Timed latch keeps moving after the event that started it ends, until
``latch_s`` has passed since that event's last motion command (whether or not
its end arrived), or a new event begins. Self-stop latch keeps moving until
the user stops it with a new event. Proportional is momentary with ``speed``
rescaled from the command's magnitude over ``[lo, hi]``.
"""

from __future__ import annotations

import warnings
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Annotated, Literal, Protocol, get_args

import msgspec

from teleassist.model.vocabulary import ControlMapping
from teleassist.schemas import RobotCommand

_NS = 1_000_000_000
DEFAULT_MAX_SILENCE_S = 0.2
"""Hold-until-stale limit, seconds: the simulator watchdog's 200 ms without input."""
DEFAULT_LATCH_S = 2.0
"""How long a timed latch holds after the latching event's last motion command, seconds."""

Paradigm = Literal["momentary", "timed_latch", "self_stop_latch", "proportional"]
"""The motion paradigms by name, as an interface configuration's ``paradigm`` field names them."""
PARADIGMS: tuple[str, ...] = get_args(Paradigm)
Silence = Annotated[float, msgspec.Meta(gt=0.0, le=5.0, description="Hold-until-stale limit, seconds (0-5).")]
"""The type of a ``max_silence_s`` field: an open event silent this long stops."""
LatchSeconds = Annotated[float, msgspec.Meta(gt=0.0, le=60.0, description="Timed-latch hold, seconds (0-60).")]


class MotionSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The motion-paradigm fields of an interface configuration: inherit them, so every interface offers the same ones."""

    paradigm: Paradigm = "momentary"
    """How commands become motion in the robot's teleoperation layer."""
    latch_s: LatchSeconds = DEFAULT_LATCH_S
    """timed_latch: seconds the latch holds after the latching event's last motion command, whether or not its end arrived."""
    max_silence_s: Silence = DEFAULT_MAX_SILENCE_S
    """Every paradigm: an event whose commands stop for this long without an end stops, and stays stopped until it ends."""


UNNUMBERED = 0
"""The event id of a producer that does not number its events; a no-command ends its event."""
_LOCK_MEMORY = 64
"""Locked event ids remembered at once (the oldest is forgotten first); far more than can interleave."""

Kind = Literal["motion", "switch"]


@dataclass(frozen=True)
class Drive:
    """What the robot does now: move by ``phi`` at ``speed``, or switch mode once (``switch``)."""

    phi: str = ""
    speed: float = 0.0
    switch: bool = False

    @property
    def moving(self) -> bool:
        return bool(self.phi) and not self.switch and self.speed > 0.0


STOP = Drive()


class MotionParadigm(Protocol):
    name: str
    max_silence_s: float

    def step(self, command: RobotCommand, *, t_ns: int, mode: str | None = None) -> Drive: ...

    def tick(self, *, t_ns: int) -> Drive: ...

    def alive(self, *, t_ns: int) -> Drive: ...

    def stop(self) -> Drive: ...


class ActionKinds:
    """Which interface actions move and which switch the mode, per mode of a control mapping.

    Without ``mode`` an action is a switch if it switches in any mode (the
    safe reading: a switch moves nothing) and motion if it moves in some mode;
    an action the mapping never uses is unknown (None).
    """

    def __init__(self, mapping: ControlMapping | None = None, *, switches: Iterable[str] = ()) -> None:
        extra = frozenset(switches)
        self.mapping = mapping
        self.by_mode: dict[str, tuple[frozenset[str], frozenset[str]]] = {}
        if mapping is not None:
            task = mapping.task
            for mode in task.modes:
                row = mapping.table[mode]
                switch = frozenset(row[a] for a in task.mode_switches) | (extra & frozenset(row.values()))
                self.by_mode[mode] = (frozenset(row.values()) - switch, switch)
        self.switches: frozenset[str] = extra
        self.motion: frozenset[str] | None = None  # legacy: no mapping, so every action that is not a switch moves
        if mapping is not None:  # only what the mapping uses: an unmapped "switch" is as unknown as a typo
            self.switches = frozenset().union(*(s for _, s in self.by_mode.values()))
            self.motion = frozenset().union(*(m for m, _ in self.by_mode.values())) - self.switches

    def kind(self, action: str, mode: str | None = None) -> Kind | None:
        if mode is not None and mode in self.by_mode:
            motion, switch = self.by_mode[mode]
            return "switch" if action in switch else "motion" if action in motion else None
        if action in self.switches:
            return "switch"
        if self.motion is None or action in self.motion:
            return "motion"
        return None


class Momentary:
    """Motion while a motion command is held; one mode switch per event."""

    name = "momentary"

    def __init__(
        self,
        *,
        switches: frozenset[str] = frozenset(),
        mapping: ControlMapping | None = None,
        max_silence_s: float = DEFAULT_MAX_SILENCE_S,
    ) -> None:
        if mapping is None:
            warnings.warn(
                f"{type(self).__name__} built from switches alone cannot tell an unknown action from motion; pass mapping=",
                DeprecationWarning,
                stacklevel=3,
            )
        if not 0.0 < max_silence_s <= 60.0:
            raise ValueError(f"{self.name}: max_silence_s must be in (0, 60] s, got {max_silence_s}")
        self.kinds = ActionKinds(mapping, switches=switches)
        self.switches = self.kinds.switches
        self.max_silence_s = max_silence_s
        self.max_silence_ns = int(max_silence_s * _NS)
        self.rejected = 0
        """Commands stopped because their action is not one of the mapping's."""
        self._current: int | None = None  # the open event
        self._ended: int | None = None  # the last event that ended (its trailing no-commands are idle)
        self._locked: OrderedDict[int, None] = OrderedDict()
        self._heard_ns: int | None = None
        self._drive = STOP

    # --- event bookkeeping shared by every paradigm ---------------------------

    def _lock(self, event: int) -> None:
        self._locked[event] = None
        self._locked.move_to_end(event)
        while len(self._locked) > _LOCK_MEMORY:
            self._locked.popitem(last=False)

    def locked(self, event: int) -> bool:
        """True while ``event`` may do nothing (it switched, went stale or was stopped) until its end."""
        return event in self._locked

    def _hear(self, command: RobotCommand, t_ns: int) -> None:
        """Expire what went stale before this command, then note it: ends unlock only their own id."""
        self._expire(t_ns)
        self._heard_ns = t_ns
        e = command.event_id
        if command.end:
            self._locked.pop(e, None)
            if e == self._current:
                self._current, self._ended = None, e
        elif e == UNNUMBERED and not command.action:
            self._locked.pop(e, None)

    def _expire(self, t_ns: int) -> None:
        if self._heard_ns is not None and self._current is not None and t_ns - self._heard_ns > self.max_silence_ns and self._holding():
            self._halt()

    def _holding(self) -> bool:
        return self._drive.moving

    def _halt(self) -> None:
        """Stop, drop any latch, and lock the open event until its end: nothing resumes mid-event."""
        if self._current is not None:
            self._lock(self._current)
        self._drive = STOP

    def _kind(self, command: RobotCommand, mode: str | None) -> Kind | None:
        kind = self.kinds.kind(command.action, mode)
        if kind is None:
            self.rejected += 1
        return kind

    # --- the paradigm ----------------------------------------------------------

    def _held(self, command: RobotCommand) -> Drive:
        """Motion for a held motion command (momentary semantics)."""
        return Drive(command.action, 1.0)

    def step(self, command: RobotCommand, *, t_ns: int, mode: str | None = None) -> Drive:
        self._hear(command, t_ns)
        e = command.event_id
        if command.end or not command.action or self.locked(e):
            self._drive = STOP
            return STOP
        self._current = e
        kind = self._kind(command, mode)
        if kind is None:
            self._drive = STOP
            return STOP
        if kind == "switch":
            self._lock(e)
            self._drive = STOP
            return Drive(command.action, 0.0, switch=True)
        self._drive = self._held(command)
        return self._drive

    def tick(self, *, t_ns: int) -> Drive:
        self._expire(t_ns)
        return self._drive

    def alive(self, *, t_ns: int) -> Drive:
        """The upstream (adapter, policy) is alive at ``t_ns`` (a heartbeat): a held command stays fresh though the device is silent.

        What went stale before ``t_ns`` stays stopped: liveness never resumes motion.
        """
        self._expire(t_ns)
        if self._heard_ns is not None:
            self._heard_ns = max(self._heard_ns, t_ns)
        return self._drive

    def stop(self) -> Drive:
        self._halt()
        self._current = None
        return STOP


class Proportional(Momentary):
    """Momentary, with speed = (magnitude − lo) / (hi − lo), clipped to [0, 1]."""

    name = "proportional"

    def __init__(
        self,
        *,
        switches: frozenset[str] = frozenset(),
        mapping: ControlMapping | None = None,
        lo: float = 0.0,
        hi: float = 1.0,
        max_silence_s: float = DEFAULT_MAX_SILENCE_S,
    ) -> None:
        super().__init__(switches=switches, mapping=mapping, max_silence_s=max_silence_s)
        if not 0.0 <= lo < hi:
            raise ValueError(f"proportional paradigm: need 0 <= lo < hi, got lo={lo}, hi={hi}")
        self.lo, self.hi = lo, hi

    def _held(self, command: RobotCommand) -> Drive:
        speed = min(max((command.magnitude - self.lo) / (self.hi - self.lo), 0.0), 1.0)
        return Drive(command.action, speed) if speed > 0.0 else STOP


class SelfStopLatch(Momentary):
    """A motion command latches; motion continues until a new event stops it (that event is consumed as the stop)."""

    name = "self_stop_latch"

    def __init__(
        self, *, switches: frozenset[str] = frozenset(), mapping: ControlMapping | None = None, max_silence_s: float = DEFAULT_MAX_SILENCE_S
    ) -> None:
        super().__init__(switches=switches, mapping=mapping, max_silence_s=max_silence_s)
        self._latched = STOP
        self._last_ns = 0

    def _holding(self) -> bool:
        return self._drive.moving or self._latched.moving

    def _halt(self) -> None:
        super()._halt()
        self._latched = STOP

    def _new_event(self, command: RobotCommand) -> bool:
        """A command of another event than the open one, except the idle no-commands that trail an ended event."""
        e = command.event_id
        return e != self._current and not (e == self._ended and not command.action)

    def step(self, command: RobotCommand, *, t_ns: int, mode: str | None = None) -> Drive:
        new = self._new_event(command)
        self._hear(command, t_ns)
        e = command.event_id
        if new and not command.end and self._latched.moving:
            self._latched = self._drive = STOP
            self._current = e
            self._lock(e)  # this event is the stop: it does nothing else until it ends
            return STOP
        if command.end:
            self._drive = self._latched
            return self._drive
        if self.locked(e):
            return self._drive
        if not command.action:
            if new:
                self._current = e
            return self._drive
        self._current = e
        kind = self._kind(command, mode)
        if kind is None:  # unknown input stops, latch included
            self._latched = self._drive = STOP
            return STOP
        if kind == "switch":
            self._lock(e)
            self._latched = self._drive = STOP
            return Drive(command.action, 0.0, switch=True)
        self._latched = self._drive = Drive(command.action, 1.0)
        self._last_ns = t_ns
        return self._drive

    def stop(self) -> Drive:
        self._latched = STOP
        return super().stop()


class TimedLatch(SelfStopLatch):
    """A self-stop latch that also releases ``latch_s`` seconds after the latching event's last motion command, end or no end."""

    name = "timed_latch"

    def __init__(
        self,
        *,
        switches: frozenset[str] = frozenset(),
        mapping: ControlMapping | None = None,
        latch_s: float = DEFAULT_LATCH_S,
        max_silence_s: float = DEFAULT_MAX_SILENCE_S,
    ) -> None:
        super().__init__(switches=switches, mapping=mapping, max_silence_s=max_silence_s)
        if not latch_s > 0.0:
            raise ValueError(f"timed latch: latch_s must be > 0 s, got {latch_s}")
        self.latch_ns = int(latch_s * _NS)

    def _expire(self, t_ns: int) -> None:
        if self._latched.moving and t_ns - self._last_ns >= self.latch_ns:
            self._latched = self._drive = STOP
        super()._expire(t_ns)

    def tick(self, *, t_ns: int) -> Drive:
        self._expire(t_ns)
        return self._drive


def paradigm(
    name: str,
    *,
    switches: frozenset[str] = frozenset(),
    mapping: ControlMapping | None = None,
    latch_s: float = DEFAULT_LATCH_S,
    lo: float = 0.0,
    hi: float = 1.0,
    max_silence_s: float = DEFAULT_MAX_SILENCE_S,
) -> MotionParadigm:
    """Build a paradigm by name (the value of an interface's ``paradigm`` config field) for a control mapping."""
    common = dict(switches=switches, mapping=mapping, max_silence_s=max_silence_s)
    if name == "momentary":
        return Momentary(**common)  # type: ignore[arg-type]
    if name == "proportional":
        return Proportional(lo=lo, hi=hi, **common)  # type: ignore[arg-type]
    if name == "self_stop_latch":
        return SelfStopLatch(**common)  # type: ignore[arg-type]
    if name == "timed_latch":
        return TimedLatch(latch_s=latch_s, **common)  # type: ignore[arg-type]
    raise ValueError(f"unknown motion paradigm {name!r}; expected one of {', '.join(PARADIGMS)}")
