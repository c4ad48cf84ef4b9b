"""Motion paradigms: how a stream of robot commands becomes motion, as pure objects.

The simulator's teleoperation layer feeds every :class:`~teleassist.schemas.RobotCommand`
(after assistance) to the interface's paradigm and acts on the :class:`Drive`
it returns: ``phi`` is the interface action to map through f with the
robot's current mode ("" = stand still), ``speed`` in [0, 1], and
``switch`` is True exactly once per mode-switching blow or press.

Rules shared by every paradigm (domain notes §3):

- one mode switch per event: the first switch action of an event switches;
  the rest of that event is locked (no motion, no further switch) until it ends;
- "" (no command, deadband, filtered), ``end`` and any unknown input stop;
- :meth:`MotionParadigm.stop` (watchdog, lost signal) stops and drops any latch.

Momentary moves only while a motion command is held (the 2020 study).
Timed latch keeps moving after the event that started it ends, until
``latch_s`` has passed since that event's last command, or a new event
begins. Self-stop latch keeps moving until the user stops it with a new
event. Proportional is momentary with ``speed`` rescaled from the
command's magnitude over ``[lo, hi]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

from teleassist.schemas import RobotCommand

_NS = 1_000_000_000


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

    def step(self, command: RobotCommand, *, t_ns: int) -> Drive: ...

    def tick(self, *, t_ns: int) -> Drive: ...

    def stop(self) -> Drive: ...


class Momentary:
    """Motion while a motion command is held; one mode switch per event."""

    name = "momentary"

    def __init__(self, *, switches: frozenset[str]) -> None:
        self.switches = frozenset(switches)
        self._event: int | None = None
        self._locked = False
        self._drive = STOP

    def _new_event(self, command: RobotCommand) -> bool:
        if command.event_id != self._event:
            self._event = command.event_id
            self._locked = False
            return True
        return False

    def _held(self, command: RobotCommand) -> Drive:
        """Motion for a held motion command (momentary semantics)."""
        return Drive(command.action, 1.0)

    def step(self, command: RobotCommand, *, t_ns: int) -> Drive:
        self._new_event(command)
        if command.end or not command.action or self._locked:
            if command.end:
                self._event = None  # the next command starts a new event even if the id is reused
            self._drive = STOP
            return STOP
        if command.action in self.switches:
            self._locked = True
            self._drive = STOP
            return Drive(command.action, 0.0, switch=True)
        self._drive = self._held(command)
        return self._drive

    def tick(self, *, t_ns: int) -> Drive:
        return self._drive

    def stop(self) -> Drive:
        self._event = None
        self._locked = False
        self._drive = STOP
        return STOP


class Proportional(Momentary):
    """Momentary, with speed = (magnitude − lo) / (hi − lo), clipped to [0, 1]."""

    name = "proportional"

    def __init__(self, *, switches: frozenset[str], lo: float = 0.0, hi: float = 1.0) -> None:
        super().__init__(switches=switches)
        if not 0.0 <= lo < hi:
            raise ValueError(f"proportional paradigm: need 0 <= lo < hi, got lo={lo}, hi={hi}")
        self.lo, self.hi = lo, hi

    def _held(self, command: RobotCommand) -> Drive:
        speed = min(max((command.magnitude - self.lo) / (self.hi - self.lo), 0.0), 1.0)
        return Drive(command.action, speed) if speed > 0.0 else STOP


class SelfStopLatch(Momentary):
    """A motion command latches; motion continues until a new event stops it (that event is consumed as the stop)."""

    name = "self_stop_latch"

    def __init__(self, *, switches: frozenset[str]) -> None:
        super().__init__(switches=switches)
        self._latched = STOP
        self._stopping = False
        self._last_ns = 0

    def step(self, command: RobotCommand, *, t_ns: int) -> Drive:
        new = self._new_event(command)
        if new and self._latched.moving:
            self._latched, self._stopping = STOP, True  # this event is the stop: it does nothing else
        if self._stopping:
            if command.end:
                self._stopping = False
                self._event = None
            self._drive = STOP
            return STOP
        if command.end:
            self._event = None
            self._drive = self._latched
            return self._drive
        if not command.action or self._locked:
            return self._drive
        if command.action in self.switches:
            self._locked = True
            self._latched = STOP
            self._drive = STOP
            return Drive(command.action, 0.0, switch=True)
        self._latched = self._drive = Drive(command.action, 1.0)
        self._last_ns = t_ns
        return self._drive

    def stop(self) -> Drive:
        self._latched = STOP
        self._stopping = False
        return super().stop()


class TimedLatch(SelfStopLatch):
    """A self-stop latch that also releases ``latch_s`` seconds after the latching command's last sample."""

    name = "timed_latch"

    def __init__(self, *, switches: frozenset[str], latch_s: float = 2.0) -> None:
        super().__init__(switches=switches)
        if not latch_s > 0.0:
            raise ValueError(f"timed latch: latch_s must be > 0 s, got {latch_s}")
        self.latch_ns = int(latch_s * _NS)

    def step(self, command: RobotCommand, *, t_ns: int) -> Drive:
        self.tick(t_ns=t_ns)
        return super().step(command, t_ns=t_ns)

    def tick(self, *, t_ns: int) -> Drive:
        if self._latched.moving and t_ns - self._last_ns >= self.latch_ns:
            self._latched = STOP
            if self._event is None:
                self._drive = STOP
        return self._drive


PARADIGMS = ("momentary", "timed_latch", "self_stop_latch", "proportional")


def paradigm(name: str, *, switches: frozenset[str], latch_s: float = 2.0, lo: float = 0.0, hi: float = 1.0) -> MotionParadigm:
    """Build a paradigm by name (the value of an interface's ``paradigm`` config field)."""
    if name == "momentary":
        return Momentary(switches=switches)
    if name == "proportional":
        return Proportional(switches=switches, lo=lo, hi=hi)
    if name == "self_stop_latch":
        return SelfStopLatch(switches=switches)
    if name == "timed_latch":
        return TimedLatch(switches=switches, latch_s=latch_s)
    raise ValueError(f"unknown motion paradigm {name!r}; expected one of {', '.join(PARADIGMS)}")
