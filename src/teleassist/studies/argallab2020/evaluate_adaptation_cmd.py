"""`teleassist evaluate adaptation`: the 2020 study's assisted trials replayed through an online-adapted model."""

from __future__ import annotations

import argparse
from pathlib import Path

from teleassist.cli import Command

DESCRIPTION = """\
Each participant's filter and corrective events run in session order through an adaptive p(φm|φi) that starts
from their full model and, separately, from the population prior of the OTHER participants alone (p(φi|a) is
their full model's). Reports the agreement with the study's logged decisions (adaptive and static) and the
total-variation distance of the rows from the full calibration at the start and the end. Writes
OUT/adaptation.csv. Counterfactual: the person's later blows reacted to the study's decisions."""

GATES = ("none", "motion", "motion+channel")


def _add(parser: argparse.ArgumentParser) -> None:
    from teleassist.model.adaptation import ANNOUNCE_CHANGE, FORGETTING, MAX_STEP

    parser.add_argument("--trials", type=Path, required=True, metavar="DIR", help="trial logs, DIR/<sid>/*.csv[.gz] (required)")
    parser.add_argument("--models", type=Path, required=True, metavar="DIR", help="full-calibration models, DIR/<sid>.json (required)")
    parser.add_argument(
        "--forgetting", type=float, default=FORGETTING, metavar="λ", help=f"forgetting factor per blow, (0, 1] (default {FORGETTING})"
    )
    parser.add_argument(
        "--max-step", type=float, default=MAX_STEP, metavar="F", help=f"largest fraction of a row one blow moves (default {MAX_STEP})"
    )
    parser.add_argument(
        "--announce",
        type=float,
        default=ANNOUNCE_CHANGE,
        metavar="TV",
        help=f"row change that makes a new version (default {ANNOUNCE_CHANGE})",
    )
    parser.add_argument(
        "--gate",
        choices=GATES,
        default="motion",
        help="which known-goal evidence adapts the model: none (every sample but corrected ones), motion (only when a* is a motion), "
        "motion+channel (and only when φm is on the channel of f(a*)) (default motion)",
    )
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder, created if missing (required)")


def _run(args: argparse.Namespace) -> int:
    import polars as pl

    from teleassist.errors import UsageError
    from teleassist.lake.layout import write_atomic
    from teleassist.model.adaptation import AdaptOptions
    from teleassist.studies.argallab2020.adaptation_eval import evaluate_adaptation, summary_lines
    from teleassist.studies.argallab2020.calibration_eval import load_participants

    try:
        options = AdaptOptions(
            forgetting=args.forgetting,
            max_step=args.max_step,
            announce_change=args.announce,
            motion_only=args.gate != "none",
            same_channel=args.gate == "motion+channel",
        )
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    rows = evaluate_adaptation(load_participants(None, args.trials, args.models), options)
    args.out.mkdir(parents=True, exist_ok=True)
    frame = pl.DataFrame([r.__dict__ for r in rows]).with_columns(pl.col(pl.Float64).round(6))
    path = write_atomic(args.out / "adaptation.csv", lambda tmp: frame.write_csv(tmp))
    print("\n".join(summary_lines(rows)))
    print(f"wrote {path}")
    return 0


COMMAND = Command(
    help="replay the 2020 assisted trials through an online-adapted model, from the full calibration and from the prior alone",
    description=DESCRIPTION,
    add_arguments=_add,
    run=_run,
)
