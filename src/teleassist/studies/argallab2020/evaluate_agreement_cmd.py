"""`teleassist evaluate interface-agreement`: the task-agnostic interface form over the 2020 trials, against the study's decisions."""

from __future__ import annotations

import argparse
from pathlib import Path

from teleassist.cli import Command

DESCRIPTION = """\
Each participant's filter and corrective trials (as the importer reconstructs them from SRC, laid out like the
fixture pack: raw pressures, measured actions and the logged decisions) run counterfactually through the
interface inference form, causally, sample by sample, and the trial's policy decides on it at ε 0.9 with no
task state. The intent model of a participant is trained on the phase-2 blows of the other participants
(SRC/calibration/). Reports how often the decision equals the known-goal decision the study logged, how many of
the study's interventions and passes it repeats, and the events it gave no result for. Writes
OUT/interface_agreement.csv. The logs have no prompted intention, so this is agreement, not accuracy."""


def _add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--src", type=Path, required=True, metavar="SRC", help="the 2020 study's data, laid out like the fixture pack (required)"
    )
    parser.add_argument("--participants", metavar="P,...", help="participants to evaluate (default: every one with trial logs)")
    parser.add_argument(
        "--kind", choices=["logistic", "gru"], default="logistic", help="intent model family (default logistic; gru needs PyTorch)"
    )
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed of training (default 0)")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR", help="output folder, created if missing (required)")


def _run(args: argparse.Namespace) -> int:
    import polars as pl

    from teleassist.errors import UsageError
    from teleassist.lake.layout import write_atomic
    from teleassist.studies.argallab2020.interface_agreement import evaluate_agreement, summary_lines
    from teleassist.studies.argallab2020.trials import find_trials

    if not (args.src / "trials").is_dir() or not (args.src / "calibration").is_dir():
        raise UsageError(f"{args.src}: expected trials/ and calibration/ as in the fixture pack")
    have = sorted(find_trials(args.src / "trials"))
    chosen = [p.strip() for p in args.participants.split(",")] if args.participants else have
    unknown = [p for p in chosen if p not in have]
    if unknown:
        raise UsageError(f"no trial logs for participant {unknown[0]!r}; have {', '.join(have)}")
    rows = evaluate_agreement(args.src, chosen, kind=args.kind, seed=args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    frame = pl.DataFrame([{**r.__dict__, "agreement": round(r.agreement, 6)} for r in rows])
    path = write_atomic(args.out / "interface_agreement.csv", lambda tmp: frame.write_csv(tmp))
    print("\n".join(summary_lines(rows)))
    print(f"wrote {path}")
    return 0


COMMAND = Command(
    help="run the task-agnostic interface form over the 2020 assisted trials and compare with the study's logged decisions",
    description=DESCRIPTION,
    add_arguments=_add,
    run=_run,
)
