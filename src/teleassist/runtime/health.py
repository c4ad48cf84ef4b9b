"""Health of service instances: the one verdict (:func:`judge`) that ``teleassist health``, ``teleassist status`` and
the study console all give, and the check behind ``teleassist health`` and the compose healthchecks.

An instance is healthy when its liveliness token is on the bus *and* its
last heartbeat says ``running`` and is no older than :func:`late_after_s`
of its interval. The token alone is not enough: a stopped (SIGSTOP) or
wedged process keeps its token until the Zenoh lease expires (seconds),
while its heartbeats stop at once, because the runner publishes them from
the same loop that handles events. The router publishes no heartbeats; its
token is its health.

The check opens a plain Zenoh session (no token of its own), so probing
every few seconds leaves no trace in ``teleassist status``.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Sequence
from dataclasses import dataclass

import msgspec
import zenoh

from teleassist.bus.config import BusConfig
from teleassist.errors import TeleassistError
from teleassist.runtime.router import ROUTER_KIND, zenoh_reason
from teleassist.schemas import Heartbeat, Stream, decoder, keys

LATE_INTERVALS = 4
"""A heartbeat older than this many of its intervals is late: the service is stalled."""
LATE_FLOOR_S = 0.5
"""... and never before this, s: a watcher's own scheduling (a busy host, a browser's event loop) must not read as a
stall. A SIGSTOPped service is late everywhere within this."""

OK = "ok"
NO_TOKEN = "no token"
NO_HEARTBEAT = "no heartbeat"
LATE = "late"


def late_after_s(interval_s: float) -> float:
    """How old a heartbeat sent every ``interval_s`` may be before its service counts as stalled."""
    return max(LATE_FLOOR_S, LATE_INTERVALS * interval_s)


def judge(*, token: bool, state: str | None, age_s: float | None, interval_s: float, kind: str | None = None) -> str:
    """The one health verdict: ``ok``, ``no token``, ``no heartbeat``, ``late``, or the heartbeat's own state when it is
    not ``running`` (``stopping``). ``age_s`` is the last heartbeat's age as the caller can tell it (None: none seen)."""
    if not token:
        return NO_TOKEN
    if kind == ROUTER_KIND:
        return OK
    if state is None or age_s is None:
        return NO_HEARTBEAT
    if state != "running":
        return state
    return LATE if age_s > late_after_s(interval_s) else OK


@dataclass(frozen=True)
class Health:
    instance: str
    kind: str | None
    """The service kind from the liveliness token; None when there is no token."""
    heartbeat_age_s: float | None
    """Seconds since the last heartbeat was sent, when one arrived."""
    state: str | None
    interval_s: float = 0.0
    """The heartbeats' own period, as they say."""

    @property
    def verdict(self) -> str:
        return judge(token=self.kind is not None, state=self.state, age_s=self.heartbeat_age_s, interval_s=self.interval_s, kind=self.kind)

    @property
    def healthy(self) -> bool:
        return self.verdict == OK

    def describe(self) -> str:
        verdict = self.verdict
        if verdict == NO_TOKEN:
            return f"{self.instance}: unhealthy: no liveliness token on the bus"
        if self.kind == ROUTER_KIND:
            return f"{self.instance}: healthy (router)"
        if verdict == NO_HEARTBEAT:
            return f"{self.instance}: unhealthy ({self.kind}): liveliness token present but no heartbeat (stalled?)"
        word = "healthy" if verdict == OK else f"unhealthy, {verdict}"
        return f"{self.instance}: {word} ({self.kind}, {self.state}, heartbeat {self.heartbeat_age_s * 1e3:.0f} ms ago)"


def check(bus: BusConfig, session: str, instances: Sequence[str], *, timeout_s: float = 2.0) -> list[Health]:
    """The health of each instance of ``session``, waiting at most ``timeout_s`` for heartbeats."""
    for name in (session, *instances):
        keys.check_segment(name, "session id or instance")
    try:
        zs = zenoh.open(bus.zenoh())
    except zenoh.ZError as exc:
        raise TeleassistError(
            f"cannot join the bus ({bus.mode} mode, {', '.join(bus.connect or [bus.rendezvous])}): {zenoh_reason(exc)}"
        ) from None
    try:
        kinds: dict[str, str] = {}
        for reply in zs.liveliness().get(keys.alive_pattern(session), timeout=min(timeout_s, 1.0)):
            if reply.ok is not None:
                *_, kind, instance = str(reply.ok.key_expr).split("/")
                kinds[instance] = kind
        waiting = {i for i in instances if kinds.get(i) not in (None, ROUTER_KIND)}
        wanted = frozenset(waiting)
        beats: dict[str, Heartbeat] = {}
        if waiting:
            dec = decoder(Stream.HEARTBEAT)
            with zs.declare_subscriber(keys.pattern(session, Stream.HEARTBEAT), zenoh.handlers.FifoChannel(1024)) as sub:
                deadline = time.monotonic() + timeout_s
                while waiting and time.monotonic() < deadline:
                    sample = sub.try_recv()
                    if sample is None:
                        time.sleep(0.005)
                        continue
                    try:
                        beat = dec.decode(sample.payload.to_bytes())
                    except msgspec.DecodeError:
                        continue
                    if beat.instance in wanted:  # the latest beat of each: one heard early is not stale when the last arrives
                        beats[beat.instance] = beat
                        waiting.discard(beat.instance)
        now = time.time_ns()  # before the close, which a stalled peer can hold up
    finally:
        with contextlib.suppress(zenoh.ZError):  # a stalled (SIGSTOPped) peer cannot acknowledge the close: the answer stands
            zs.close()
    out = []
    for instance in instances:
        beat = beats.get(instance)
        age = None if beat is None else max(0.0, (now - beat.t_ns) * 1e-9)
        out.append(
            Health(instance, kinds.get(instance), age, None if beat is None else beat.state, 0.0 if beat is None else beat.interval_s)
        )
    return out
