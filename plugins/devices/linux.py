"""Linux input devices without extra dependencies: the joystick API (``/dev/input/js*``) and evdev (``/dev/input/event*``).

Both are read with ``os.read`` on a non-blocking descriptor and decoded with
``struct``; the decoders are pure (:class:`JsDecoder`, :class:`EvdevDecoder`)
so they are tested from bytes. Listing reads only directory entries and
sysfs names, never opens a device, and takes its roots as arguments so it
runs on a temporary folder in tests.
"""

from __future__ import annotations

import errno
import fcntl
import os
import select
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

from teleassist.plugins.devices import DeviceError, DeviceInfo, DeviceState

DEV_INPUT = Path("/dev/input")
SYS_INPUT = Path("/sys/class/input")

# struct js_event { __u32 time; __s16 value; __u8 type; __u8 number; }  (linux/joystick.h)
JS_EVENT = struct.Struct("<IhBB")
JS_EVENT_BUTTON, JS_EVENT_AXIS, JS_EVENT_INIT = 0x01, 0x02, 0x80
_AXIS_MAX = 32767.0

# struct input_event { struct timeval time; __u16 type; __u16 code; __s32 value; }  (linux/input.h, native layout)
INPUT_EVENT = struct.Struct("@llHHi")
EV_SYN, EV_KEY, EV_ABS = 0x00, 0x01, 0x03
SYN_REPORT, SYN_DROPPED = 0, 3
BTN_MISC, KEY_MAX, ABS_CNT = 0x100, 0x2FF, 0x40


def _node_sort_key(path: Path) -> tuple[str, int]:
    digits = "".join(c for c in path.name if c.isdigit())
    return path.name.rstrip("0123456789"), int(digits or 0)


def list_nodes(prefix: str, *, backend: str, dev: Path = DEV_INPUT, sys: Path = SYS_INPUT) -> list[DeviceInfo]:
    """Devices ``dev/<prefix>N``, named by their ``by-id`` (else ``by-path``) link, with the sysfs name."""
    if not dev.is_dir():
        return []
    links: dict[str, str] = {}
    for folder in ("by-path", "by-id"):  # by-id wins: it survives moving the plug to another port
        d = dev / folder
        if d.is_dir():
            for link in sorted(d.iterdir()):
                try:
                    links[os.path.realpath(link)] = link.name
                except OSError:
                    continue
    out = []
    for node in sorted(dev.glob(f"{prefix}[0-9]*"), key=_node_sort_key):
        name_file = sys / node.name / "device" / "name"
        try:
            name = name_file.read_text().strip()
        except OSError:
            name = ""
        pid = links.get(os.path.realpath(node))
        out.append(DeviceInfo(id=pid or node.name, path=str(node), name=name, backend=backend, persistent=pid is not None))
    return out


@dataclass
class JsDecoder:
    """Decodes js_event bytes into readings; events with the same millisecond stamp are one reading."""

    device: str
    axes: list[float] = field(default_factory=list)
    buttons: list[int] = field(default_factory=list)
    _pending: bytes = b""

    def feed(self, data: bytes, *, t_ns: int) -> list[DeviceState]:
        """Apply whole events from ``data`` (a partial trailing event is kept for the next call)."""
        if self._pending:
            data = self._pending + data
        whole = len(data) - len(data) % JS_EVENT.size
        self._pending = data[whole:]
        out: list[DeviceState] = []
        axes, buttons = self.axes, self.buttons
        last_ms: int | None = None
        for ms, value, kind, number in JS_EVENT.iter_unpack(data if whole == len(data) else data[:whole]):
            kind &= ~JS_EVENT_INIT
            if kind != JS_EVENT_AXIS and kind != JS_EVENT_BUTTON:
                continue
            if last_ms is not None and ms != last_ms:
                out.append(self.snapshot(t_ns))
            last_ms = ms
            if kind == JS_EVENT_AXIS:
                if number >= len(axes):
                    _grow(axes, number, 0.0)
                axes[number] = max(-1.0, min(1.0, value / _AXIS_MAX))
            else:
                if number >= len(buttons):
                    _grow(buttons, number, 0)
                buttons[number] = 1 if value else 0
        if last_ms is not None:
            out.append(self.snapshot(t_ns))
        return out

    def snapshot(self, t_ns: int) -> DeviceState:
        return DeviceState(device=self.device, t_ns=t_ns, axes=tuple(self.axes), buttons=tuple(self.buttons))


def _grow(values: list, index: int, fill: object) -> None:
    """Extend ``values`` with ``fill`` up to ``index`` (a device reports its axes and buttons as they first move)."""
    values.extend([fill] * (index + 1 - len(values)))


@dataclass
class EvdevDecoder:
    """Decodes input_event bytes; a SYN_REPORT closes one reading.

    ``abs_ranges[code] = (minimum, maximum)`` maps each absolute axis to
    [-1, 1] (axes are ordered by code); ``keys`` are the button codes in
    index order.
    """

    device: str
    abs_ranges: dict[int, tuple[int, int]]
    keys: list[int]
    initial: dict[int, int] = field(default_factory=dict)
    """Axis values when the device was opened (from EVIOCGABS); an axis not given reads as centred until reported."""
    axes: list[float] = field(init=False)
    buttons: list[int] = field(init=False)
    _pending: bytes = b""
    _dropped: bool = False

    def __post_init__(self) -> None:
        self._axis_index = {code: i for i, code in enumerate(sorted(self.abs_ranges))}
        self._key_index = {code: i for i, code in enumerate(self.keys)}
        self.axes = [0.0] * len(self._axis_index)
        self.buttons = [0] * len(self._key_index)
        for code, value in self.initial.items():
            if code in self._axis_index:
                self.axes[self._axis_index[code]] = self._normalise(code, value)

    def _normalise(self, code: int, value: int) -> float:
        lo, hi = self.abs_ranges[code]
        return max(-1.0, min(1.0, 2.0 * (value - lo) / ((hi - lo) or 1) - 1.0))

    def feed(self, data: bytes, *, t_ns: int) -> list[DeviceState]:
        data = self._pending + data
        whole = len(data) - len(data) % INPUT_EVENT.size
        self._pending = data[whole:]
        out = []
        for _sec, _usec, kind, code, value in INPUT_EVENT.iter_unpack(data[:whole]):
            if kind == EV_SYN:
                if code == SYN_DROPPED:
                    self._dropped = True  # the kernel's buffer overflowed: skip to the next report, as libevdev does
                elif code == SYN_REPORT:
                    if not self._dropped:
                        out.append(DeviceState(device=self.device, t_ns=t_ns, axes=tuple(self.axes), buttons=tuple(self.buttons)))
                    self._dropped = False
            elif self._dropped:
                continue
            elif kind == EV_ABS and code in self._axis_index:
                self.axes[self._axis_index[code]] = self._normalise(code, value)
            elif kind == EV_KEY and code in self._key_index:
                self.buttons[self._key_index[code]] = 1 if value else 0
        return out


def _ioc_read(kind: str, nr: int, size: int) -> int:
    return (2 << 30) | (size << 16) | (ord(kind) << 8) | nr


def evdev_capabilities(fd: int) -> tuple[dict[int, tuple[int, int]], list[int], dict[int, int]]:
    """Absolute axes with their ranges and current values, and joystick/gamepad button codes, from the kernel (EVIOCGBIT, EVIOCGABS)."""

    def bits(ev: int, count: int) -> list[int]:
        buf = bytearray((count + 7) // 8)
        fcntl.ioctl(fd, _ioc_read("E", 0x20 + ev, len(buf)), buf)
        return [i for i in range(count) if buf[i // 8] >> (i % 8) & 1]

    ranges, values = {}, {}
    for code in bits(EV_ABS, ABS_CNT):
        info = bytearray(24)  # struct input_absinfo: value, minimum, maximum, fuzz, flat, resolution
        fcntl.ioctl(fd, _ioc_read("E", 0x40 + code, len(info)), info)
        value, lo, hi, *_ = struct.unpack("6i", info)
        ranges[code], values[code] = (lo, hi), value
    keys = [c for c in bits(EV_KEY, KEY_MAX + 1) if c >= BTN_MISC]
    return ranges, keys, values


class _FdStream:
    """A non-blocking device descriptor read with select; EOF or ENODEV is a disconnected reading."""

    def __init__(self, info: DeviceInfo, decoder: JsDecoder | EvdevDecoder, fd: int) -> None:
        self.info, self.decoder, self.fd = info, decoder, fd

    def read(self, *, timeout_s: float) -> list[DeviceState]:
        if self.fd < 0:
            return []
        try:
            ready, _, _ = select.select([self.fd], [], [], max(timeout_s, 0.0))
            if not ready:
                return []
            data = os.read(self.fd, 64 * 1024)
        except BlockingIOError:
            return []
        except OSError as exc:
            if exc.errno not in (errno.ENODEV, errno.EIO, errno.EBADF):
                raise
            data = b""
        now = time.time_ns()
        if not data:  # unplugged (a character device never returns 0 bytes otherwise)
            self.close()
            return [DeviceState(device=self.info.id, t_ns=now, connected=False)]
        return self.decoder.feed(data, t_ns=now)

    def close(self) -> None:
        if self.fd >= 0:
            os.close(self.fd)
            self.fd = -1


def _open_fd(info: DeviceInfo) -> int:
    try:
        return os.open(info.path, os.O_RDONLY | os.O_NONBLOCK)
    except PermissionError:
        raise DeviceError(
            f"cannot read {info.path} ({info.name or info.id}): permission denied; add yourself to the 'input' group or install a udev rule"
        ) from None


@dataclass
class _NodeBackend:
    """Devices ``<dev>/<prefix>N`` listed from the folder and sysfs."""

    dev: Path = DEV_INPUT
    sys: Path = SYS_INPUT
    name: str = ""
    prefix: ClassVar[str] = ""

    def available(self) -> bool:
        return os.name == "posix"

    def list_devices(self) -> list[DeviceInfo]:
        return list_nodes(self.prefix, backend=self.name, dev=self.dev, sys=self.sys)


@dataclass
class LinuxJoystickBackend(_NodeBackend):
    """``/dev/input/js*``: the joystick API, which the Breeze and most HID joysticks speak."""

    name: str = "linux-js"
    prefix: ClassVar[str] = "js"

    def open(self, device: DeviceInfo) -> _FdStream:
        return _FdStream(device, JsDecoder(device.id), _open_fd(device))


@dataclass
class EvdevBackend(_NodeBackend):
    """``/dev/input/event*``: evdev, for devices that offer no js node or need exact axis ranges."""

    name: str = "linux-evdev"
    prefix: ClassVar[str] = "event"

    def open(self, device: DeviceInfo) -> _FdStream:
        fd = _open_fd(device)
        try:
            ranges, keys, values = evdev_capabilities(fd)
        except OSError:  # not an evdev node (e.g. a plain file in a test folder): no capabilities known
            ranges, keys, values = {}, [], {}
        return _FdStream(device, EvdevDecoder(device.id, ranges, keys, values), fd)
