"""`teleassist demo`: the embedded default session, supervised, then a per-trial and per-condition summary.

What ``make demo`` runs: every service of the deployment as its own process
(exactly what ``teleassist up`` starts), a synthetic participant through
the schedule, and the summary of the trial markers this command observed
on the bus. It stops when the simulator ends the session, at ``--duration``
or on Ctrl-C, whichever comes first.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict
from typing import TYPE_CHECKING

from teleassist.cli import Command
from teleassist.cli.run_cmd import deployment_overrides
from teleassist.cli.up_cmd import add_supervisor_arguments
from teleassist.schemas import TrialEvent

if TYPE_CHECKING:
    from teleassist.runtime.config import DeploymentConfig


def _add(parser: argparse.ArgumentParser) -> None:
    add_supervisor_arguments(parser)
    parser.add_argument(
        "--duration",
        type=float,
        default=90.0,
        metavar="SECONDS",
        help="stop after this many seconds even if the session goes on (default 90)",
    )


def scheduled_trials(deployment: DeploymentConfig) -> int | None:
    """How many trials the deployment's simulator will run (None: no single simulator, or a repeating schedule)."""
    from teleassist.runtime.config import service_config
    from teleassist.services.inprocess import instances_of
    from teleassist.services.simulator.config import SimulatorConfig
    from teleassist.services.simulator.schedule import block_order

    simulators = instances_of(deployment, "simulator")
    if len(simulators) != 1:
        return None
    cfg = service_config(deployment, simulators[0], SimulatorConfig)
    return None if cfg.repeat else len(block_order(cfg.schedule)) * cfg.schedule.trials_per_block


def summary(events: list[TrialEvent]) -> str:
    """One line per finished trial, then one per condition in the order the conditions were first run."""
    ends = [e for e in events if e.kind == "end"]
    if not ends:
        return "no trial finished"
    rows = [("trial", "block", "condition", "result", "time s", "distance", "switches", "steps")]
    for e in ends:
        rows.append(
            (
                e.trial_id,
                str(e.block),
                e.condition,
                "success" if e.success else "failed",
                f"{e.time_s:.2f}",
                f"{e.final_distance:.2f}",
                str(e.mode_switches),
                str(e.steps),
            )
        )
    by: defaultdict[str, list[TrialEvent]] = defaultdict(list)
    for e in ends:
        by[e.condition].append(e)
    crow = [("condition", "trials", "success", "mean time s", "mean switches", "mean steps")]
    for condition, trials in by.items():
        ok = [t for t in trials if t.success]
        crow.append(
            (
                condition,
                str(len(trials)),
                f"{len(ok)}/{len(trials)}",
                f"{sum(t.time_s for t in trials) / len(trials):.2f}",
                f"{sum(t.mode_switches for t in trials) / len(trials):.1f}",
                f"{sum(t.steps for t in trials) / len(trials):.1f}",
            )
        )
    return _table(rows) + "\n\n" + _table(crow)


def _table(rows: list[tuple[str, ...]]) -> str:
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip() for r in rows)


def _run(args: argparse.Namespace) -> int:
    from teleassist.bus import Node, Received
    from teleassist.cli.up_cmd import StageWatch, child_specs, supervise, supervisor
    from teleassist.runtime.config import load_deployment
    from teleassist.runtime.preflight import check_deployment
    from teleassist.schemas import SessionEvent, Stream

    deployment = load_deployment(args.config, overrides=deployment_overrides(args))
    specs = child_specs(args, deployment)
    check_deployment(deployment, [s.instance for s in specs])
    expected = scheduled_trials(deployment)
    events: list[TrialEvent] = []
    ended = False
    started = time.monotonic()

    def on_event(ev: object) -> bool:
        """Collect the trial markers; True once the schedule is done (the markers travel on another stream: wait for all of them)."""
        nonlocal ended
        if isinstance(ev, Received):
            if isinstance(ev.msg, TrialEvent):
                events.append(ev.msg)
                if ev.msg.kind == "end":
                    sup.say(f"{ev.msg.trial_id} ({ev.msg.condition}): {'success' if ev.msg.success else 'failed'} in {ev.msg.time_s:.1f} s")
            elif isinstance(ev.msg, SessionEvent) and ev.msg.kind == "end":
                ended = True
        finished = sum(e.kind == "end" for e in events)
        return (ended and (expected is None or finished >= expected)) or time.monotonic() - started > args.duration

    with Node(service="demo", session=deployment.session, bus=deployment.bus) as node:
        node.subscribe(Stream.TRIAL)
        node.subscribe(Stream.SESSION)
        watch = StageWatch(node, specs)
        sup = supervisor(args, deployment, node)
        code = supervise(sup, node, watch, None, on_event)
        for line in watch.warnings():
            sup.say(f"warning: {line}")
        verdict = sup.verdict()
        if verdict:
            sup.say("not every service ran through:\n" + verdict)
    print()
    print(summary(events))
    lake = deployment.lake
    print(f"\nevery message of session {deployment.session} is in {lake}/ (Parquet); next:")
    print(f"  teleassist lake info --lake {lake}")
    print(f"  teleassist analyze --lake {lake} --out {lake}-report")
    finished = any(e.kind == "end" for e in events)
    return 1 if code == 0 and (watch.warnings() or not finished) else code  # a demo that ran no trial did not work


COMMAND = Command(
    help="run a short synthetic-user session on the embedded default and print a per-trial summary", add_arguments=_add, run=_run
)
