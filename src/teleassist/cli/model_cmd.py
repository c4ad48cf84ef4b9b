"""`teleassist model`: manage personalised user models (import, fit, review, compare, choose the version in use)."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from teleassist.cli import Command

if TYPE_CHECKING:
    from teleassist.model.fitting import DistortionTrial, FitOptions, MappingTrial
    from teleassist.model.priors import PopulationPrior
    from teleassist.model.store import ModelStore
    from teleassist.model.user_model import UserModel
    from teleassist.model.vocabulary import ControlMapping

DESCRIPTION = """\
Personalised models live in a model store, STORE/<participant>/<interface>/vNNNN.json, every version kept.
STORE is --store, else $TELEASSIST_MODEL_STORE, else ./.teleassist/models. A model REF is a file path or
participant[/interface[/version]] in the store (default: the current version)."""


def _store_flag(p: argparse.ArgumentParser) -> None:
    p.add_argument("--store", type=Path, metavar="DIR", help="model store folder (default $TELEASSIST_MODEL_STORE or ./.teleassist/models)")


def _fit_flags(p: argparse.ArgumentParser) -> None:
    from teleassist.model.fitting import COUNTINGS, DEADBAND_RULES, PROFICIENCY_THRESHOLD, SMOOTH_ON

    p.add_argument("--participant", required=True, metavar="ID", help="pseudonymous participant id (required)")
    p.add_argument("--counting", choices=COUNTINGS, default="time-weighted", help="phase 2 counting (default time-weighted, the study's)")
    p.add_argument(
        "--deadband",
        choices=DEADBAND_RULES,
        default="merge",
        help="deadband samples: merged into Hard, kept as classes, or dropped (default merge)",
    )
    p.add_argument("--smoothing", type=float, default=0.01, metavar="S", help="additive smoothing per entry (default 0.01)")
    p.add_argument(
        "--smooth-on",
        choices=SMOOTH_ON,
        default="probabilities",
        help="add the smoothing to normalised rows or to raw counts (default probabilities, the study's)",
    )
    p.add_argument(
        "--threshold",
        type=float,
        default=PROFICIENCY_THRESHOLD,
        metavar="L2",
        help=f"proficiency threshold, max L2 distance of a p(φi|a) row to its one-hot (default {PROFICIENCY_THRESHOLD})",
    )
    p.add_argument("--compare", metavar="REF", help="a reference model to report the entry-wise distance to (file or store ref)")
    p.add_argument("--notes", default="", metavar="TEXT", help="free text stored in the model's metadata (default empty)")
    p.add_argument("--dry-run", action="store_true", help="fit and report, but do not save (default: save)")
    p.add_argument(
        "--prior",
        metavar="POOL",
        help="combine with a population prior from other participants' models: a model store, a folder of model files or a lake (default: none)",
    )
    p.add_argument("--prior-kind", choices=["store", "folder", "lake"], help="what POOL is (default: guessed from its contents)")
    _store_flag(p)


def _add(parser: argparse.ArgumentParser) -> None:
    from teleassist.plugins import available

    formats = available("model_format")
    sub = parser.add_subparsers(dest="action", metavar="ACTION", required=True)

    p = sub.add_parser("list", help="list the participants, interfaces and versions in the store")
    _store_flag(p)

    p = sub.add_parser("show", help="print a model's distributions, metadata and proficiency")
    p.add_argument("ref", metavar="REF", help="file path or participant[/interface[/version]]")
    p.add_argument("--json", action="store_true", help="print the model file instead (default: tables)")
    _store_flag(p)

    p = sub.add_parser("import", help="import fitted models of an earlier study into the store")
    p.add_argument("format", choices=formats, help=f"source format, an installed model format: {', '.join(formats)}")
    p.add_argument("src", type=Path, metavar="SRC", help="a model file, a folder of <subject>.json, or a study folder with models/")
    p.add_argument("--participant", metavar="ID", help="store under this id (default: the file's subject id; only for a single file)")
    _store_flag(p)

    p = sub.add_parser("fit", help="fit a model from calibration recordings, report data quality and proficiency, and store it")
    fit = p.add_subparsers(dest="format", metavar="FORMAT", required=True)
    for name in formats:
        q = fit.add_parser(name, help=f"a participant's calibration recordings in the {name} format")
        q.add_argument("src", type=Path, metavar="FOLDER")
        _fit_flags(q)
    q = fit.add_parser("messages", help="a JSON-lines file of CalibrationPrompt / CalibrationResponse messages")
    q.add_argument("src", type=Path, metavar="FILE")
    q.add_argument("--interface", default="sip_and_puff", help="interface plugin the prompts were for (default sip_and_puff)")
    q.add_argument("--task", default="point_robot", help="task (default point_robot)")
    _fit_flags(q)

    p = sub.add_parser("diff", help="entry-wise distance between two models")
    p.add_argument("a", metavar="REF_A")
    p.add_argument("b", metavar="REF_B")
    _store_flag(p)

    p = sub.add_parser("use", help="make a stored version the one in use")
    p.add_argument("ref", metavar="REF", help="participant/interface/version")
    _store_flag(p)

    p = sub.add_parser("export", help="write the version in use of every participant's model to DIR/<participant>.json")
    p.add_argument("dir", type=Path, metavar="DIR", help="output folder (created if missing)")
    p.add_argument("--interface", default="sip_and_puff", help="the interface whose models to export (default sip_and_puff)")
    p.add_argument("-f", "--force", action="store_true", help="overwrite files that differ (default: refuse)")
    _store_flag(p)

    p = sub.add_parser("check", help="validate model files (teleassist's format or an installed model format)")
    p.add_argument("files", nargs="+", type=Path, metavar="FILE")

    p = sub.add_parser("train-interface", help="train an interface-level intent model (GRU or logistic) from raw calibration blows")
    from teleassist.cli.train_interface import add_arguments as add_train_interface

    add_train_interface(p)
    _store_flag(p)

    p = sub.add_parser("synth", help="store a synthetic model for simulation or demos")
    p.add_argument("noise", choices=["paper", "argallab-2020"], help="noise definition")
    p.add_argument("--eta-ui", type=float, required=True, metavar="ETA", help="noise level in p(φi|a), in [0, 1] (required)")
    p.add_argument(
        "--eta-um",
        type=float,
        required=True,
        metavar="ETA",
        help="noise level in p(φm|φi), in [0, 1]; with --distortion interface the impairment of the interface's generative model (required)",
    )
    p.add_argument("--interface", default="sip_and_puff", metavar="NAME", help="interface plugin of the model (default sip_and_puff)")
    p.add_argument(
        "--distortion",
        choices=["noise", "interface"],
        default="noise",
        help="p(φm|φi) from the noise definition, or the interface's own: its generative model through its discretiser, "
        "by Monte Carlo (default noise)",
    )
    p.add_argument("--attempts", type=int, default=400, metavar="N", help="--distortion interface: attempts per action (default 400)")
    p.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    p.add_argument("--participant", required=True, metavar="ID", help="participant id to store it under (required)")
    _store_flag(p)


def _store(args: argparse.Namespace) -> ModelStore:
    from teleassist.model.store import ModelStore, default_store

    return ModelStore(args.store or default_store())


def _model(ref: str, args: argparse.Namespace) -> tuple[UserModel, str]:
    """A model by file path or store ref, with a label for it."""
    from teleassist.plugins import read_model_file

    if os.path.isfile(ref):
        return read_model_file(ref), ref
    from teleassist.plugins import interface_mappings

    stored = _store(args).resolve(ref)
    return _store(args).load(stored.participant, stored.interface, stored.version, mappings=interface_mappings()), stored.ref


def _print_model(model: UserModel, label: str) -> None:
    from teleassist.model.calibration_status import calibration_status
    from teleassist.model.fitting import proficiency

    meta = model.metadata
    print(f"{label}: participant {model.participant}, interface {model.interface}, task {model.task}")
    print(
        f"method {meta.method}, smoothing {meta.smoothing:g}"
        + (f", fitted {meta.fitted_at}" if meta.fitted_at else "")
        + (f", by {meta.software}" if meta.software else "")
    )
    print(calibration_status(model).line())
    for k, v in {**meta.options, **meta.source}.items():
        print(f"  {k}: {v}")
    if meta.prior:
        print(f"  prior: {meta.prior.source}, {len(meta.prior.members)} model(s): {', '.join(meta.prior.members)}")
    if meta.notes:
        print(f"  notes: {meta.notes}")
    labels = model.mapping.interface.actions
    width = max(len(x) for x in (*labels, *model.measured_labels)) + 2
    print("\np(φi | a, mode)" + " " * 4 + "".join(x.rjust(width) for x in labels))
    for mode in model.mapping.task.modes:
        for action in model.mapping.task.actions:
            row = model.internal_model(mode, action)
            print(f"  {mode} {action:<14}" + "".join(f"{row[x]:{width}.4f}" for x in labels))
    print("\np(φm | φi)" + " " * 9 + "".join(x.rjust(width) for x in model.measured_labels))
    for intended in labels:
        row = model.distortion(intended)
        print(f"  {intended:<17}" + "".join(f"{row[x]:{width}.4f}" for x in model.measured_labels))
    print("\n" + proficiency(model).line())


def _run(args: argparse.Namespace) -> int:
    return {
        "list": _list,
        "show": _show,
        "import": _import,
        "fit": _fit,
        "diff": _diff,
        "use": _use,
        "export": _export,
        "check": _check,
        "synth": _synth,
        "train-interface": _train_interface,
    }[args.action](args)


def _list(args: argparse.Namespace) -> int:
    from teleassist.model.calibration_status import calibration_status
    from teleassist.model.errors import StoreError
    from teleassist.model.fitting import proficiency
    from teleassist.model.user_model import load_model
    from teleassist.plugins import interface_mappings

    store = _store(args)
    mappings = interface_mappings()
    rows = []
    for participant, interface in store.entries():
        versions = store.versions(participant, interface)
        try:
            current = store.current(participant, interface)
            shown, in_use = current or versions[-1], str(current.version if current else "-")
        except StoreError:  # nothing in use (every version saved as not current) or a dangling pointer: show the latest, say so
            shown, in_use = versions[-1], "none"
        model = load_model(shown.path, mappings=mappings)
        p = proficiency(model)
        rows.append(
            (
                participant,
                interface,
                str(len(versions)),
                in_use,
                model.metadata.method,
                calibration_status(model).kind + ("+adapted" if model.metadata.adaptation else ""),
                model.metadata.fitted_at or "-",
                f"{p.max_distance:.3f}{'' if p.passed else ' (not proficient)'}",
            )
        )
    if not rows:
        print(f"no models in {store.root}")
        return 0
    header = ("participant", "interface", "versions", "current", "method", "calibration", "fitted_at", "proficiency_l2")
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(header)]
    for r in (header, *rows):
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)).rstrip())
    return 0


def _show(args: argparse.Namespace) -> int:
    model, label = _model(args.ref, args)
    if args.json:
        print(model.to_json().decode(), end="")
    else:
        _print_model(model, label)
    return 0


def _save(args: argparse.Namespace, model: UserModel, *, make_current: bool = True) -> None:
    stored, new = _store(args).save(model, make_current=make_current)
    state = "stored as" if new else "unchanged, already stored as"
    print(f"{model.participant}: {state} {stored.ref} ({stored.path})" + ("" if make_current or not new else "; not made current"))


def _import(args: argparse.Namespace) -> int:
    from teleassist.errors import UsageError
    from teleassist.model.errors import DataError
    from teleassist.plugins import load_model_format

    src: Path = args.src
    if src.is_dir():
        folder = src / "models" if (src / "models").is_dir() else src
        files = sorted(folder.glob("*.json"))
        if not files:
            raise DataError(f"{src}: no <subject>.json model files (nor a models/ folder with them)")
        if args.participant:
            raise UsageError("--participant applies to a single model file, not a folder")
    else:
        files = [src]
    fmt = load_model_format(args.format)
    for path in files:
        _save(args, fmt.read_model(path, participant=args.participant))
    return 0


def _fit(args: argparse.Namespace) -> int:
    from teleassist.model.fitting import FitOptions, fit_model
    from teleassist.model.user_model import compare_models

    options = FitOptions(counting=args.counting, deadband=args.deadband, smoothing=args.smoothing, smooth_on=args.smooth_on)
    if args.format == "messages":
        internal, distortion, mapping, source = _read_messages(args)
    else:
        from teleassist.plugins import load_model_format

        recording = load_model_format(args.format).read_calibration(args.src)
        mapping, internal, distortion, source = recording.mapping, recording.internal, recording.distortion, recording.source
    prior = _prior(args, mapping, options)
    result = fit_model(
        args.participant, mapping, internal, distortion, options, source=source, threshold=args.threshold, notes=args.notes, prior=prior
    )
    if prior is not None:
        print(prior.line())
    print("\n".join(result.quality.lines()))
    print(result.proficiency.line())
    if args.compare:
        reference, label = _model(args.compare, args)
        c = compare_models(result.model, reference)
        print(f"compared with {label}: max |Δ| p(φi|a) {c.max_abs_ui:.2e} at {c.worst_ui}; p(φm|φi) {c.max_abs_um:.2e} at {c.worst_um}")
    if args.dry_run:
        return 0
    _save(args, result.model, make_current=result.proficiency.passed)
    return 0


def _prior(args: argparse.Namespace, mapping: ControlMapping, options: FitOptions) -> PopulationPrior | None:
    """The population prior of ``--prior`` (the participant being fitted left out), or None."""
    if not args.prior:
        return None
    from teleassist.model.fitting import measured_labels
    from teleassist.model.prior_pool import guess_kind, read_pool
    from teleassist.model.priors import estimate_prior

    kind = args.prior_kind or guess_kind(args.prior)
    members = read_pool(args.prior, kind, mapping.interface.name, exclude={args.participant})
    return estimate_prior(members, mapping, measured_labels(mapping.interface, options), source=f"{kind}:{args.prior}")


def _read_messages(args: argparse.Namespace) -> tuple[list[MappingTrial], list[DistortionTrial], ControlMapping, dict[str, str]]:
    import hashlib

    import msgspec

    from teleassist.model.errors import DataError
    from teleassist.model.fitting import trials_from_messages
    from teleassist.model.vocabulary import mapping_for
    from teleassist.plugins import interface_mappings
    from teleassist.schemas import CalibrationMessage

    decoder = msgspec.json.Decoder(CalibrationMessage)
    try:
        data = args.src.read_bytes()
    except OSError as exc:
        raise DataError(f"{args.src}: cannot read ({exc.strerror})") from None
    messages = []
    for n, line in enumerate(data.splitlines(), start=1):
        if line.strip():
            try:
                messages.append(decoder.decode(line))
            except msgspec.ValidationError as exc:
                raise DataError(f"{args.src}:{n}: {exc}") from None
            except msgspec.DecodeError as exc:
                raise DataError(f"{args.src}:{n}: not JSON ({exc})") from None
    try:
        mapping = mapping_for(args.interface, args.task, extra=interface_mappings())
    except ValueError as exc:
        raise DataError(str(exc)) from None
    internal, distortion = trials_from_messages(messages)
    return internal, distortion, mapping, {"recording": str(args.src), "sha256": hashlib.sha256(data).hexdigest()}


def _diff(args: argparse.Namespace) -> int:
    import numpy as np

    from teleassist.model.user_model import compare_models

    a, label_a = _model(args.a, args)
    b, label_b = _model(args.b, args)
    c = compare_models(a, b)
    print(f"{label_a} vs {label_b}")
    print(f"p(φi | a, mode): max |Δ| {c.max_abs_ui:.3e} at {c.worst_ui}")
    print(f"p(φm | φi):      max |Δ| {c.max_abs_um:.3e} at {c.worst_um}")
    shared = [x for x in a.measured_labels if x in b.measured_labels]
    for intended in a.mapping.interface.actions:
        ra, rb = a.distortion(intended), b.distortion(intended)
        print(f"  {intended:<10} L2 {np.linalg.norm([ra[x] - rb[x] for x in shared]):.3e}")
    return 0


def _use(args: argparse.Namespace) -> int:
    store = _store(args)
    stored = store.resolve(args.ref)
    store.set_current(stored)
    print(f"{stored.participant}/{stored.interface}: now using version {stored.version}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from teleassist.errors import UsageError
    from teleassist.lake.layout import write_atomic
    from teleassist.model.errors import StoreError

    store = _store(args)
    chosen = []
    for p, i in store.entries():
        if i == args.interface:
            try:
                chosen.append((p, store.find(p, i)))
            except StoreError as exc:  # no version in use: nothing to export for this participant, and say why
                print(f"skipped {p}/{i}: {exc}", file=sys.stderr)
    if not chosen:
        raise UsageError(f"no {args.interface} models in {store.root}")
    args.dir.mkdir(parents=True, exist_ok=True)
    for participant, stored in chosen:
        target = args.dir / f"{participant}.json"
        data = stored.path.read_bytes()
        if target.exists() and target.read_bytes() != data and not args.force:
            raise UsageError(f"{target} exists and differs from {stored.ref}; use --force to overwrite")
        write_atomic(target, lambda tmp, data=data: tmp.write_bytes(data))
        print(f"{stored.ref} -> {target}")
    return 0


def _check(args: argparse.Namespace) -> int:
    from teleassist.errors import TeleassistError
    from teleassist.plugins import read_model_file

    bad = 0
    for path in args.files:
        try:
            model = read_model_file(path)
            print(f"{path}: ok ({model.participant}, {model.interface}/{model.task}, {model.metadata.method})")
        except TeleassistError as exc:
            bad += 1
            print(f"{exc}")
    return 1 if bad else 0


def _train_interface(args: argparse.Namespace) -> int:
    from teleassist.cli.train_interface import run

    return run(args, store=None if args.out else _store(args).root)


def _synth(args: argparse.Namespace) -> int:
    import msgspec

    from teleassist.errors import UsageError
    from teleassist.services.adapter.config import SyntheticUserConfig
    from teleassist.services.adapter.factory import synthetic_user_model
    from teleassist.services.interfaces import served

    try:
        cfg = SyntheticUserConfig(
            participant=args.participant,
            noise=args.noise,
            distortion=args.distortion,
            eta_ui=args.eta_ui,
            eta_um=args.eta_um,
            seed=args.seed,
            attempts=args.attempts,
        )
        cfg = msgspec.convert(msgspec.to_builtins(cfg), SyntheticUserConfig)  # the Struct's own bounds, checked
    except msgspec.ValidationError as exc:
        raise UsageError(f"model synth: {exc}") from None
    model = synthetic_user_model(cfg, served(args.interface))
    _save(args, model)
    return 0


COMMAND = Command(
    help="manage personalised user models: import, fit, show, diff, use", description=DESCRIPTION, add_arguments=_add, run=_run
)
