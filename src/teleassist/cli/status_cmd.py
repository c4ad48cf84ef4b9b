"""`teleassist status`: which services of a session are alive (liveliness tokens) and how fresh their heartbeats are.

One line per service instance: the ones the deployment enables, then any
other instance found on the bus. Exit code 0 when every expected service
holds its token and beats on time, 1 otherwise.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

from teleassist.cli import Command
from teleassist.cli.run_cmd import add_deployment_arguments, deployment_overrides
from teleassist.runtime.health import LATE, NO_HEARTBEAT, NO_TOKEN, OK, judge
from teleassist.schemas import Heartbeat


@dataclass(frozen=True)
class ServiceStatus:
    instance: str
    kind: str
    expected: bool
    alive: bool
    """Its liveliness token is on the bus."""
    beat: Heartbeat | None
    age_s: float | None

    @property
    def verdict(self) -> str:
        """The health verdict (:func:`teleassist.runtime.health.judge`) in this table's words."""
        beat = self.beat
        v = judge(
            token=self.alive, state=beat and beat.state, age_s=self.age_s, interval_s=beat.interval_s if beat else 0.0, kind=self.kind
        )
        if v == NO_TOKEN:
            return "missing" if self.expected else "gone"
        if v == NO_HEARTBEAT:
            return "silent" if self.expected else "alive"  # tools (supervisor, demo) hold a token but do not beat
        return "stalled" if v == LATE else v

    @property
    def healthy(self) -> bool:
        return self.verdict == OK


def collect(expected: dict[str, str], tokens: list[str], beats: dict[str, tuple[Heartbeat, float]], now: float) -> list[ServiceStatus]:
    """Statuses from the expected instances (instance → kind), the liveliness keys and the latest heartbeat per instance (with its receive time)."""
    alive: dict[str, str] = {}
    for key in tokens:
        parts = key.split("/")
        if len(parts) == 5:
            alive[parts[4]] = parts[3]
    out = []
    for instance in [*expected, *sorted(set(alive) - set(expected))]:
        beat, seen = beats.get(instance, (None, None))
        out.append(
            ServiceStatus(
                instance,
                expected.get(instance) or alive.get(instance, "?"),
                instance in expected,
                instance in alive,
                beat,
                None if seen is None else now - seen,
            )
        )
    return out


def render(statuses: list[ServiceStatus]) -> str:
    rows = [("instance", "service", "status", "heartbeat", "pid", "uptime")]
    for s in statuses:
        age = "-" if s.age_s is None else f"{s.age_s * 1000:.0f} ms ago"
        pid = str(s.beat.pid) if s.beat else "-"
        up = f"{s.beat.uptime_s:.1f} s" if s.beat else "-"
        rows.append((s.instance, s.kind, s.verdict, age, pid, up))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in rows)


def _add(parser: argparse.ArgumentParser) -> None:
    add_deployment_arguments(parser)
    parser.add_argument("--wait", type=float, default=0.5, metavar="SECONDS", help="how long to listen for heartbeats (default 0.5)")


def _run(args: argparse.Namespace) -> int:
    from teleassist.bus import Node, Received
    from teleassist.runtime.config import load_deployment
    from teleassist.schemas import Stream

    deployment = load_deployment(args.config, overrides=deployment_overrides(args))
    expected = {name: deployment.kind_of(name) for name, table in deployment.services.items() if table.get("enabled", True)}
    beats: dict[str, tuple[Heartbeat, float]] = {}
    with Node(
        service="status", instance=f"status-{time.monotonic_ns() % 1_000_000}", session=deployment.session, bus=deployment.bus
    ) as node:
        node.subscribe(Stream.HEARTBEAT)
        until = time.monotonic() + args.wait
        for ev in node.events(tick_s=0.05):
            if isinstance(ev, Received) and isinstance(ev.msg, Heartbeat):
                beats[ev.msg.instance] = (ev.msg, time.monotonic())
            if time.monotonic() >= until:
                break
        tokens = [k for k in node.alive() if not k.endswith(f"/{node.instance}")]
    statuses = collect(expected, tokens, beats, time.monotonic())
    print(f"session {deployment.session}")
    print(render(statuses))
    return 0 if all(s.healthy for s in statuses if s.expected) else 1


COMMAND = Command(help="show which services of a session are alive and how fresh their heartbeats are", add_arguments=_add, run=_run)
