"""Device backends: read input hardware into :class:`DeviceState` readings.

A backend is generic over a class of hardware (Linux joystick devices, Linux
evdev devices, SDL joysticks through pygame); the interface plugin turns a
reading into its own raw sample (``from_device``), because a USB HID
sip-and-puff such as the Origin Instruments Breeze presents itself as a
joystick whose first axis is the pressure.

Devices are named by a *persistent id* (the ``/dev/input/by-id`` link name,
or SDL's GUID) so a device that is unplugged and plugged back in, possibly
under another ``jsN``, is found again: :class:`Reconnecting` reports the
loss as a disconnected reading (every interface turns that into a stop) and
reopens the same id when it reappears.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Protocol

import msgspec

from teleassist.errors import TeleassistError


class DeviceError(TeleassistError):
    """A device could not be found, opened or read; the message lists what was found."""


@dataclass(frozen=True)
class DeviceInfo:
    """One device a backend can open."""

    id: str
    """Persistent id: stable across re-plugging (by-id link name, SDL GUID); the node name when nothing better exists."""
    path: str
    name: str
    backend: str
    persistent: bool = True

    def describe(self) -> str:
        return f"{self.id} ({self.name or 'unnamed'}, {self.path})"


class DeviceState(msgspec.Struct, frozen=True, gc=False):
    """The whole state of a device after one reading: axes in [-1, 1], buttons 0/1.

    A Struct, not a frozen dataclass: one is made per reading on the way to the robot, and a frozen
    dataclass sets each field through ``object.__setattr__``.
    """

    device: str
    t_ns: int
    axes: tuple[float, ...] = ()
    buttons: tuple[int, ...] = ()
    connected: bool = True


class DeviceStream(Protocol):
    def read(self, *, timeout_s: float) -> list[DeviceState]: ...

    def close(self) -> None: ...


class DeviceBackend(Protocol):
    name: str

    def available(self) -> bool: ...

    def list_devices(self) -> list[DeviceInfo]: ...

    def open(self, device: DeviceInfo) -> DeviceStream: ...


def find_device(backend: DeviceBackend, wanted: str | None = None) -> DeviceInfo:
    """The device ``wanted`` (persistent id, path or node name), or the only/first one when None; DeviceError lists what was found."""
    devices = backend.list_devices()
    if wanted is None:
        if devices:
            return devices[0]
    else:
        for d in devices:
            if wanted in (d.id, d.path, d.path.rsplit("/", 1)[-1]):
                return d
    found = "; ".join(d.describe() for d in devices) or "none"
    what = f"no device {wanted!r}" if wanted else "no device at all"
    raise DeviceError(f"backend {backend.name!r} found {what}; devices found: {found}")


@dataclass
class Reconnecting:
    """A stream that survives unplugging: a lost device yields one disconnected reading, then the same id is reopened when it is back."""

    backend: DeviceBackend
    device_id: str
    retry_s: float = 0.5
    clock: Callable[[], float] = time.monotonic
    wall_ns: Callable[[], int] = time.time_ns
    _stream: DeviceStream | None = field(default=None, init=False)
    _next_try: float = field(default=0.0, init=False)
    opens: int = field(default=0, init=False)
    """How often the device was opened: 1 + the number of times it came back (the adapter exports it)."""
    failures: int = field(default=0, init=False)
    """Reads that raised (an I/O error, a pygame error): each became a disconnected reading (the adapter exports it)."""
    last_error: str = field(default="", init=False)
    """The last such error, for the log."""

    def read(self, *, timeout_s: float) -> list[DeviceState]:
        """Readings; a read that raises is a lost device: one disconnected reading, then the id is reopened after ``retry_s``."""
        if self._stream is None:
            if self.clock() < self._next_try:
                return []
            try:
                info = find_device(self.backend, self.device_id)
                self._stream = self.backend.open(info)
            except Exception as exc:
                self._next_try = self.clock() + self.retry_s
                self.last_error = f"{type(exc).__name__}: {exc}"
                return []
            self.opens += 1
        try:
            states = self._stream.read(timeout_s=timeout_s)
        except Exception as exc:
            self.failures += 1
            self.last_error = f"{type(exc).__name__}: {exc}"
            states = [DeviceState(device=self.device_id, t_ns=self.wall_ns(), connected=False)]
        if states and not states[-1].connected:
            self.close()
            self._next_try = self.clock() + self.retry_s
        return states

    def close(self) -> None:
        stream, self._stream = self._stream, None
        if stream is not None:
            with contextlib.suppress(Exception):  # closing a device that is already gone may fail too; the read error is the news
                stream.close()


def all_backends() -> Sequence[DeviceBackend]:
    """Every built-in joystick-class backend, in order of preference."""
    from teleassist.plugins.devices.linux import EvdevBackend, LinuxJoystickBackend
    from teleassist.plugins.devices.sdl import SdlBackend

    return (LinuxJoystickBackend(), EvdevBackend(), SdlBackend())
