"""`teleassist plugins`: list installed plugins, scaffold a new interface, run the contract kit, replay raw recordings."""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path
from typing import Any

from teleassist.cli import Command
from teleassist.errors import ConfigError
from teleassist.plugins import PLUGIN_GROUPS


def _add(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    ls = sub.add_parser("list", help="every installed interface and assistance plugin with its package, version and load status")
    ls.add_argument("--kind", choices=tuple(PLUGIN_GROUPS), default=None, help="only this kind (default: all kinds)")
    ls.add_argument("--json", action="store_true", help="one JSON object per plugin instead of a table (default: table)")
    new = sub.add_parser("new", help="scaffold a separate installable package for a new interface")
    new.add_argument("name", metavar="NAME", help="interface name: a-z, 0-9 and _, starting with a letter")
    new.add_argument(
        "--dir", type=Path, default=Path("."), metavar="DIR", help="parent folder of the new package (default: the current folder)"
    )
    new.add_argument("--force", action="store_true", help="overwrite a non-empty package folder (default: refuse)")
    new.add_argument(
        "--kind",
        choices=("interface", "robot"),
        default="interface",
        help="what the package adds: an interface or a robot (default interface)",
    )
    check = sub.add_parser("check", help="run the contract kit against an installed interface (rules C1-C14) or robot (R1-R8)")
    check.add_argument("name", metavar="NAME", help="installed interface or robot name")
    check.add_argument(
        "--kind", choices=("interface", "robot"), default=None, help="which kit (default: interface, else robot when NAME is only a robot)"
    )
    play = sub.add_parser("play", help="feed a recorded raw stream through an interface's discretiser")
    play.add_argument("name", metavar="NAME", help="installed interface name, e.g. sip_and_puff")
    play.add_argument(
        "--source",
        required=True,
        metavar="SOURCE",
        help="an installed replay source (`teleassist plugins list --kind replay`), e.g. argallab-2020",
    )
    play.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="FIELD=VALUE",
        help="one field of the replay source's configuration, e.g. subject=003 (repeatable; default: its defaults)",
    )
    play.add_argument("--lake", type=Path, default=Path("lake"), metavar="DIR", help="the lake, for sources that read one (default ./lake)")
    play.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="interface configuration, TOML or JSON (default: the plugin's defaults, the study's thresholds)",
    )
    play.add_argument("--limit", type=int, default=0, metavar="N", help="print at most N measured actions (default: 0 = all)")


def read_config(path: Path | None) -> dict[str, Any] | None:
    if path is None:
        return None
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(f"cannot read the configuration {path}: {exc.strerror}") from None
    try:
        return tomllib.loads(text) if path.suffix == ".toml" else json.loads(text)
    except (tomllib.TOMLDecodeError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path} is not valid {'TOML' if path.suffix == '.toml' else 'JSON'}: {exc}") from None


def _status(info: Any) -> tuple[str, str]:
    from teleassist.errors import PluginError
    from teleassist.plugins import load_plugin

    if not info.allowed:
        return "disabled", "not in TELEASSIST_PLUGINS"
    try:
        load_plugin(info.kind, info.name)  # loaded and validated exactly as the host will
    except PluginError as exc:
        return ("broken" if "failed to import" in str(exc) else "invalid"), str(exc)
    return "ok", ""


def _list(args: argparse.Namespace) -> int:
    from teleassist.plugins import installed

    rows = [(p, *_status(p)) for p in installed(args.kind)]
    if args.json:
        for p, status, detail in rows:
            print(
                json.dumps(
                    {
                        "kind": p.kind,
                        "name": p.name,
                        "package": p.package,
                        "version": p.version,
                        "entry_point": p.value,
                        "status": status,
                        "detail": detail,
                    }
                )
            )
        return 0
    table = [("KIND", "NAME", "PACKAGE", "VERSION", "STATUS", "ENTRY-POINT")] + [
        (p.kind, p.name, p.package, p.version, status, p.value) for p, status, _ in rows
    ]
    widths = [max(len(r[i]) for r in table) for i in range(5)]
    for i, row in enumerate(table):
        print("  ".join(c.ljust(w) for c, w in zip(row, widths)) + "  " + row[5])
        if i and rows[i - 1][2]:
            print(f"    {rows[i - 1][2]}")
    return 0


def _new(args: argparse.Namespace) -> int:
    from teleassist.plugins import scaffold, scaffold_robot

    files = (scaffold_robot if args.kind == "robot" else scaffold)(args.name, args.dir, force=args.force)
    for f in files:
        print(f)
    root = files[0].parent
    print(f"next: pip install -e '{root}[test]' && teleassist plugins check {args.name} && pytest {root}", file=sys.stderr)
    return 0


def _check(args: argparse.Namespace) -> int:
    from teleassist.plugins import installed
    from teleassist.plugins.testing import check_interface, check_robot

    kind = args.kind
    if kind is None:
        robot_only = any(p.name == args.name for p in installed("robot")) and not any(p.name == args.name for p in installed("interface"))
        kind = "robot" if robot_only else "interface"
    results = check_robot(args.name) if kind == "robot" else check_interface(args.name)
    for r in results:
        print(f"{'PASS' if r.ok else 'FAIL'}  {r.rule:4} {r.title}" + (f": {r.detail}" if r.detail else ""))
    failed = sum(not r.ok for r in results)
    print(f"{args.name}: {len(results) - failed} of {len(results)} rules passed")
    return 1 if failed else 0


def _play(args: argparse.Namespace) -> int:
    import msgspec

    from teleassist.plugins import load_interface, load_replay_source, play, validated_config
    from teleassist.runtime.config import parse_value

    source = load_replay_source(args.source)
    settings: dict[str, Any] = {}
    for setting in args.set:
        field, sep, raw = setting.partition("=")
        if not sep or not field.strip():
            raise ConfigError(f"--set expects FIELD=VALUE, got {setting!r}")
        settings[field.strip()] = parse_value(raw.strip())
    recording = source.open(
        config=validated_config(source.config_type, settings, f"replay source {args.source!r}"), instance=args.name, lake=args.lake
    )
    plugin = load_interface(args.name)
    disc = plugin.discretiser(config=plugin.config(read_config(args.config)))
    encoder = msgspec.json.Encoder()
    printed = 0
    for played in play(recording.samples(), disc):
        for action in played.actions:
            sys.stdout.write(encoder.encode(action).decode() + "\n")
            printed += 1
            if args.limit and printed >= args.limit:
                return 0
    return 0


def _run(args: argparse.Namespace) -> int:
    return {"list": _list, "new": _new, "check": _check, "play": _play}[args.action](args)


COMMAND = Command(help="list, scaffold, check and replay interface and assistance plugins", add_arguments=_add, run=_run)
