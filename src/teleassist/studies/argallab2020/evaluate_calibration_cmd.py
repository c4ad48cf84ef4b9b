"""`teleassist evaluate calibration`: how short a calibration reproduces the full calibration's decisions, leave one participant out."""

from __future__ import annotations

import argparse
from pathlib import Path

from teleassist.cli import Command

DESCRIPTION = """\
For each participant: p(φm|φi) fitted from k phase 2 prompts per command (the first k of the recording; with
--repeats N, N-1 more random draws of k; a participant without a recording has k blows per command drawn from
their full model), with no prior and with the population prior of the OTHER participants' full models; p(φi|a)
is their full model's. Every measured action of their logged filter and corrective trials is decided under that
model and under the full one; the agreement is the fraction of identical decisions (outcome and output).
Writes OUT/calibration.csv and OUT/calibration.png and prints the smallest k reaching 99% mean agreement."""


def _blows(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"--blows must be a comma-separated list of integers, e.g. 1,2,3 (got {text!r})") from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"--blows needs prompts per command >= 1 (got {text!r})")
    return tuple(sorted(set(values)))


def _add(parser: argparse.ArgumentParser) -> None:
    from teleassist.studies.argallab2020.calibration_eval import DEFAULT_BLOWS

    parser.add_argument("--calibration", type=Path, metavar="DIR", help="calibration recordings, DIR/<sid>/p_um_given_ui/ (default: none)")
    parser.add_argument("--trials", type=Path, required=True, metavar="DIR", help="trial logs, DIR/<sid>/*.csv[.gz] (required)")
    parser.add_argument(
        "--models", type=Path, metavar="DIR", help="full-calibration models, DIR/<sid>.json (default: fitted from --calibration)"
    )
    parser.add_argument(
        "--blows",
        type=_blows,
        default=DEFAULT_BLOWS,
        metavar="LIST",
        help=f"calibration lengths, prompts per command, comma-separated (default {','.join(map(str, DEFAULT_BLOWS))})",
    )
    parser.add_argument("--repeats", type=int, default=1, metavar="N", help="draws per length; 1 = the first k prompts only (default 1)")
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed of the draws, an integer >= 0 (default 0)")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder, created if missing (required)")


def _run(args: argparse.Namespace) -> int:
    from teleassist.errors import UsageError
    from teleassist.studies.argallab2020.calibration_eval import (
        evaluate_calibration,
        goal_holds,
        load_participants,
        plot,
        sensitivity,
        summary_lines,
        write_csv,
    )

    if args.repeats < 1 or args.seed < 0:
        raise UsageError("--repeats must be >= 1 and --seed >= 0")
    if args.calibration is None and args.models is None:
        raise UsageError("give --calibration, --models or both")
    participants = load_participants(args.calibration, args.trials, args.models)
    rows = evaluate_calibration(participants, blows=args.blows, repeats=args.repeats, seed=args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    write_csv(rows, args.out / "calibration.csv")
    plot(rows, args.out / "calibration.png")
    for p in participants:
        source = "recording" if p.distortion is not None else "blows drawn from the full model"
        print(f"{p.sid}: full model {p.model_ref}; {source}; {len(p.events)} events in {len(p.events.trials)} assisted trials")
    print("\n".join(summary_lines(rows)))
    for p in participants:
        check = sensitivity(p, participants)
        print(
            f"{p.sid}: with no calibration at all, "
            + ", ".join(f"{name} {100 * v:.2f}%" for name, v in check.items())
            + " of the decisions agree"
        )
    print("goal (99% mean agreement at <= 3 prompts per command with the prior): " + ("holds" if goal_holds(rows) else "does NOT hold"))
    print(f"wrote {args.out / 'calibration.csv'}, {args.out / 'calibration.png'}")
    return 0


COMMAND = Command(
    help="leave-one-out agreement of short calibrations with the full one, with and without a population prior",
    description=DESCRIPTION,
    add_arguments=_add,
    run=_run,
)
