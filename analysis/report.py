"""``teleassist analyze``: the study's analysis of a lake, written as CSV tables, PNG figures and a Markdown report.

Outputs in ``OUT/``:

- ``trials.csv``: one row per finished trial (:data:`teleassist.analysis.metrics.COLUMNS`);
- ``stats.csv``: one row per metric and test (:func:`teleassist.analysis.stats.results_frame`);
- ``summary.csv``: the per-condition table;
- ``tlx.csv``, ``likert.csv``, ``rankings.csv`` when the lake has questionnaires;
- ``figures/performance.png`` (Figure 6), ``figures/interventions.png``,
  ``figures/tlx.png`` (Figure 7), ``figures/likert.png`` (Figure 8);
- ``report.md``, which shows all of it.
"""

from __future__ import annotations

import datetime as _dt
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import duckdb
import polars as pl

from teleassist import __version__
from teleassist.analysis import plots, questionnaires
from teleassist.analysis.metrics import CONDITIONS, per_condition, trial_metrics, trials_csv_frame
from teleassist.analysis.stats import PAIRS, POOLED, TestResult, friedman_conover, kruskal_conover, metric_tests, results_frame, stars
from teleassist.analysis.views import connect
from teleassist.errors import TeleassistError


class AnalysisError(TeleassistError):
    """The lake holds nothing to analyse (for the filters given)."""


@dataclass
class Analysis:
    trials: pl.DataFrame
    results: list[TestResult]
    summary: pl.DataFrame
    tlx: pl.DataFrame
    likert: pl.DataFrame
    rankings: pl.DataFrame
    files: list[Path] = field(default_factory=list)
    checks: list[str] = field(default_factory=list)
    """Data-quality findings, one sentence each."""


def _fmt(v: object, digits: int = 3) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        if math.isnan(v):
            return "–"
        if v != 0 and (abs(v) < 10**-digits):
            return f"{v:.2e}"
        return f"{v:.{digits}f}"
    return str(v).replace("|", "\\|")


def markdown_table(frame: pl.DataFrame, digits: int = 3) -> str:
    """A GitHub-flavoured Markdown table of ``frame``."""
    head = "| " + " | ".join(frame.columns) + " |"
    rule = "|" + "|".join("---" for _ in frame.columns) + "|"
    body = ["| " + " | ".join(_fmt(v, digits) for v in row) + " |" for row in frame.iter_rows()]
    return "\n".join([head, rule, *body])


def _p(p: float | None) -> str:
    if p is None or not math.isfinite(p):
        return "–"
    return (f"{p:.2e}" if p < 0.001 else f"{p:.3f}") + stars(p)


def condition_table(summary: pl.DataFrame, results: Sequence[TestResult]) -> pl.DataFrame:
    """The per-condition table of the report: one row per condition, then one per metric's pooled test."""
    rows = []
    for r in summary.to_dicts():
        rows.append(
            {
                "condition": r["condition"],
                "trials": str(r["trials"]),
                "time (s)": f"{r['time_mean']:.1f} ± " + ("–" if r["time_sd"] is None else f"{r['time_sd']:.1f}"),  # one trial: no sd
                "success": f"{r['success_pct']:.1f}% ({r['successful']}/{r['trials']})",
                "final distance": f"{r['distance_mean']:.2f}",
                "mode switches (successful)": "–"
                if r["mode_switches_mean"] is None
                else f"{r['mode_switches_mean']:.2f} ± {(r['mode_switches_sd'] or 0):.2f} (max {r['mode_switches_max']}, optimum {_fmt(r['optimal_mode_switches'], 0)})",
                "interventions: samples / events": "–"
                if r["condition"] == "none"
                else f"{r['interventions_samples_mean']:.1f} / {r['interventions_events_mean']:.1f}",
            }
        )
    return pl.DataFrame(rows)


def tests_table(results: Sequence[TestResult]) -> pl.DataFrame:
    rows = []
    for r in results:
        rows.append(
            {
                "metric": r.metric,
                "test": r.test,
                "n": ", ".join(f"{g} {r.n.get(g, 0)}" for g in r.groups),
                "statistic": "–" if not math.isfinite(r.statistic) else f"{r.statistic:.3f}",
                "p": _p(r.p),
                **{f"{a}–{b}": _p(r.pair(a, b)) if r.pair(a, b) is not None else "" for a, b in PAIRS},
                "note": r.note,
            }
        )
    return pl.DataFrame(rows)


def _questionnaire_tests(tlx: pl.DataFrame, likert: pl.DataFrame) -> list[TestResult]:
    out = []
    for column, metric in (("raw_tlx", "nasa_tlx_raw"), ("weighted_tlx", "nasa_tlx_weighted")):
        rows = tlx.drop_nulls(column).filter(pl.col("condition").is_in(list(CONDITIONS)))
        if rows.height:
            out.append(
                kruskal_conover(
                    {c: rows.filter(pl.col("condition") == c)[column].to_list() for c in CONDITIONS},
                    metric=metric,
                    subset="complete responses",
                )
            )
            table = rows.group_by("participant", "condition").agg(pl.col(column).mean().alias("value"))
            out.append(friedman_conover(table, metric=metric, subset="complete responses, per-participant means"))
    for item in dict.fromkeys(likert.filter(pl.col("condition").is_in(list(CONDITIONS)))["item"].to_list()):
        rows = likert.filter((pl.col("item") == item) & pl.col("condition").is_in(list(CONDITIONS))).drop_nulls("score")
        if rows["condition"].n_unique() >= 2:
            out.append(
                kruskal_conover(
                    {c: rows.filter(pl.col("condition") == c)["score"].to_list() for c in CONDITIONS},
                    metric=f"likert:{item}",
                    subset="valid ratings",
                )
            )
    return out


def _checks(con: duckdb.DuckDBPyConnection, trials: pl.DataFrame) -> list[str]:
    out = []
    ((unfinished,),) = con.sql(
        "select count(*) from trials where end_ns is null and list_contains($sessions, session)",
        params={"sessions": trials["session"].unique().to_list()},
    ).fetchall()
    if unfinished:
        out.append(f"{unfinished} trial(s) have a start marker but no end marker; they are left out.")
    for column, label in (("success", "success"), ("mode_switches", "mode switches")):
        rep = trials[f"reported_{column}"]
        bad = trials.filter(rep.is_not_null() & (pl.col(column) != rep)).height
        if bad:
            out.append(f"{bad} trial(s) whose end event reports a different {label} than the logged streams give (the streams are used).")
    far = trials.filter(
        pl.col("reported_final_distance").is_not_null() & ((pl.col("final_distance") - pl.col("reported_final_distance")).abs() > 1e-6)
    ).height
    if far:
        out.append(f"{far} trial(s) whose end event reports a different final distance than the last robot state gives.")
    nogoal = trials.filter(pl.col("final_distance").is_null()).height
    if nogoal:
        out.append(f"{nogoal} trial(s) without a goal in their configuration or without robot states: no distance or success.")
    return out


def _incomplete(trials: pl.DataFrame) -> list[str]:
    """One line per trial that overlaps a loss in the lake."""
    out = []
    for t in trials.filter(pl.col("incomplete")).iter_rows(named=True):
        out.append(
            f"trial {t['trial_id']} of session {t['session']} ({t['condition']}) overlaps a loss in the lake: "
            f"{t['missing_messages']} message(s) of {t['gap_streams']} never reached it; it is flagged incomplete "
            "in trials.csv and left out of the summary and the tests."
        )
    return out


def analyze(
    lake: str | Path,
    out: str | Path,
    *,
    participants: Iterable[str] | None = None,
    sessions: Iterable[str] | None = None,
    pooled: bool = True,
    repeated: bool = True,
    figures: bool = True,
) -> Analysis:
    """Run the analysis of ``lake`` and write it to ``out`` (see the module docstring)."""
    lake, out = Path(lake), Path(out)
    con = connect(lake)
    every = trial_metrics(con, participants=participants, sessions=sessions)
    if every.is_empty():
        raise AnalysisError(f"{lake}: no finished trials" + (" for the participants/sessions given" if participants or sessions else ""))
    trials = every.filter(~pl.col("incomplete"))  # a partial record is no trial's measure
    if trials.is_empty():
        raise AnalysisError(f"{lake}: every finished trial overlaps a loss in the lake (trial_gaps); none is whole")
    results = metric_tests(trials, pooled=pooled, repeated=repeated)
    summary = per_condition(trials)
    keep = set(trials["session"].to_list())
    tlx = questionnaires.tlx(con).filter(pl.col("session").is_in(list(keep)))
    likert = questionnaires.likert(con).filter(pl.col("session").is_in(list(keep)))
    rankings = questionnaires.rankings(con).filter(pl.col("session").is_in(list(keep)))
    qtests = [r for r in _questionnaire_tests(tlx, likert) if (pooled and r.unit == "trials") or (repeated and r.unit == "participants")]
    results += qtests
    analysis = Analysis(trials, results, summary, tlx, likert, rankings, checks=_checks(con, trials) + _incomplete(every))
    out.mkdir(parents=True, exist_ok=True)
    (out / "figures").mkdir(exist_ok=True)

    def write_csv(frame: pl.DataFrame, name: str) -> None:
        frame.write_csv(out / name)
        analysis.files.append(out / name)

    write_csv(trials_csv_frame(every), "trials.csv")
    write_csv(results_frame(results), "stats.csv")
    write_csv(summary, "summary.csv")
    for frame, name in ((tlx, "tlx.csv"), (likert, "likert.csv"), (rankings, "rankings.csv")):
        if frame.height:
            write_csv(frame, name)
    figs: dict[str, Path] = {}
    if figures:
        figs["performance"] = plots.performance_figure(trials, results, out / "figures" / "performance.png")
        if trials.filter(pl.col("condition").is_in(["filter", "corrective"])).height:
            figs["interventions"] = plots.interventions_figure(trials, results, out / "figures" / "interventions.png")
        if tlx.drop_nulls("raw_tlx").height:
            tlx_test = next((r for r in qtests if r.metric == "nasa_tlx_raw" and r.test == POOLED), None)
            figs["tlx"] = plots.tlx_figure(tlx, tlx_test, out / "figures" / "tlx.png")
        if likert.drop_nulls("score").height:
            figs["likert"] = plots.likert_figure(questionnaires.likert_summary(likert), out / "figures" / "likert.png")
        analysis.files += figs.values()
    report = out / "report.md"
    report.write_text(_markdown(lake, analysis, figs), encoding="utf-8")
    analysis.files.append(report)
    return analysis


def _markdown(lake: Path, a: Analysis, figs: dict[str, Path]) -> str:
    t = a.trials
    counts = (
        t.group_by("participant", "condition")
        .len()
        .pivot(on="condition", index="participant", values="len")
        .sort("participant")
        .select("participant", *[c for c in CONDITIONS if c in t["condition"].unique().to_list()])
    )
    lines = [
        "# Analysis report",
        "",
        f"Lake `{lake}`; {t.height} finished trials of {t['participant'].n_unique()} participant(s) in {t['session'].n_unique()} session(s). "
        f"teleassist {__version__}, {_dt.datetime.now(_dt.UTC).isoformat(timespec='seconds')}.",
        "",
        "## Trials per participant and condition",
        "",
        markdown_table(counts),
        "",
    ]
    if a.checks:
        lines += ["Data checks:", "", *[f"- {c}" for c in a.checks], ""]
    lines += [
        "## Objective performance by condition",
        "",
        "Mean ± sd over trials pooled across participants; mode switches over successful trials only.",
        "",
        markdown_table(condition_table(a.summary, a.results)),
        "",
        "## Statistical tests",
        "",
        "`kruskal-conover`: Kruskal-Wallis on trials pooled across participants, Conover's pairwise test with Holm's correction "
        "(as in the paper). `friedman-conover`: the repeated-measures option, Friedman's test on per-participant means with "
        "Conover's blocked pairwise test, Holm (`wilcoxon` when only two conditions apply). Marks: * p < .05, ** p < .01, *** p < .001.",
        "",
        markdown_table(tests_table(a.results)),
        "",
    ]
    for key, title in (
        ("performance", "Figure 6 style: objective performance"),
        ("interventions", "Interventions in the assisted conditions"),
    ):
        if key in figs:
            lines += [f"### {title}", "", f"![{title}](figures/{figs[key].name})", ""]
    lines += ["## Questionnaires", ""]
    if not (a.tlx.height or a.likert.height or a.rankings.height):
        lines += ["The lake has no questionnaire responses for these sessions.", ""]
    if a.tlx.height:
        blanks = a.tlx.filter(pl.col("blanks") > 0).height
        lines += ["### NASA-TLX", "", markdown_table(questionnaires.tlx_summary(a.tlx)), ""]
        if blanks:
            lines += [
                f"{blanks} response(s) have blank subscales; they are flagged in `tlx.csv` and not scored (the study's blank-as-0 score is in `raw_tlx_blank_as_zero`).",
                "",
            ]
        if "tlx" in figs:
            lines += ["![NASA-TLX](figures/tlx.png)", ""]
    if a.likert.height:
        lines += [
            "### Likert statements (+3 strongly agree … −3 strongly disagree)",
            "",
            markdown_table(questionnaires.likert_summary(a.likert)),
            "",
        ]
        if "likert" in figs:
            lines += ["![Likert](figures/likert.png)", ""]
    if a.rankings.height:
        lines += ["### Post-session rankings (1 = first)", "", markdown_table(questionnaires.ranking_summary(a.rankings)), ""]
    lines += [
        "## Definitions",
        "",
        "- time: end marker − start marker, capped at the trial's limit (50 s); success: final Manhattan distance to the goal ≤ 0.1 within the limit.",
        "- final distance: Manhattan distance from the last robot state of the trial to the goal, world units.",
        "- mode switches: mode changes between consecutive robot states of the trial; compared over successful trials, against the optimal plan's switches.",
        "- interventions (samples): decisions that filtered or corrected; (events): rising edges of that signal over the trial's measured actions.",
        "",
        "Files: " + ", ".join(f"`{p.name}`" for p in a.files if p.suffix == ".csv") + ".",
        "",
    ]
    return "\n".join(lines)
