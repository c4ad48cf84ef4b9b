"""The process supervisor behind ``teleassist up``.

It starts each configured service as its own OS process
(``python -m teleassist run KIND --instance NAME ...``, so ``ps`` tells a lab
what is running), one after another, each once the previous one's
liveliness token is on the bus — consumers first, so nothing published at
start is lost. It restarts a crashed service with exponential backoff, and
on stop it terminates the services in reverse order (producers before the
logger) and kills what does not exit in time. The supervisor's own bus node
holds the peer rendezvous for the whole run, so a restarted service always
finds the others. A child that loses its supervisor gets SIGTERM from the
kernel (PR_SET_PDEATHSIG), so no process is ever left behind.

A run tells the truth about its services: each exit is reported with the last
line of the child's log (its one-line error), a child that keeps exiting soon
after it starts (``Backoff.max_restarts`` times in a row, each within
``reset_after_s`` of its start) is given up and the whole session stopped, and
:meth:`Supervisor.run` returns 1 when a child was given up, exited more than
once, or was not running when the run ended (0 otherwise: a single crash the
child recovered from is what restarts are for).
"""

from __future__ import annotations

import enum
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

from teleassist.schemas import keys

PARENT_ENV = "TELEASSIST_SUPERVISOR_PID"
"""Set in every child's environment; the child asks the kernel for SIGTERM when this parent dies."""


class State(enum.StrEnum):
    STARTING = "starting"
    RUNNING = "running"
    BACKOFF = "backoff"
    STOPPED = "stopped"
    FAILED = "failed"
    """Given up after ``Backoff.max_restarts`` exits in a row."""


@dataclass(frozen=True)
class ChildSpec:
    instance: str
    kind: str
    argv: Sequence[str]
    stages: tuple[tuple[str, str], ...] = ()
    """``(kind, instance)`` of each service the child runs, when it runs several (``teleassist colocate``); else empty."""

    @property
    def services(self) -> tuple[tuple[str, str], ...]:
        """``(kind, instance)`` of every service the child runs: each announces its own liveliness token."""
        return self.stages or ((self.kind, self.instance),)


@dataclass
class Child:
    spec: ChildSpec
    log_path: Path
    proc: subprocess.Popen[bytes] | None = None
    state: State = State.STOPPED
    restarts: int = 0
    backoff_s: float = 0.5
    restart_at: float = 0.0
    started_at: float = 0.0
    last_exit: int | None = None
    pids: list[int] = field(default_factory=list)
    exits: int = 0
    """Unexpected exits during the run (a stop is not one)."""
    streak: int = 0
    """Exits in a row, each soon after its start."""
    down_at_end: bool = False
    """It was not running when the run ended (it had exited and not come back)."""

    @property
    def healthy(self) -> bool:
        """Ran through: never given up, at most one exit it recovered from."""
        return self.state is not State.FAILED and self.exits <= 1 and not self.down_at_end


@dataclass(frozen=True)
class Backoff:
    initial_s: float = 0.5
    maximum_s: float = 10.0
    reset_after_s: float = 30.0
    """A child that ran this long before crashing restarts after ``initial_s`` again (and its streak of early exits ends)."""
    max_restarts: int = 5
    """A child that exits this many times in a row, each within ``reset_after_s`` of its start, is given up."""


class Supervisor:
    def __init__(
        self,
        specs: Sequence[ChildSpec],
        *,
        log_dir: Path,
        env: dict[str, str] | None = None,
        is_alive: Callable[[ChildSpec], bool] | None = None,
        ready_timeout_s: float = 15.0,
        stop_timeout_s: float = 3.0,
        backoff: Backoff = Backoff(),
        out: IO[str] | None = None,
    ) -> None:
        log_dir.mkdir(parents=True, exist_ok=True)
        self.children = [Child(s, log_dir / f"{s.instance}.log", backoff_s=backoff.initial_s) for s in specs]
        self._env = {**(env if env is not None else os.environ), PARENT_ENV: str(os.getpid())}
        self._is_alive = is_alive
        self._ready_timeout_s = ready_timeout_s
        self._stop_timeout_s = stop_timeout_s
        self._backoff = backoff
        self._out = out if out is not None else sys.stdout  # looked up now: a redirected stdout is honoured
        self._stop = threading.Event()
        self.failed = False
        """A child was given up (its restarts exhausted)."""

    def say(self, text: str) -> None:
        print(f"[up] {text}", file=self._out, flush=True)

    def request_stop(self) -> None:
        self._stop.set()

    # --- one child -------------------------------------------------------
    def _spawn(self, child: Child) -> None:
        with open(child.log_path, "ab") as log:  # the child keeps its own descriptor
            child.proc = subprocess.Popen(
                list(child.spec.argv), stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=self._env, start_new_session=True
            )
        child.pids.append(child.proc.pid)
        child.state = State.STARTING
        child.started_at = time.monotonic()
        self.say(f"{child.spec.instance} ({child.spec.kind}) started, pid {child.proc.pid}")

    def _wait_ready(self, child: Child) -> None:
        if self._is_alive is None:
            child.state = State.RUNNING
            return
        deadline = time.monotonic() + self._ready_timeout_s
        while not self._stop.is_set() and time.monotonic() < deadline:
            if child.proc is not None and child.proc.poll() is not None:
                return  # crashed during start: the monitor loop restarts it
            if self._is_alive(child.spec):
                child.state = State.RUNNING
                self.say(f"{child.spec.instance} is up")
                return
            time.sleep(0.02)
        if not self._stop.is_set():
            self.say(f"{child.spec.instance} did not announce itself within {self._ready_timeout_s:.0f} s; see {child.log_path}")

    def _reap(self, child: Child, now: float) -> None:
        assert child.proc is not None
        code = child.proc.poll()
        if code is None:
            if child.state is State.STARTING and self._is_alive is not None and self._is_alive(child.spec):
                child.state = State.RUNNING
                self.say(f"{child.spec.instance} is up")
            return
        child.last_exit = code
        child.proc = None
        child.exits += 1
        if now - child.started_at >= self._backoff.reset_after_s:
            child.backoff_s = self._backoff.initial_s
            child.streak = 0
        child.streak += 1
        why = f"signal {-code}" if code < 0 else f"code {code}"
        said = last_line(child.log_path)
        said = f": {said}" if said else ""
        if child.streak > self._backoff.max_restarts:
            child.state = State.FAILED
            self.say(
                f"{child.spec.instance} exited with {why} {child.streak} times in a row; giving up and stopping the session "
                f"(log: {child.log_path}){said}"
            )
            self.failed = True
            self._stop.set()
            return
        child.state = State.BACKOFF
        child.restart_at = now + child.backoff_s
        self.say(f"{child.spec.instance} exited with {why}; restarting in {child.backoff_s:.1f} s (log: {child.log_path}){said}")
        child.backoff_s = min(child.backoff_s * 2, self._backoff.maximum_s)

    # --- the whole run ---------------------------------------------------
    def run(self, duration_s: float | None = None) -> int:
        """Start everything, supervise until stop or ``duration_s`` after everything started, stop everything.

        Returns 0 when every child ran through, 1 when one was given up, exited more than once, or was down at the end.
        """
        end = None
        try:
            for child in self.children:
                if self._stop.is_set():
                    break
                self._spawn(child)
                self._wait_ready(child)
                if child.proc is not None and child.proc.poll() is not None:
                    self._reap(child, time.monotonic())  # it died while starting: reported now, restarted by the loop
            if duration_s is not None:  # the session's time, not its start-up's (tens of seconds on a busy host)
                end = time.monotonic() + duration_s
            while not self._stop.is_set() and (end is None or time.monotonic() < end):
                now = time.monotonic()
                for child in self.children:
                    if child.proc is not None:
                        self._reap(child, now)
                    elif child.state is State.BACKOFF and now >= child.restart_at:
                        child.restarts += 1
                        self._spawn(child)
                self._stop.wait(0.05)
            now = time.monotonic()
            for child in self.children:
                if child.proc is not None:
                    self._reap(child, now)  # an exit in the last moments counts too
                child.down_at_end = child.state in (State.BACKOFF, State.FAILED)
        finally:
            self.stop_all()
        return 0 if self.healthy else 1

    @property
    def healthy(self) -> bool:
        """Every child ran through (see :attr:`Child.healthy`)."""
        return all(c.healthy for c in self.children)

    def verdict(self) -> str:
        """One line per child that did not run through, or "" when all did."""
        lines = []
        for c in self.children:
            if c.healthy:
                continue
            how = "was given up" if c.state is State.FAILED else f"exited {c.exits} time{'s' * (c.exits != 1)}"
            down = ", and was not running at the end" if c.down_at_end and c.state is not State.FAILED else ""
            said = last_line(c.log_path)
            lines.append(f"{c.spec.instance} {how}{down} (log: {c.log_path})" + (f": {said}" if said else ""))
        return "\n".join(lines)

    def stop_all(self) -> None:
        """SIGTERM in reverse start order, each waited for; SIGKILL what outlives the timeout."""
        for child in reversed(self.children):
            proc = child.proc
            if proc is None:
                if child.state is not State.FAILED:
                    child.state = State.STOPPED
                continue
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
                try:
                    proc.wait(self._stop_timeout_s)
                except subprocess.TimeoutExpired:
                    self.say(f"{child.spec.instance} ignored SIGTERM for {self._stop_timeout_s:.0f} s; killing it")
                    proc.kill()
                    proc.wait()
            child.last_exit = proc.returncode
            child.proc = None
            child.state = State.STOPPED

    def summary(self) -> str:
        rows = [("instance", "service", "restarts", "last exit", "state", "pids")]
        for c in self.children:
            rows.append(
                (
                    c.spec.instance,
                    c.spec.kind,
                    str(c.restarts),
                    "-" if c.last_exit is None else str(c.last_exit),
                    "failed" if c.state is State.FAILED else ("ok" if c.healthy else "unstable"),
                    " ".join(map(str, c.pids)),
                )
            )
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        return "\n".join("  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in rows)


def last_line(path: Path, *, limit: int = 300) -> str:
    """The last non-empty line of a child's log (its one-line error, when it failed), shortened to ``limit`` characters."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(0, f.tell() - 8192))
            tail = f.read().decode("utf-8", "replace")
    except OSError:
        return ""
    lines = [line.strip() for line in tail.splitlines() if line.strip()]
    if not lines:
        return ""
    line = lines[-1]
    return line if len(line) <= limit else line[: limit - 1] + "…"


def child_argv(kind: str, instance: str, *, config: Path | None, session: str, lake: Path, extra: Sequence[str] = ()) -> list[str]:
    """The command line of one supervised service (the same one a compose container runs)."""
    return _teleassist(["run", kind, "--instance", instance], config=config, session=session, lake=lake, extra=extra)


def colocated_argv(instances: Sequence[str], *, config: Path | None, session: str, lake: Path, extra: Sequence[str] = ()) -> list[str]:
    """The command line of one supervised process running several services (:mod:`teleassist.runtime.colocated`)."""
    return _teleassist(["colocate", *instances], config=config, session=session, lake=lake, extra=extra)


def _teleassist(verb: list[str], *, config: Path | None, session: str, lake: Path, extra: Sequence[str]) -> list[str]:
    argv = [sys.executable, "-m", "teleassist", *verb, "--session", session, "--lake", str(lake)]
    if config is not None:
        argv += ["--config", str(config)]
    return argv + list(extra)


def alive_checker(node_alive: Callable[[str], list[str]], session: str) -> Callable[[ChildSpec], bool]:
    """An ``is_alive`` for :class:`Supervisor` from a bus node's liveliness query: every service of the child announced itself."""

    def is_alive(spec: ChildSpec) -> bool:
        return all(node_alive(keys.alive_key(session, kind, instance)) for kind, instance in spec.services)

    return is_alive


def die_with_parent() -> None:
    """In a supervised child: SIGTERM when the supervisor dies (Linux), or exit now if it already has."""
    parent = os.environ.get(PARENT_ENV)
    if not parent or not sys.platform.startswith("linux"):
        return
    import ctypes

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)
    if os.getppid() != int(parent):
        sys.exit(0)
