"""Liveliness-based health of service instances: what ``teleassist health`` and the compose healthchecks ask.

An instance is healthy when its liveliness token is on the bus *and* one of
its heartbeats arrives within the timeout with state ``running``. The token
alone is not enough: a stopped (SIGSTOP) or wedged process keeps its token
until the Zenoh lease expires (seconds), while its heartbeats stop at once,
because the runner publishes them from the same loop that handles events.
The router publishes no heartbeats; its token is its health.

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


@dataclass(frozen=True)
class Health:
    instance: str
    kind: str | None
    """The service kind from the liveliness token; None when there is no token."""
    heartbeat_age_s: float | None
    """Seconds since the last heartbeat was sent, when one arrived."""
    state: str | None

    @property
    def healthy(self) -> bool:
        if self.kind is None:
            return False
        return self.kind == ROUTER_KIND or self.state == "running"

    def describe(self) -> str:
        if self.kind is None:
            return f"{self.instance}: unhealthy: no liveliness token on the bus"
        if self.kind == ROUTER_KIND:
            return f"{self.instance}: healthy (router)"
        if self.heartbeat_age_s is None:
            return f"{self.instance}: unhealthy ({self.kind}): liveliness token present but no heartbeat (stalled?)"
        verdict = "healthy" if self.healthy else "unhealthy"
        return f"{self.instance}: {verdict} ({self.kind}, {self.state}, heartbeat {self.heartbeat_age_s * 1e3:.0f} ms ago)"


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
                    if beat.instance in waiting:
                        beats[beat.instance] = beat
                        waiting.discard(beat.instance)
    finally:
        with contextlib.suppress(zenoh.ZError):  # a stalled (SIGSTOPped) peer cannot acknowledge the close: the answer stands
            zs.close()
    now = time.time_ns()
    out = []
    for instance in instances:
        beat = beats.get(instance)
        age = None if beat is None else max(0.0, (now - beat.t_ns) * 1e-9)
        out.append(Health(instance, kinds.get(instance), age, None if beat is None else beat.state))
    return out
