"""`teleassist import`: convert an earlier study's logs into the lake, under the same streams as live sessions."""

from __future__ import annotations

import argparse
from pathlib import Path

from teleassist.cli import Command

FORMATS = ("argallab-2020",)

DESCRIPTION = """\
argallab-2020: SRC is laid out like the 2020 study's fixture pack: SRC/trials/<subject>/<subject>_<condition>_assistance_<block>_<trial>.csv[.gz]
and, where present, SRC/models/<subject>.json, SRC/calibration/<subject>/ and SRC/trial_configs/<idx>.json. Each subject
becomes the session argallab2020-<subject> with measured actions (blow ids), raw pressures, inference results, decisions,
commands, robot states, trial events (participant, condition, block, trial, configuration), calibration prompts and
responses, the model announcement and session events. Missing parts are reported and skipped. The wall clock is
synthesised from 2020-03-01T00:00:00Z (see teleassist.studies.argallab2020.importer), so an import is deterministic:
a session already in the lake is refused unless --replace or --skip-existing is given."""


def _add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("format", choices=FORMATS, help="source format")
    parser.add_argument("src", type=Path, metavar="SRC", help="the study folder")
    parser.add_argument("--lake", type=Path, required=True, metavar="DIR", help="lake folder to write into (required; created if missing)")
    parser.add_argument(
        "--participant", action="append", metavar="ID", help="import only this subject (repeatable; default: every subject found)"
    )
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--replace", action="store_true", help="re-import sessions already in the lake, atomically replacing their files (default: refuse)"
    )
    group.add_argument("--skip-existing", action="store_true", help="leave sessions already in the lake as they are (default: refuse)")
    parser.add_argument("--jobs", type=int, default=None, metavar="N", help="worker processes, one subject each (default: one per core)")


def _run(args: argparse.Namespace) -> int:
    from teleassist.errors import UsageError
    from teleassist.studies.argallab2020.importer import import_argallab2020

    if args.jobs is not None and args.jobs < 1:
        raise UsageError("--jobs must be >= 1")
    report = import_argallab2020(
        args.src,
        args.lake,
        participants=args.participant,
        replace_existing=args.replace,
        skip_existing=args.skip_existing,
        processes=args.jobs,
    )
    for missing in report.missing:
        print(f"missing: {missing}")
    for s in report.subjects:
        if s.status == "skipped":
            print(f"{s.session}: already in the lake, skipped")
            continue
        rows = ", ".join(f"{stream} {n}" for stream, n in sorted(s.rows.items()))
        print(f"{s.session}: {s.status}, {s.trials} trials; {rows}")
        if s.decisions_matched is not None:
            print(f"  decisions recomputed from the model: matched {s.decisions_matched} of {s.decisions}")
        if s.unpaired_samples or s.unpaired_commands:
            print(
                f"  linking: {s.unpaired_samples} measured labels without a recorded output, {s.unpaired_commands} outputs without a measured label"
            )
        for note in s.notes:
            print(f"  note: {note}")
    print(f"lake {report.lake}: {len(report.imported)} session(s) written")
    return 0


COMMAND = Command(help="import an earlier study's logs into the lake", description=DESCRIPTION, add_arguments=_add, run=_run)
