"""`teleassist analyze` end to end on a hand-built lake, and `teleassist sql`; every user-given value is a bound parameter."""

from __future__ import annotations

import csv
import io
import json
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest
from lake_builder import LakeBuilder
from test_questionnaires import ITEMS, PAIRS, weights_answers

from teleassist.analysis.metrics import trial_metrics
from teleassist.analysis.views import connect, views
from teleassist.cli import main
from teleassist.lake import layout
from teleassist.lake.tables import GAPS, GAPS_SCHEMA, partition, table

HOSTILE = "P1' OR '1'='1"
DROPPER = "x'); drop view trials; --"
PNG = b"\x89PNG\r\n\x1a\n"


def study_lake(root: Path) -> Path:
    """Three participants × three conditions × four trials, interventions in the assisted ones, and questionnaires."""
    b = LakeBuilder(root)
    t = 0.0
    for p, participant in enumerate(("P1", "P2", DROPPER)):
        session = f"s{p}"
        b.session(session, participant, t)
        for c, condition in enumerate(("none", "filter", "corrective")):
            for k in range(4):
                t += 100
                duration = {"none": 45, "filter": 42, "corrective": 30}[condition] + k + p
                ok = condition == "corrective" or k % 2 == 0
                modes = "yx" * (6 - 2 * c + k % 2) if condition == "none" else "yxyxyx"
                b.trial(
                    session,
                    f"{condition}-{k}",
                    participant=participant,
                    condition=condition,
                    block=k // 2,
                    index=10 * c + k,
                    start_s=t,
                    end_s=t + duration,
                    final=(7.5, 15.0) if ok else (15.0, 10.0),
                    modes=modes,
                )
                if condition != "none":
                    b.signal(
                        session, t + 1, ("F" if condition == "filter" else "C") * (3 + k) + "P|" + "FP" * (2 - c + 1), policy=condition
                    )
            b.questionnaire(
                session,
                t + 60,
                participant=participant,
                instrument="nasa_tlx",
                block=c,
                condition=condition,
                items=ITEMS,
                values=[70.0 - 15 * c + p] * 5 + ([None] if (p, c) == (1, 0) else [40.0]),
            )
        b.questionnaire(
            session, t + 70, participant=participant, instrument="nasa_tlx_weights", block=-1, items=PAIRS, answers=weights_answers(ITEMS)
        )
        b.questionnaire(
            session,
            t + 80,
            participant=participant,
            instrument="likert",
            block=-1,
            condition="corrective",
            items=["helpful", "easy"],
            values=[7.0, 6.0],
        )
        b.questionnaire(
            session,
            t + 81,
            participant=participant,
            instrument="likert",
            block=-1,
            condition="filter",
            items=["helpful", "easy"],
            values=[5.0, 3.0],
        )
        b.questionnaire(
            session, t + 90, participant=participant, instrument="ranking", items=["preference"], answers=["corrective>filter>none"]
        )
    return b.write()


def test_analyze_writes_the_tables_the_figures_and_the_report(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lake, out = study_lake(tmp_path / "lake"), tmp_path / "out"
    assert main(["analyze", "--lake", str(lake), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "| condition |" in printed and "36 trials of 3 participant(s)" in printed
    with open(out / "trials.csv", newline="") as f:
        trials = list(csv.DictReader(f))
    assert len(trials) == 36
    assert list(trials[0])[:10] == [
        "participant",
        "condition",
        "block",
        "trial",
        "time_s",
        "success",
        "final_distance",
        "mode_switches",
        "interventions_samples",
        "interventions_events",
    ]
    first = next(r for r in trials if r["participant"] == "P1" and r["condition"] == "filter" and r["trial"] == "10")
    assert first["interventions_samples"] == "5" and first["interventions_events"] == "3" and first["success"] == "true"
    with open(out / "stats.csv", newline="") as f:
        stats = list(csv.DictReader(f))
    tests = {(r["metric"], r["test"]) for r in stats}
    for metric in ("time_s", "final_distance", "success", "mode_switches", "interventions_samples", "interventions_events", "nasa_tlx_raw"):
        assert (metric, "kruskal-conover") in tests, metric
    assert ("time_s", "friedman-conover") in tests and ("interventions_events", "wilcoxon") in tests
    time = next(r for r in stats if r["metric"] == "time_s" and r["test"] == "kruskal-conover")
    assert float(time["p"]) < 0.001 and time["significance"] == "***" and float(time["p_none_corrective"]) < 0.05
    report = (out / "report.md").read_text()
    for name in ("performance.png", "interventions.png", "tlx.png", "likert.png"):
        assert (out / "figures" / name).read_bytes()[:8] == PNG
        assert f"figures/{name}" in report
    assert "blank subscales" in report and "### Post-session rankings" in report
    with open(out / "tlx.csv", newline="") as f:
        tlx = list(csv.DictReader(f))
    flagged = [r for r in tlx if r["blanks"] != "0"]
    assert len(flagged) == 1 and flagged[0]["raw_tlx"] == "" and flagged[0]["participant"] == "P2"


def test_filters_are_parameters_even_for_hostile_ids(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lake = study_lake(tmp_path / "lake")
    con = connect(lake)
    assert trial_metrics(con, participants=[HOSTILE]).height == 0
    assert trial_metrics(con, participants=[DROPPER])["participant"].unique().to_list() == [DROPPER]
    assert "trials" in views(con) and trial_metrics(con).height == 36
    assert main(["analyze", "--lake", str(lake), "--out", str(tmp_path / "o"), "--participant", HOSTILE]) == 1
    assert "no finished trials for the participants" in capsys.readouterr().err
    assert (
        main(["analyze", "--lake", str(lake), "--out", str(tmp_path / "o"), "--participant", DROPPER, "--no-figures", "--tests", "pooled"])
        == 0
    )
    with open(tmp_path / "o" / "trials.csv", newline="") as f:
        assert {r["participant"] for r in csv.DictReader(f)} == {DROPPER}


def test_sql_one_shot_binds_parameters(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lake = study_lake(tmp_path / "lake")
    q = "select participant, count(*) as n from trial_metrics where participant = $p group by participant"
    assert main(["sql", "--lake", str(lake), q, "--param", "p=P1", "--format", "json"]) == 0
    assert [json.loads(line) for line in capsys.readouterr().out.splitlines()] == [{"participant": "P1", "n": 12}]
    assert main(["sql", "--lake", str(lake), q, "-p", f"p={HOSTILE}", "--format", "csv"]) == 0
    assert capsys.readouterr().out.splitlines() == ["participant,n"]
    assert main(["sql", "--lake", str(lake), q, "-p", f"p={DROPPER}"]) == 0
    table = capsys.readouterr().out
    assert "(1 row)" in table and "12" in table
    assert main(["sql", "--lake", str(lake), "select count(*) as n from trials"]) == 0
    assert "36" in capsys.readouterr().out


def test_sql_errors_are_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lake = study_lake(tmp_path / "lake")
    assert main(["sql", "--lake", str(lake), "select * from no_such_view"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("teleassist: error: query failed: Catalog Error") and err.count("\n") == 1
    assert main(["sql", "--lake", str(lake), "select 1", "--param", "1x=3"]) == 2


def test_sql_reads_statements_and_dot_commands_from_stdin(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    lake = study_lake(tmp_path / "lake")
    script = ".tables\nselect count(*) as n\n  from sessions;\n.schema trial_metrics\nselect 'a' as x;\n"
    monkeypatch.setattr(sys, "stdin", io.StringIO(script))
    assert main(["sql", "--lake", str(lake), "--format", "markdown"]) == 0
    out = capsys.readouterr().out
    assert "trial_metrics\n" in out and "| n |\n|---|\n| 3 |" in out and "interventions_events" in out and "| a |" in out


def test_analyze_refuses_an_empty_lake(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    (tmp_path / "lake").mkdir()
    assert main(["analyze", "--lake", str(tmp_path / "lake"), "--out", str(tmp_path / "out")]) == 1
    assert "no finished trials" in capsys.readouterr().err


def test_a_trial_that_overlaps_a_loss_in_the_lake_is_flagged_and_left_out(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """A gap the logger recorded (messages it never got, in the window of one trial) flags that trial in trials.csv and the
    report, and keeps it out of the summary; a heartbeat gap alone, or one outside every trial, flags nothing."""
    lake, out = study_lake(tmp_path / "lake"), tmp_path / "out"
    s = 1_000_000_000
    # s0's trials: filter-1 runs from 600 s to 643 s (see study_lake); the gap is measured actions at 610-612 s
    gaps = [
        ("teleassist/s0/measured/snp", "measured", "adapter", 1, "gap", 41, 99, 57, 612 * s, 610 * s, 612 * s, 57),
        ("teleassist/s0/heartbeat/policy", "heartbeat", "policy", 1, "gap", 9, 20, 10, 120 * s, 101 * s, 120 * s, 10),
        ("teleassist/s0/state/simulator", "state", "simulator", 1, "gap", 5, 7, 1, 99 * s, 98 * s, 99 * s, 1),  # between trials
    ]
    path = partition(lake, GAPS, "s0") / "part-0000000000000000001-logger-000001.parquet"
    layout.write_atomic(path, lambda tmp: pq.write_table(table(GAPS_SCHEMA, gaps), tmp))
    assert main(["analyze", "--lake", str(lake), "--out", str(out)]) == 0
    capsys.readouterr()
    with open(out / "trials.csv", newline="") as f:
        trials = list(csv.DictReader(f))
    assert len(trials) == 36  # every trial is in trials.csv, flagged or not
    flagged = [(r["session"], r["trial_id"], r["missing_messages"], r["gap_streams"]) for r in trials if r["incomplete"] == "true"]
    assert flagged == [("s0", "filter-1", "57", "measured")]
    report = (out / "report.md").read_text()
    assert "trial filter-1 of session s0 (filter) overlaps a loss in the lake: 57 message(s) of measured" in report
    assert "35 finished trials" in report
    with open(out / "summary.csv", newline="") as f:
        summary = {r["condition"]: r for r in csv.DictReader(f)}
    assert summary["filter"]["trials"] == "11" and summary["none"]["trials"] == "12"
