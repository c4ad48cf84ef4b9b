"""Where an adapter's raw samples come from: one :class:`Source` per kind, chosen once at setup.

- ``synthetic``: the simulated participant answers each robot state inside the loop;
- ``device``, ``replay``, ``keyboard``: a reader thread (a device backend, a replay
  source's recording paced as recorded, the terminal keyboard) hands batches of
  raw samples to the loop with ``node.inject`` (under the node's lock, so the loop
  sees one event at a time);
- ``bus``: samples another service publishes on ``raw/<name>`` (the study app's
  keyboard emulation), discretised but not republished; a silent publisher ends
  the open blow.

The adapter service calls the chosen source for every event; a source asks the
adapter (:class:`Adapter`) to publish and discretise, so the rules of what is
published where live in one place.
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
from typing import TYPE_CHECKING, Any, Protocol

import msgspec

from teleassist.bus import Injected
from teleassist.errors import ConfigError
from teleassist.plugins import (
    DeviceBackend,
    KeyEvent,
    LoadedInterface,
    RawSample,
    RawSource,
    Reconnecting,
    find_device,
    load_replay_source,
    validated_config,
)
from teleassist.schemas import FrameAck, Heartbeat, RobotState, Stream
from teleassist.services.adapter.config import AdapterConfig, DeviceSourceConfig, KeyboardSourceConfig, ReplaySourceConfig

if TYPE_CHECKING:
    from teleassist.bus import Node
    from teleassist.schemas import MeasuredAction
    from teleassist.services.adapter.synthetic import SyntheticUserSource
    from teleassist.services.interfaces import Served

Emit = Callable[[list[RawSample]], bool]
"""Hands samples to the adapter's loop; False once the loop has ended."""
_NS = 1_000_000_000


class Reader:
    """A thread that reads raw samples and emits them until stopped."""

    name = "reader"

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


class DeviceReader(Reader):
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


class ReplayReader(Reader):
    """A recorded raw stream, paced as recorded (or faster), its times shifted onto the wall clock."""

    name = "replay"

    def __init__(self, instance: str, cfg: ReplaySourceConfig, lake: Path, log: logging.Logger) -> None:
        super().__init__(log)
        source = load_replay_source(cfg.source)
        config = validated_config(source.config_type, cfg.config, f"replay source {cfg.source!r}")
        self.recording: RawSource = source.open(config=config, instance=instance, lake=lake)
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


class KeyboardReader(Reader):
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


class Adapter(Protocol):
    """What a source asks of the adapter service."""

    node: Node
    name: str
    log: logging.Logger

    def emit(self, samples: list[RawSample], *, frame: int = 0) -> int:
        """Publish raw samples and discretise them (their measured actions first); the number of measured actions."""
        ...

    def discretise(self, sample: RawSample) -> None:
        """Discretise a sample someone else published (not republished)."""
        ...

    def publish(self, actions: list[MeasuredAction]) -> int: ...

    def reset(self, now_ns: int) -> None:
        """End any open blow (a stop)."""
        ...

    def due(self, now_ns: int, *, frame: int = 0) -> int:
        """Publish what time alone releases up to ``now_ns``."""
        ...

    def listened(self) -> bool:
        """Somebody subscribes to the measured actions."""
        ...


class Source(Protocol):
    """One kind of input, for the whole life of an adapter."""

    wall_clock: bool
    """Samples carry the wall clock, so the adapter releases time-based measured actions on its own timer."""

    def on_message(self, msg: Any) -> None: ...

    def on_samples(self, samples: list[RawSample]) -> None:
        """Samples a reader thread injected."""
        ...

    def on_tick(self, now_ns: int) -> None: ...

    def stop(self) -> None: ...


class SyntheticSource:
    """The simulated participant, closed loop on the robot state: in lock-step each state is a frame it answers."""

    def __init__(self, adapter: Adapter, user: SyntheticUserSource) -> None:
        self.adapter, self.user = adapter, user
        self.sync = adapter.node.publisher(Stream.SYNC, adapter.name)
        adapter.node.subscribe(Stream.STATE)
        self.wall_clock = False
        """Follows the robot: a state with a frame is simulated time, one without is the wall clock."""
        self._answered: tuple[int, str, int] = (0, "", 0)

    def on_message(self, msg: Any) -> None:
        if not isinstance(msg, RobotState):
            return
        self.wall_clock = not msg.frame
        if not msg.frame:  # wall clock: decide now; the samples leave on the timer, at their times
            self.user.observe(msg)
            return
        if (msg.boot_ns, msg.source) == self._answered[:2] and msg.frame <= self._answered[2]:
            return  # a frame is answered once (a restarted simulator counts again: its boot differs)
        self._answered = (msg.boot_ns, msg.source, msg.frame)
        n = self.adapter.emit(self.user.respond(msg), frame=msg.frame)
        n += self.adapter.due(msg.sim_ns, frame=msg.frame)
        self.sync.publish(FrameAck(interface=self.adapter.name, frame=msg.frame, measured=n))

    def on_samples(self, samples: list[RawSample]) -> None:
        return None

    def on_tick(self, now_ns: int) -> None:
        if self.wall_clock:
            self.adapter.emit(self.user.due(now_ns))

    def stop(self) -> None:
        return None


class ThreadedSource:
    """A reader thread (device, replay, keyboard), started on the loop's first tick so nothing it injects is lost."""

    def __init__(self, adapter: Adapter, reader: Reader, *, wall_clock: bool, wait_for_listener: bool = False) -> None:
        self.adapter, self.reader, self.wall_clock = adapter, reader, wall_clock
        self._wait = wait_for_listener
        """A recording starts only once somebody listens to its measured actions (it cannot be asked again)."""
        self._started = False

    def on_message(self, msg: Any) -> None:
        return None

    def on_samples(self, samples: list[RawSample]) -> None:
        self.adapter.emit(samples)

    def on_tick(self, now_ns: int) -> None:
        if not self._started and (not self._wait or self.adapter.listened()):
            self._started = True
            node = self.adapter.node
            self.reader.start(lambda samples: node.inject(Injected(samples)))

    def stop(self) -> None:
        self.reader.stop()


class BusSource:
    """Raw samples another service publishes on ``raw/<name>``; when its heartbeats stop, the open blow ends (a stop, never a guessed motion)."""

    wall_clock = True

    def __init__(self, adapter: Adapter, publisher: str, timeout_s: float) -> None:
        self.adapter = adapter
        adapter.node.subscribe(Stream.RAW, name=adapter.name)
        adapter.node.subscribe(Stream.HEARTBEAT, name=publisher)
        self.limit_ns = round(timeout_s * 1e9)
        self._seen = 0
        self._lost = False
        self._since_reset = False
        """A sample arrived since the last reset: there may be a blow to end."""

    def on_message(self, msg: Any) -> None:
        if isinstance(msg, Heartbeat):
            self._seen = time.monotonic_ns() if msg.state != "stopping" else 0
            self._lost = False
        else:
            self.adapter.discretise(msg)
            self._since_reset = True

    def on_samples(self, samples: list[RawSample]) -> None:
        return None

    def on_tick(self, now_ns: int) -> None:
        if not self._lost and time.monotonic_ns() - self._seen > self.limit_ns:
            self._lost = True
            if self._since_reset:
                self._since_reset = False
                self.adapter.reset(now_ns)

    def stop(self) -> None:
        return None


def build_source(cfg: AdapterConfig, adapter: Adapter, interface: Served, lake: Path) -> Source:
    """The one source this adapter reads, from ``cfg.source``; declares its subscriptions on the adapter's node."""
    from teleassist.services.adapter.factory import build_synthetic_user

    if cfg.source == "synthetic":
        user, model, announcement = build_synthetic_user(cfg, interface, lake)
        adapter.node.publisher(Stream.MODEL, adapter.name).publish(announcement)
        adapter.log.info(
            "synthetic user", extra={"fields": {"model": model.ref, "eta_ui": cfg.synthetic.eta_ui, "eta_um": cfg.synthetic.eta_um}}
        )
        return SyntheticSource(adapter, user)
    if cfg.source == "bus":
        return BusSource(adapter, cfg.bus.publisher, cfg.bus.timeout_s)
    if cfg.source == "device":
        return ThreadedSource(
            adapter, DeviceReader(interface.plugin, interface.config, adapter.name, cfg.device, adapter.log), wall_clock=True
        )
    if cfg.source == "replay":
        as_recorded = cfg.replay.speed == 1.0 and cfg.replay.restamp  # otherwise the samples carry their own clock
        reader = ReplayReader(adapter.name, cfg.replay, lake, adapter.log)
        return ThreadedSource(adapter, reader, wall_clock=as_recorded, wait_for_listener=True)
    reader = KeyboardReader(interface.plugin, interface.config, adapter.name, cfg.keyboard, adapter.log)
    return ThreadedSource(adapter, reader, wall_clock=True)
