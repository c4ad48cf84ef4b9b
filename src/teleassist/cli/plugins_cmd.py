"""`teleassist plugins`: list installed plugins, scaffold a new interface, run the contract kit, replay raw recordings."""

from __future__ import annotations

import argparse
import json
import sys
import tomllib
from pathlib import Path
from typing import Any

from teleassist.cli import Command
from teleassist.errors import ConfigError, UsageError


def _add(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)
    ls = sub.add_parser("list", help="every installed interface and assistance plugin with its package, version and load status")
    ls.add_argument("--kind", choices=("interface", "assistance"), default=None, help="only this kind (default: all kinds)")
    ls.add_argument("--json", action="store_true", help="one JSON object per plugin instead of a table (default: table)")
    new = sub.add_parser("new", help="scaffold a separate installable package for a new interface")
    new.add_argument("name", metavar="NAME", help="interface name: a-z, 0-9 and _, starting with a letter")
    new.add_argument(
        "--dir", type=Path, default=Path("."), metavar="DIR", help="parent folder of the new package (default: the current folder)"
    )
    new.add_argument("--force", action="store_true", help="overwrite a non-empty package folder (default: refuse)")
    check = sub.add_parser("check", help="run the interface contract kit (rules C1-C12) against an installed interface")
    check.add_argument("name", metavar="NAME", help="installed interface name")
    play = sub.add_parser("play", help="feed a recorded raw stream through an interface's discretiser")
    play.add_argument("name", metavar="NAME", help="installed interface name, e.g. sip_and_puff")
    play.add_argument(
        "--source",
        required=True,
        metavar="SOURCE",
        help="argallab-2020[:SUBJECT]: the 2020 study's raw calibration recordings (default subject: all)",
    )
    play.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="interface configuration, TOML or JSON (default: the plugin's defaults, the study's thresholds)",
    )
    play.add_argument(
        "--agreement",
        action="store_true",
        help="compare with the labels the study logged instead of printing measured actions (default: print JSON lines)",
    )
    play.add_argument("--limit", type=int, default=0, metavar="N", help="print at most N measured actions (default: 0 = all)")


def _read_config(path: Path | None) -> dict[str, Any] | None:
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
    from teleassist.plugins._scaffold import scaffold

    files = scaffold(args.name, args.dir, force=args.force)
    for f in files:
        print(f)
    root = files[0].parent
    print(f"next: pip install -e '{root}[test]' && teleassist plugins check {args.name} && pytest {root}", file=sys.stderr)
    return 0


def _check(args: argparse.Namespace) -> int:
    from teleassist.plugins.testing import check_interface

    results = check_interface(args.name)
    for r in results:
        print(f"{'PASS' if r.ok else 'FAIL'}  {r.rule:4} {r.title}" + (f": {r.detail}" if r.detail else ""))
    failed = sum(not r.ok for r in results)
    print(f"{args.name}: {len(results) - failed} of {len(results)} rules passed")
    return 1 if failed else 0


def _sources(spec: str) -> tuple[Path, list[str]]:
    from teleassist.studies.argallab2020 import fixture_pack
    from teleassist.studies.argallab2020.raw import subjects

    kind, _, subject = spec.partition(":")
    if kind != "argallab-2020":
        raise UsageError(f"unknown raw source {spec!r}; known: argallab-2020[:SUBJECT] (the lake source is not written yet)")
    pack = fixture_pack()
    if pack is None:
        raise UsageError("the argallab-2020 fixture pack was not found: set TELEASSIST_ARGALLAB_2020 to its folder")
    found = subjects(pack)
    if subject and subject not in found:
        raise UsageError(f"no raw calibration recording for subject {subject!r}; the pack has {', '.join(found) or 'none'}")
    return pack, [subject] if subject else found


def _play(args: argparse.Namespace) -> int:
    import msgspec

    from teleassist.plugins import Argallab2020Calibration, load_interface, play

    pack, subjects = _sources(args.source)
    config = _read_config(args.config)
    if args.agreement:
        from teleassist.studies.argallab2020.agreement import subject_agreement

        total = {"after": [0, 0], "before": [0, 0]}
        print("subject  stream  logged  paired  agreed  percent  slips")
        for sid in subjects:
            r = subject_agreement(pack, sid, config=config, interface=args.name)
            for s in (r.after, r.before):
                total[s.stream][0] += s.agreed
                total[s.stream][1] += s.logged
                print(f"{sid:7}  {s.stream:6}  {s.logged:6}  {s.paired:6}  {s.agreed:6}  {s.percent:7.3f}  {s.slips:5}")
                for m in s.mismatches[:10]:
                    print(f"    t={m.t_s:.4f}s logged {m.logged!r} ours {m.ours!r}" + (" (pairing slip)" if m.slip else ""))
            print(f"    {r.raw} raw samples; {r.on_boundary} on a band edge; the two logged streams differ by {r.recording_gaps} rows")
        (aa, al), (ba, bl) = total["after"], total["before"]
        print(
            f"agreement: after {aa} of {al} labels ({100 * aa / max(al, 1):.3f}%), before {ba} of {bl} labels ({100 * ba / max(bl, 1):.3f}%)"
        )
        return 0
    plugin = load_interface(args.name)
    encoder = msgspec.json.Encoder()
    printed = 0
    for sid in subjects:
        disc = plugin.discretiser(config=plugin.config(config))
        for played in play(Argallab2020Calibration(pack, sid, instance=args.name).samples(), disc):
            for action in played.actions:
                sys.stdout.write(encoder.encode(action).decode() + "\n")
                printed += 1
                if args.limit and printed >= args.limit:
                    return 0
    return 0


def _run(args: argparse.Namespace) -> int:
    return {"list": _list, "new": _new, "check": _check, "play": _play}[args.action](args)


COMMAND = Command(help="list, scaffold, check and replay interface and assistance plugins", add_arguments=_add, run=_run)
