"""The arguments and the run of `teleassist model train-interface` (kept out of model_cmd so that verb stays small)."""

from __future__ import annotations

import argparse
from pathlib import Path


def _ids(text: str) -> list[str]:
    return [x.strip() for x in text.split(",") if x.strip()]


def add_arguments(p: argparse.ArgumentParser) -> None:
    from teleassist.plugins import available

    formats = available("model_format")
    p.add_argument(
        "--calibration", type=Path, required=True, metavar="DIR", help="a folder of participants' raw calibration recordings (required)"
    )
    p.add_argument(
        "--format",
        choices=formats,
        default=formats[0] if formats else None,
        help=f"the installed model format the recordings are in (default {formats[0] if formats else 'none'})",
    )
    p.add_argument("--participants", type=_ids, metavar="ID,...", help="participants whose blows to train on (default: all in DIR)")
    p.add_argument(
        "--mode",
        choices=("personal", "pooled", "finetune"),
        default="pooled",
        help="one participant; all of --participants pooled; or pooled on the others, then fine-tuned on --blows blows of --finetune-participant (default pooled)",
    )
    p.add_argument("--finetune-participant", metavar="ID", help="finetune: the participant to adapt to (excluded from the pooled part)")
    p.add_argument(
        "--blows", type=int, metavar="K", help="finetune: how many of that participant's first labelled blows to use (default all)"
    )
    p.add_argument("--kind", choices=("gru", "logistic"), default="gru", help="model family (default gru; needs PyTorch to train)")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="training seed (default 0)")
    p.add_argument("--out", type=Path, metavar="MODEL", help="write the model file here (default: into the model store)")


def run(args: argparse.Namespace, *, store: Path | None) -> int:
    from teleassist.errors import UsageError
    from teleassist.model.intent.blows import recordings_blows
    from teleassist.model.intent.storage import IntentStore, write_intent_model
    from teleassist.model.intent.training import train
    from teleassist.plugins import load_model_format

    fmt = load_model_format(args.format)
    if not hasattr(fmt, "read_raw_calibration"):
        raise UsageError(f"model format {args.format!r} has no raw calibration recordings to train on")
    data, files = recordings_blows(fmt.read_raw_calibration(args.calibration, args.participants))
    if args.mode == "personal":
        if len(data) != 1:
            raise UsageError(f"--mode personal trains one participant; name one with --participants (have {', '.join(data)})")
        (p,) = data
        model = train(args.kind, data[p], mode="personal", seed=args.seed, sources=files)
    elif args.mode == "pooled":
        model = train(args.kind, [b for bs in data.values() for b in bs], mode="pooled", seed=args.seed, sources=files)
    else:
        who = args.finetune_participant
        if not who or who not in data:
            raise UsageError(f"--mode finetune needs --finetune-participant, one of {', '.join(data)}")
        others = [b for p, bs in data.items() if p != who for b in bs]
        if not others:
            raise UsageError("--mode finetune needs at least one participant besides --finetune-participant to pool")
        own = [b for b in data[who] if b.label is not None]
        if args.blows is not None:
            if args.blows < 1:
                raise UsageError("--blows must be at least 1")
            own = own[: args.blows]
        pooled = train(args.kind, others, mode="pooled", seed=args.seed, sources=files)
        model = train(args.kind, own, mode="finetune", base=pooled, seed=args.seed, participant=who, sources=files, rehearsal=others)
    t = model.training
    counts = ", ".join(f"{p} {n}" for p, n in t.blows.items())
    print(
        f"{model.kind} intent model of {model.participant} ({model.interface}), {t.mode} on {counts} blows: training loss {t.loss:.4f}, accuracy {t.accuracy:.3f}"
    )
    if args.out:
        write_intent_model(model, args.out)
        print(f"wrote {args.out}")
    else:
        assert store is not None
        stored = IntentStore(store).save(model)
        print(f"stored as {stored.ref} ({stored.path})")
    return 0
