"""A live synthetic-user session under `teleassist up`, and a recorder of everything on its bus (fault, fuzz and load runs).

The session runs on the wall clock (the simulator's watchdog armed), the
logger first, every service its own supervised process. The recorder is a
plain Zenoh session that keeps the header of every message and every robot
state, so a test can tell when the robot stopped and which messages the
lake must hold.
"""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import threading
import time
import urllib.request
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec
import zenoh
from ports import free_port

from teleassist.bus import BusConfig, wait_until
from teleassist.schemas import Heartbeat, RobotState, decoder, keys

INSTANCES = ("logger", "inference", "policy", "simulator", "adapter")
COMMAND_PATH = ("adapter", "inference", "policy")
"""The upstream services the simulator's watchdog watches: without any one of them the robot must stop."""


def session_toml(*, adapter: str = "synthetic", extra: str = "") -> str:
    """The deployment of a live wall-clock session (the logger first: consumers start first), the watchdog at its default."""
    return f"""
[services.logger]
rotate_s = 1.0
[services.inference]
participant = "synthetic"
[services.policy]
policy = "none"
[services.simulator]
clock = "wall"
participant = "synthetic"
watch = ["adapter", "inference", "policy"]
repeat = true
inter_trial_s = 0.2
[services.simulator.schedule]
conditions = ["none", "filter", "corrective"]
trials_per_block = 50
[services.adapter]
interface = "sip_and_puff"
source = "{adapter}"
[services.adapter.synthetic]
participant = "synthetic"
seed = 11
{extra}
"""


@dataclass
class Header:
    key_expr: str
    source: str
    boot_ns: int
    seq: int
    t_ns: int
    recv_ns: int


def session_of(key_expr: str) -> str:
    return key_expr.split("/")[1]


class Recorder:
    """Every message of the session: headers, robot states and heartbeats, with receive times."""

    def __init__(self, bus: BusConfig, session: str) -> None:
        self._zs = zenoh.open(bus.zenoh())
        self._any = msgspec.msgpack.Decoder(dict[str, Any])
        self._state = decoder(keys.Stream.STATE)
        self._beat = decoder(keys.Stream.HEARTBEAT)
        self.headers: list[Header] = []
        self.states: list[RobotState] = []
        self.beats: list[tuple[int, Heartbeat]] = []
        self._lock = threading.Lock()
        self._sub = self._zs.declare_subscriber(keys.pattern(session), zenoh.handlers.FifoChannel(1 << 16))
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        for sample in self._sub.handler:
            now = time.time_ns()
            key, payload = str(sample.key_expr), sample.payload.to_bytes()
            try:  # what the services would reject is not recorded (the fuzzer sends plenty)
                h = self._any.decode(payload)
                header = Header(key, str(h.get("source", "")), int(h.get("boot_ns", 0)), int(h.get("seq", -1)), int(h.get("t_ns", 0)), now)
                state = self._state.decode(payload) if "/state" in key else None
                beat = self._beat.decode(payload) if "/heartbeat/" in key else None
            except (msgspec.DecodeError, TypeError, ValueError, OverflowError):
                continue
            with self._lock:
                self.headers.append(header)
                if state is not None and state.session == session_of(key):
                    self.states.append(state)
                if beat is not None:
                    self.beats.append((now, beat))

    def moving_since(self, t_ns: int) -> bool:
        with self._lock:
            return any(s.moving for s in self.states if s.t_ns >= t_ns)

    def first_stop_after(self, t_ns: int) -> RobotState | None:
        with self._lock:
            return next((s for s in self.states if s.t_ns >= t_ns and not s.moving), None)

    def last_state(self) -> RobotState | None:
        with self._lock:
            return self.states[-1] if self.states else None

    def beat_after(self, instance: str, t_ns: int) -> int | None:
        with self._lock:
            return next((recv for recv, b in self.beats if b.instance == instance and recv >= t_ns), None)

    def close(self) -> None:
        self._sub.undeclare()
        self._thread.join(2.0)
        self._zs.close()


@dataclass
class LiveSession:
    """`teleassist up` on a private loopback bus, its output followed line by line."""

    tmp: Path
    toml: str
    session: str = "live"
    duration_s: float = 600.0
    instances: tuple[str, ...] = INSTANCES
    """The services ``teleassist up`` runs (``--only``); a test runs the others itself."""
    profile: str = "local"
    """``up --profile``: ``colocated`` runs the control stages as one process, ``control``."""
    lines: list[str] = field(default_factory=list)
    proc: subprocess.Popen[str] | None = None

    def __post_init__(self) -> None:
        self.bus = BusConfig(rendezvous=f"tcp/127.0.0.1:{free_port()}")
        self.lake = self.tmp / "lake"
        self.log_dir = self.tmp / "logs"
        self.config = self.tmp / "session.toml"
        self.config.write_text(f'session = "{self.session}"\n{self.toml}')

    def start(self) -> LiveSession:
        env = {k: v for k, v in os.environ.items() if not k.startswith("TELEASSIST_")}
        argv = [sys.executable, "-m", "teleassist", "up", "--config", str(self.config), "--rendezvous", self.bus.rendezvous]
        argv += ["--lake", str(self.lake), "--log-dir", str(self.log_dir), "--duration", str(self.duration_s)]
        if self.instances != INSTANCES:
            argv += [arg for i in self.instances for arg in ("--only", i)]
        if self.profile != "local":
            argv += ["--profile", self.profile]
        self.proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=self.tmp)
        threading.Thread(target=self._follow, daemon=True).start()
        if not wait_until(lambda: all(self.said(f"{i} is up") for i in self.children) or self.proc.poll() is not None, 120.0, 0.1):
            raise AssertionError("the session did not come up:\n" + self.output())
        if self.proc.poll() is not None:
            raise AssertionError("teleassist up exited:\n" + self.output())
        return self

    @property
    def children(self) -> list[str]:
        """The supervisor's children: the instances, or in the co-located profile the control stages as one, ``control``."""
        if self.profile != "colocated":
            return list(self.instances)
        return [i for i in self.instances if i not in (*COMMAND_PATH, "simulator")] + ["control"]

    def log(self, instance: str) -> Path:
        """The log file an instance writes to (in the co-located profile the control stages share ``control.log``)."""
        child = instance if instance in self.children else "control"
        return self.log_dir / f"{child}.log"

    def _follow(self) -> None:
        assert self.proc is not None and self.proc.stdout is not None
        for line in self.proc.stdout:
            self.lines.append(line)

    def output(self) -> str:
        return "".join(self.lines)

    def said(self, text: str) -> bool:
        return any(text in line for line in list(self.lines))

    def starts(self, instance: str) -> list[int]:
        """Pids of every start of ``instance``, in order."""
        return [int(p) for p in re.findall(rf"\[up\] {re.escape(instance)} \(\w+\) started, pid (\d+)", self.output())]

    def pid(self, instance: str) -> int:
        return self.starts(instance)[-1]

    def run_logger(self) -> subprocess.Popen[bytes]:
        """``teleassist run logger`` of this session outside the supervisor (a test stops and starts it); waits until it records."""
        env = {k: v for k, v in os.environ.items() if not k.startswith("TELEASSIST_")}
        argv = [sys.executable, "-m", "teleassist", "run", "logger", "--config", str(self.config), "--rendezvous", self.bus.rendezvous]
        log = self.log_dir / "logger-own.log"
        log.parent.mkdir(parents=True, exist_ok=True)
        before = log.read_text().count("msg=recording") if log.exists() else 0
        with log.open("ab") as out:
            proc = subprocess.Popen([*argv, "--lake", str(self.lake)], stdout=out, stderr=out, env=env, cwd=self.tmp)
        if not wait_until(lambda: log.read_text().count("msg=recording") > before or proc.poll() is not None, 60.0, 0.05):
            raise AssertionError("the logger did not start recording:\n" + log.read_text())
        assert proc.poll() is None, log.read_text()
        return proc

    def metrics(self, instance: str) -> str:
        log = (self.log_dir / f"{instance}.log").read_text()
        url = re.findall(r'msg="metrics endpoint up" url=(\S+)', log)[-1]
        return urllib.request.urlopen(url, timeout=5).read().decode()

    def stop(self) -> int:
        assert self.proc is not None
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        return self.proc.returncode


def sample_value(text: str, name: str, labels: dict[str, str] | None = None) -> float:
    """Sum of the samples of ``name`` whose labels include ``labels``, from a /metrics page."""
    total = 0.0
    for line in text.splitlines():
        if not line.startswith(name):
            continue
        m = re.match(rf"{re.escape(name)}(?:\{{(.*)\}})? (\S+)$", line)
        if not m:
            continue
        have = dict(re.findall(r'(\w+)="([^"]*)"', m.group(1) or ""))
        if all(have.get(k) == v for k, v in (labels or {}).items()):
            total += float(m.group(2))
    return total


def live(tmp: Path, toml: str, instances: tuple[str, ...] = INSTANCES) -> Iterator[tuple[LiveSession, Recorder]]:
    s = LiveSession(tmp, toml, instances=instances)
    s.start()
    rec = Recorder(s.bus, s.session)
    try:
        yield s, rec
    finally:
        rec.close()
        s.stop()
