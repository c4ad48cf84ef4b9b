"""`teleassist evaluate interface-inference`: how well each method recovers the prompted command from a blow's raw signal."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from teleassist.cli import Command

DESCRIPTION = """\
Leave one participant out (train on the others, test on the held-out one) and per-participant cross-validation
by prompt, on the phase-2 calibration recordings in DIR/<participant>/p_um_given_ui/ (the fixture pack's
calibration/ folder). Blows are delimited by the sip-and-puff discretiser (the study's bands) and labelled with
the prompt whose window they start in. Methods: discretiser (the command held longest in the blow),
distortion_posterior (p(φi|φm) with a flat prior from models/<participant>.json), logistic_pooled, gru_pooled,
gru_pooled_finetuned_<k> (k = the participant's first k blows), logistic_personal_cv, gru_personal_cv. Writes
OUT/interface_inference.csv and OUT/confusion_<method>.png; the GRU methods need PyTorch
(pip install 'teleassist[intent]'), and are left out, with a note, without it."""


def _ints(text: str) -> list[int]:
    try:
        values = [int(x) for x in text.split(",") if x.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be comma-separated integers, e.g. 1,2,3,5,8 (got {text!r})") from None
    if not values or min(values) < 1:
        raise argparse.ArgumentTypeError(f"must be integers >= 1 (got {text!r})")
    return values


def _add(parser: argparse.ArgumentParser) -> None:
    from teleassist.model.intent.evaluation import DEFAULT_FOLDS, DEFAULT_KS
    from teleassist.model.intent.training import GruHyper

    parser.add_argument("--calibration", type=Path, required=True, metavar="DIR", help="folder of <participant>/p_um_given_ui/ (required)")
    parser.add_argument(
        "--out", type=Path, required=True, metavar="OUT", help="output folder (required; created if missing, files replaced)"
    )
    parser.add_argument("--seed", type=int, default=0, metavar="S", help="seed of training and of the folds (default 0)")
    parser.add_argument(
        "--blows",
        type=_ints,
        default=list(DEFAULT_KS),
        metavar="K,...",
        help=f"numbers of own blows to fine-tune the pooled GRU on (default {','.join(map(str, DEFAULT_KS))})",
    )
    parser.add_argument(
        "--folds", type=int, default=DEFAULT_FOLDS, metavar="N", help=f"folds over each participant's prompts (default {DEFAULT_FOLDS})"
    )
    parser.add_argument(
        "--models",
        type=Path,
        metavar="DIR",
        help="the participants' fitted models <participant>.json (default DIR/../models when it exists)",
    )
    parser.add_argument("--epochs", type=int, default=GruHyper.epochs, metavar="N", help=f"GRU training epochs (default {GruHyper.epochs})")
    parser.add_argument("--hidden", type=int, default=GruHyper.hidden, metavar="H", help=f"GRU hidden units (default {GruHyper.hidden})")


def _run(args: argparse.Namespace) -> int:
    import sys

    from teleassist.errors import UsageError
    from teleassist.model.intent.evaluation import evaluate
    from teleassist.model.intent.report import TABLE, write_report
    from teleassist.model.intent.training import GruHyper, labels_of
    from teleassist.studies.argallab2020.models import read_study_model
    from teleassist.studies.argallab2020.phase2 import calibration_blows

    if args.folds < 2:
        raise UsageError("--folds must be at least 2")
    if args.epochs < 1 or args.hidden < 1:
        raise UsageError("--epochs and --hidden must be at least 1")
    started = time.monotonic()
    data, _ = calibration_blows(args.calibration)
    if not data:
        raise UsageError(f"{args.calibration}: no <participant>/p_um_given_ui/ recordings")
    labels = labels_of("sip_and_puff")
    models_dir = args.models or (args.calibration.resolve().parent / "models")
    distortion = {}
    for p in data:
        path = models_dir / f"{p}.json"
        if path.is_file():
            distortion[p] = read_study_model(path).p_um_given_ui
        else:
            print(f"{p}: no fitted model {path}; no distortion_posterior row", file=sys.stderr)
    try:
        import torch  # noqa: F401

        kinds = ("logistic", "gru")
    except ImportError:
        print("PyTorch is not installed: the GRU methods are left out (pip install 'teleassist[intent]')", file=sys.stderr)
        kinds = ("logistic",)
    result = evaluate(
        data,
        labels,
        distortion=distortion,
        seed=args.seed,
        ks=args.blows,
        folds=args.folds,
        kinds=kinds,
        gru=GruHyper(epochs=args.epochs, hidden=args.hidden),
        progress=lambda line: print(f"  {line}", file=sys.stderr, flush=True),
    )
    for c in result.counts:
        print(c.line(labels))
    write_report(result, args.out)
    width = max(len(m) for m in result.mean_accuracy())
    for method, acc in result.mean_accuracy().items():
        per = ", ".join(f"{s.participant} {s.accuracy:.3f}" for s in result.scores if s.method == method)
        print(f"{method:<{width}}  mean accuracy {acc:.3f}  ({per})")
    print(f"wrote {args.out / TABLE} and {len(result.confusion)} confusion figures in {time.monotonic() - started:.0f} s")
    return 0


COMMAND = Command(
    help="recover the prompted command from raw calibration blows: discretiser, distortion posterior, logistic, GRU",
    description=DESCRIPTION,
    add_arguments=_add,
    run=_run,
)
