"""The 2020 study's own checks as verbs: ``teleassist verify-decisions`` and ``teleassist verify-labels``.

Registered by the study under ``teleassist.commands``, as any package adds a verb.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from teleassist.cli import Command
from teleassist.errors import ConfigError

DESCRIPTION = """\
Reads the study's per-trial CSV logs, laid out as TRIALS/<subject>/<subject>_<condition>_assistance_<block>_<trial>.csv
(plain or .csv.gz), and each subject's model MODELS/<subject>.json (a teleassist model or a 2020-study one). Every
logged inference event of the filter and corrective trials is recomputed with the known-goal inference and the
trial's own policy, and u_intended, normalized_h, is_corrected_or_filtered and u_corrected are compared with the log.
A subject without a model is reported and skipped. Prints a per-participant table of mismatches; the last line is
'matched N of M decisions (P%)'. Exit status 0 when every decision matched, 1 otherwise."""


def _add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--trials", type=Path, required=True, metavar="DIR", help="folder of per-subject trial-log folders (required)")
    parser.add_argument("--models", type=Path, required=True, metavar="DIR", help="folder of <subject>.json models (required)")
    parser.add_argument(
        "--epsilon",
        type=float,
        default=0.9,
        metavar="H",
        help="entropy threshold ε, normalised entropy in [0, 1] (default 0.9, the study's)",
    )
    parser.add_argument("--tolerance", type=float, default=1e-3, metavar="H", help="largest accepted |Δ normalized_h| (default 0.001)")
    parser.add_argument(
        "--pair-window",
        type=float,
        default=0.25,
        metavar="S",
        help="seconds a measured sample may wait for its inference event (default 0.25)",
    )
    parser.add_argument("--show", type=int, default=10, metavar="N", help="mismatches listed per participant (default 10)")


def _run(args: argparse.Namespace) -> int:
    from teleassist.errors import UsageError
    from teleassist.studies.argallab2020.verify import FIELDS, verify_decisions

    if not 0.0 <= args.epsilon <= 1.0:
        raise UsageError("--epsilon must be in [0, 1]")
    report = verify_decisions(
        args.trials, args.models, epsilon=args.epsilon, tolerance=args.tolerance, pair_window=args.pair_window, keep=args.show
    )
    header = ("participant", "trials", "decisions", "matched", *FIELDS)
    widths = [max(11, len(h)) for h in header]
    print("  ".join(h.rjust(w) if k else h.ljust(w) for k, (h, w) in enumerate(zip(header, widths))))
    for s in report.subjects:
        if s.skipped:
            print(f"{s.subject.ljust(widths[0])}  skipped: {s.skipped}")
            continue
        cells = (s.subject, s.trials, s.decisions, s.matched, *(s.mismatches[f] for f in FIELDS))
        print("  ".join(str(c).rjust(w) if k else str(c).ljust(w) for k, (c, w) in enumerate(zip(cells, widths))))
    unanswered = [s for s in report.subjects if s.unanswered]
    if unanswered:
        print("\nmeasured commands with no inference event (not decisions: the study's service logged none for them):")
        for s in unanswered:
            print(f"  {s.subject}: " + "; ".join(f"{n} {what}" for what, n in sorted(s.unanswered.items(), key=lambda kv: -kv[1])))
    for s in report.subjects:
        if s.examples:
            print(f"\nmismatches of {s.subject} (first {len(s.examples)}):")
            for m in s.examples:
                print(f"  {m.file} t={m.time:.4f} mode={m.mode} a*={m.optimal_action} measured={m.measured or '?'} [{', '.join(m.fields)}]")
                print(f"    logged:     {m.logged}\n    recomputed: {m.recomputed}")
    print(report.summary())
    return 0 if report.decisions and report.matched == report.decisions else 1


VERIFY_DECISIONS = Command(
    help="recompute the 2020 study's logged assistance decisions and compare", description=DESCRIPTION, add_arguments=_add, run=_run
)


def _add_labels(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--interface",
        default="sip_and_puff",
        metavar="NAME",
        help="the interface whose discretiser reads the recordings (default sip_and_puff)",
    )
    parser.add_argument(
        "--subject", action="append", metavar="ID", help="only this subject (repeatable; default: every subject with a recording)"
    )
    parser.add_argument(
        "--config",
        type=Path,
        metavar="FILE",
        help="interface configuration, TOML or JSON (default: the plugin's defaults, the study's thresholds)",
    )
    parser.add_argument(
        "--pack", type=Path, metavar="DIR", help="the fixture pack (default $TELEASSIST_ARGALLAB_2020 or ../shared/fixtures/argallab-2020)"
    )


def _run_labels(args: argparse.Namespace) -> int:
    from teleassist.cli.plugins_cmd import read_config
    from teleassist.studies.argallab2020.agreement import subject_agreement
    from teleassist.studies.argallab2020.plugin import pack_folder
    from teleassist.studies.argallab2020.raw import subjects

    pack = pack_folder(str(args.pack or ""))
    found = subjects(pack)
    unknown = [s for s in args.subject or [] if s not in found]
    if unknown:
        raise ConfigError(f"no raw calibration recording for subject {unknown[0]!r}; the pack has {', '.join(found) or 'none'}")
    config = read_config(args.config)
    total = {"after": [0, 0], "before": [0, 0]}
    print("subject  stream  logged  paired  agreed  percent  slips")
    for sid in args.subject or found:
        r = subject_agreement(pack, sid, config=config, interface=args.interface)
        for s in (r.after, r.before):
            total[s.stream][0] += s.agreed
            total[s.stream][1] += s.logged
            print(f"{sid:7}  {s.stream:6}  {s.logged:6}  {s.paired:6}  {s.agreed:6}  {s.percent:7.3f}  {s.slips:5}")
            for m in s.mismatches[:10]:
                print(f"    t={m.t_s:.4f}s logged {m.logged!r} ours {m.ours!r}" + (" (pairing slip)" if m.slip else ""))
        print(f"    {r.raw} raw samples; {r.on_boundary} on a band edge; the two logged streams differ by {r.recording_gaps} rows")
    (aa, al), (ba, bl) = total["after"], total["before"]
    print(f"agreement: after {aa} of {al} labels ({100 * aa / max(al, 1):.3f}%), before {ba} of {bl} labels ({100 * ba / max(bl, 1):.3f}%)")
    return 0


VERIFY_LABELS = Command(
    help="replay the 2020 study's raw calibration recordings through an interface's discretiser and compare with the labels it logged",
    add_arguments=_add_labels,
    run=_run_labels,
)
