"""The adapter's threaded input sources: a device backend, a recorded-raw replay and the terminal keyboard.

Each runs in a thread of its own and hands batches of raw samples to the
adapter's loop with ``node.inject`` (under the node's lock, so the loop sees
one event at a time). The synthetic user needs no thread: it answers robot
states inside the loop.
"""

from __future__ import annotations

import dataclasses
import logging
import os
import select
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import msgspec

from teleassist.errors import ConfigError
from teleassist.pipeline.config import DeviceSourceConfig, KeyboardSourceConfig, ReplaySourceConfig
from teleassist.plugins import Argallab2020Calibration, DeviceBackend, KeyEvent, LoadedInterface, RawSample, Reconnecting, find_device

Emit = Callable[[list[RawSample]], bool]
"""Hands samples to the adapter's loop; False once the loop has ended."""
_NS = 1_000_000_000


class Source:
    """A thread that reads and emits until stopped."""

    name = "source"

    def __init__(self, log: logging.Logger) -> None:
        self.log = log
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def start(self, emit: Emit) -> None:
        self._thread = threading.Thread(target=self._guarded, args=(emit,), name=f"source:{self.name}", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)

    def _guarded(self, emit: Emit) -> None:
        try:
            self.run(emit)
        except Exception:  # a dead source must say why; the adapter's heartbeat continues, its blows end (reset)
            self.log.exception("input source %s failed", self.name)

    def run(self, emit: Emit) -> None:
        raise NotImplementedError


class DeviceSource(Source):
    """A device read through one of the interface's backends; a lost device becomes the plugin's stop sample, then it is looked for again."""

    name = "device"

    def __init__(
        self, plugin: LoadedInterface, config: msgspec.Struct, instance: str, cfg: DeviceSourceConfig, log: logging.Logger
    ) -> None:
        super().__init__(log)
        self.plugin, self.config, self.instance = plugin, config, instance
        self.backend = _backend(plugin, cfg)
        self.device = cfg.device or find_device(self.backend).id  # DeviceError lists what exists
        self.stream = Reconnecting(self.backend, self.device, retry_s=cfg.retry_s)

    def run(self, emit: Emit) -> None:
        sample = self.plugin.device_reader(instance=self.instance, config=self.config)
        while not self._stop.is_set():
            states = self.stream.read(timeout_s=0.05)
            if states and not emit([sample(s) for s in states]):
                break
        self.stream.close()


def _backend(plugin: LoadedInterface, cfg: DeviceSourceConfig) -> DeviceBackend:
    backends = list(plugin.backends())
    if not backends:
        raise ConfigError(f"interface {plugin.name!r} declares no device backend")
    chosen = [b for b in backends if b.name == cfg.backend] if cfg.backend else [b for b in backends if b.available()]
    if not chosen:
        raise ConfigError(
            f"interface {plugin.name!r} has no available backend {cfg.backend!r}; it offers {', '.join(b.name for b in backends)}"
        )
    backend = chosen[0]
    if cfg.dev_dir:
        if not dataclasses.is_dataclass(backend) or "dev" not in {f.name for f in dataclasses.fields(backend)}:
            raise ConfigError(f"device.dev_dir is set, but backend {backend.name!r} does not read a device folder")
        backend = dataclasses.replace(backend, dev=Path(cfg.dev_dir))  # type: ignore[type-var]
    return backend


class ReplaySource(Source):
    """A recorded raw stream, paced as recorded (or faster), its times shifted onto the wall clock."""

    name = "replay"

    def __init__(self, instance: str, cfg: ReplaySourceConfig, log: logging.Logger) -> None:
        super().__init__(log)
        from teleassist.studies.argallab2020 import fixture_pack

        pack = fixture_pack()
        if pack is None:
            raise ConfigError("replay source argallab-2020: the fixture pack is not present (set TELEASSIST_ARGALLAB_2020 to its folder)")
        self.recording = Argallab2020Calibration(pack, cfg.subject, instance)
        self.cfg = cfg
        self.finished = threading.Event()

    def run(self, emit: Emit) -> None:
        samples: Iterator[RawSample] = iter(self.recording.samples())
        t0_rec: int | None = None
        t0_wall = time.time_ns()
        speed = self.cfg.speed
        for sample in samples:
            if self._stop.is_set():
                return
            t0_rec = sample.origin_ns if t0_rec is None else t0_rec
            offset = sample.origin_ns - t0_rec
            if speed > 0:
                wait = (t0_wall + offset / speed - time.time_ns()) / _NS
                if wait > 0 and self._stop.wait(wait):
                    return
            if self.cfg.restamp:
                sample.origin_ns = sample.t_ns = t0_wall + offset
            if not emit([sample]):
                return
        self.log.info("replay finished", extra={"fields": {"recording": self.recording.name}})
        self.finished.set()


_SEQUENCES = {
    b"\x1b[A": "ArrowUp",
    b"\x1b[B": "ArrowDown",
    b"\x1b[C": "ArrowRight",
    b"\x1b[D": "ArrowLeft",
    b"\x1b[1;2A": "ArrowUp",
    b"\x1b[1;2B": "ArrowDown",
    b"\x1b[1;2C": "ArrowRight",
    b"\x1b[1;2D": "ArrowLeft",
    b"\x1b": "Escape",
    b" ": " ",
    b"\r": "Enter",
    b"\n": "Enter",
}
"""Terminal byte sequences → browser key names; xterm's ``1;2`` sequences are the arrows with Shift."""


def terminal_keys(data: bytes) -> list[tuple[str, bool]]:
    """The (key, shift) presses in a chunk of terminal input, longest sequence first; printable characters are their own key."""
    out: list[tuple[str, bool]] = []
    i = 0
    while i < len(data):
        for seq in sorted(_SEQUENCES, key=len, reverse=True):
            if data.startswith(seq, i):
                out.append((_SEQUENCES[seq], b";2" in seq))
                i += len(seq)
                break
        else:
            ch = chr(data[i])
            if ch.isprintable():
                out.append((ch.lower(), ch.isupper()))
            i += 1
    return out


class KeyboardSource(Source):
    """The interface's keyboard emulation on the terminal: a key is held while it repeats, released ``release_ms`` after its last repeat."""

    name = "keyboard"

    def __init__(
        self,
        plugin: LoadedInterface,
        config: msgspec.Struct,
        instance: str,
        cfg: KeyboardSourceConfig,
        log: logging.Logger,
        fd: int | None = None,
    ) -> None:
        super().__init__(log)
        self.fd = sys.stdin.fileno() if fd is None else fd
        if fd is None and not os.isatty(self.fd):
            raise ConfigError("source 'keyboard' reads the terminal: run `teleassist run adapter --set source=keyboard` in the foreground")
        self.emulation = plugin.keyboard(config=config, instance=instance)
        if self.emulation is None:
            raise ConfigError(f"interface {plugin.name!r} has no keyboard emulation")
        self.release_ns = round(cfg.release_ms * 1e6)
        self._last: dict[str, int] = {}
        log.info("keyboard: " + "; ".join(f"{k!r} {v}" for k, v in self.emulation.bindings.items()))

    def run(self, emit: Emit) -> None:
        restore = _cbreak(self.fd)
        try:
            period = 1.0 / self.emulation.rate_hz
            while not self._stop.is_set():
                ready, _, _ = select.select([self.fd], [], [], period)
                now = time.time_ns()
                out: list[RawSample] = []
                if ready:
                    for key, shift in terminal_keys(os.read(self.fd, 1024)):
                        out += self._press("Shift", now) if shift else []
                        out += self._press(key, now)
                for key in [k for k, t in self._last.items() if now - t >= self.release_ns]:
                    del self._last[key]
                    out += self.emulation.handle(KeyEvent(key=key, down=False, t_ns=now))
                out += self.emulation.tick(t_ns=now)
                if out and not emit(out):
                    break
        finally:
            restore()

    def _press(self, key: str, now: int) -> list[RawSample]:
        fresh = key not in self._last
        self._last[key] = now
        return self.emulation.handle(KeyEvent(key=key, down=True, t_ns=now)) if fresh else []


def _cbreak(fd: int) -> Callable[[], None]:
    """Unbuffered, unechoed terminal input; returns the function that restores it."""
    if not os.isatty(fd):
        return lambda: None
    import termios
    import tty

    saved = termios.tcgetattr(fd)
    tty.setcbreak(fd)
    return lambda: termios.tcsetattr(fd, termios.TCSADRAIN, saved)
