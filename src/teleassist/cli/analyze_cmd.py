"""`teleassist analyze`: the study's per-trial metrics, statistics, questionnaires, figures and report from a lake."""

from __future__ import annotations

import argparse
from pathlib import Path

from teleassist.cli import Command

DESCRIPTION = """\
Writes OUT/trials.csv (one row per finished trial: participant, condition, block, trial, time_s, success, final_distance,
mode_switches, interventions_samples, interventions_events, …), OUT/stats.csv (one row per metric and test: statistic, p,
Holm-adjusted pairwise p), OUT/summary.csv, questionnaire tables when the lake has any, PNG figures in OUT/figures/ and
OUT/report.md. Tests: Kruskal-Wallis + Conover-Holm on trials pooled across participants (the paper's), and the
repeated-measures option, Friedman + Conover on per-participant means. Metric definitions: teleassist.analysis.metrics."""


def _add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--lake", type=Path, required=True, metavar="DIR", help="lake folder (required)")
    parser.add_argument(
        "--out", type=Path, required=True, metavar="DIR", help="output folder (required; created if missing, files in it replaced)"
    )
    parser.add_argument("--participant", action="append", metavar="ID", help="analyse only this participant (repeatable; default all)")
    parser.add_argument("--session", action="append", metavar="ID", help="analyse only this session (repeatable; default all)")
    parser.add_argument(
        "--tests",
        choices=("both", "pooled", "repeated"),
        default="both",
        help="pooled trials (the paper's), per-participant repeated measures, or both (default both)",
    )
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures (default: draw them)")


def _run(args: argparse.Namespace) -> int:
    from teleassist.analysis.report import analyze, condition_table, markdown_table

    a = analyze(
        args.lake,
        args.out,
        participants=args.participant,
        sessions=args.session,
        pooled=args.tests in ("both", "pooled"),
        repeated=args.tests in ("both", "repeated"),
        figures=not args.no_figures,
    )
    print(markdown_table(condition_table(a.summary, a.results)))
    for check in a.checks:
        print(f"check: {check}")
    print(f"{a.trials.height} trials of {a.trials['participant'].n_unique()} participant(s); wrote {', '.join(str(p) for p in a.files)}")
    return 0


COMMAND = Command(help="per-trial metrics, statistics and a report of a lake", description=DESCRIPTION, add_arguments=_add, run=_run)
