"""`teleassist doctor`: what a deployment exposes beyond this machine; exit 1 when something is exposed without protection."""

from __future__ import annotations

import argparse
from pathlib import Path

from teleassist.cli import Command

_ORDER = {"exposed": 0, "warning": 1, "ok": 2}


def _add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="deployment TOML, read with the environment as the services read it (default: the embedded configuration)",
    )
    parser.add_argument(
        "--router",
        action="append",
        default=[],
        type=Path,
        metavar="FILE",
        help="also check a router configuration (zenohd JSON5), e.g. deploy/zenoh/onboard-router.json5 (repeatable)",
    )
    parser.add_argument(
        "--lake", type=Path, metavar="DIR", help="also check that the participant ids in this lake are pseudonyms (default: no lake check)"
    )
    parser.add_argument("--quiet", action="store_true", help="print only what is exposed or weak, not the loopback-only surfaces")


def _run(args: argparse.Namespace) -> int:
    from teleassist import posture
    from teleassist.runtime.router import router_config

    findings = posture.check_deployment(args.config)
    for path in args.router:
        findings += posture.check_router(router_config(path), where=f"router {path.name}")
    if args.lake is not None:
        findings += posture.check_lake(args.lake)
    shown = [f for f in sorted(findings, key=lambda f: _ORDER[f.level]) if not (args.quiet and f.level == "ok")]
    width = max((len(f.where) for f in shown), default=0)
    for f in shown:
        print(f"{f.level.upper() if f.level == 'exposed' else f.level:8} {f.where:{width}}  {f.what}")
        if f.fix and f.level != "ok":
            print(f"{'':8} {'':{width}}  fix: {f.fix}")
    counts = {level: sum(1 for f in findings if f.level == level) for level in _ORDER}
    print(f"{counts['exposed']} exposed, {counts['warning']} warnings, {counts['ok']} loopback-only or protected")
    return 1 if posture.exposed(findings) else 0


COMMAND = Command(
    help="check a configuration's security posture: bus endpoints, /metrics, the web app, routers, pseudonyms; exit 1 if something is exposed",
    add_arguments=_add,
    run=_run,
)
