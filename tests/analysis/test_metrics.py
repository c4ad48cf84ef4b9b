"""The per-trial metrics on small hand-built lakes: capped time, distance, success, mode switches, rising-edge interventions."""

from __future__ import annotations

from pathlib import Path

import polars as pl
import pytest
from lake_builder import TRIAL, LakeBuilder, close

from teleassist.analysis.frames import scan, view
from teleassist.analysis.metrics import COLUMNS, trial_metrics
from teleassist.analysis.stats import METRICS, pooled_test
from teleassist.analysis.views import STREAM_VIEWS, connect, views
from teleassist.errors import UsageError
from teleassist.schemas import RobotState, Stream
from teleassist.task.trial import make_trial


def metrics(root: Path) -> dict[str, dict]:
    return {r["trial_id"]: r for r in trial_metrics(connect(root)).to_dicts()}


def test_time_is_capped_at_the_limit_and_success_needs_both_goal_and_time(tmp_path: Path) -> None:
    b = LakeBuilder(tmp_path)
    b.trial("s1", "fast", participant="P1", condition="none", start_s=0, end_s=30.5)
    b.trial("s1", "late", participant="P1", condition="none", start_s=100, end_s=155.0)  # at the goal, but after 55 s
    b.trial("s1", "short", participant="P1", condition="none", start_s=200, end_s=250.0, final=(10.0, 15.0))
    tight = make_trial(turns=3, time_limit_s=20.0).to_json()
    b.trial("s1", "tight", participant="P1", condition="none", start_s=300, end_s=325.0, config=tight)
    m = metrics(b.write())
    assert close(m["fast"]["time_s"], 30.5) and m["fast"]["success"] and close(m["fast"]["final_distance"], 0.0)
    assert close(m["late"]["time_s"], 50.0) and close(m["late"]["duration_s"], 55.0) and not m["late"]["success"]
    assert close(m["short"]["final_distance"], 2.5) and not m["short"]["success"]
    assert close(m["tight"]["time_s"], 20.0) and m["tight"]["time_limit_s"] == 20.0 and not m["tight"]["success"]


def test_final_distance_is_the_last_state_inside_the_window(tmp_path: Path) -> None:
    b = LakeBuilder(tmp_path)
    b.trial("s1", "t1", participant="P1", condition="none", start_s=0, end_s=20, final=(9.0, 15.0))
    b.add("s1", RobotState(trial_id="", x=7.5, y=15.0, theta=0.0, mode="x"), 21 * 10**9)  # after the end marker: not the trial's
    b.trial("s2", "t1", participant="P2", condition="none", start_s=0, end_s=20)  # same id, other session
    m = trial_metrics(connect(b.write())).to_dicts()
    by_session = {r["session"]: r for r in m}
    assert close(by_session["s1"]["final_distance"], 1.5)
    assert close(by_session["s2"]["final_distance"], 0.0)


def test_mode_switches_count_changes_and_are_compared_against_the_optimum(tmp_path: Path) -> None:
    b = LakeBuilder(tmp_path)
    b.trial("s1", "ok", participant="P1", condition="none", start_s=0, end_s=30, modes="yxyxtxy")
    b.trial("s1", "fail", participant="P1", condition="none", start_s=100, end_s=160, final=(20.0, 5.0), modes="yxtytxyxtyx")
    m = metrics(b.write())
    assert m["ok"]["mode_switches"] == 6 and m["ok"]["optimal_mode_switches"] == 5 and m["ok"]["excess_mode_switches"] == 1
    assert m["fail"]["mode_switches"] == 10 and not m["fail"]["success"]


def test_mode_switch_statistics_use_successful_trials_only(tmp_path: Path) -> None:
    b = LakeBuilder(tmp_path)
    for k in range(4):
        b.trial("s1", f"n{k}", participant="P1", condition="none", start_s=100 * k, end_s=100 * k + 40, modes="yx" * (4 + k))
        b.trial("s1", f"c{k}", participant="P1", condition="corrective", start_s=1000 + 100 * k, end_s=1000 + 100 * k + 30, modes="yxyxyx")
    b.trial("s1", "n-fail", participant="P1", condition="none", start_s=5000, end_s=5060, final=(20.0, 5.0), modes="yx" * 20)
    trials = trial_metrics(connect(b.write()))
    spec = next(s for s in METRICS if s.name == "mode_switches")
    result = pooled_test(trials, spec)
    assert result.n == {"none": 4, "filter": 0, "corrective": 4}
    assert trials.filter(pl.col("trial_id") == "n-fail")["mode_switches"].item() == 39


def test_interventions_are_counted_as_samples_and_as_rising_edges(tmp_path: Path) -> None:
    b = LakeBuilder(tmp_path)
    b.trial("s1", "t1", participant="P1", condition="filter", start_s=0, end_s=10)
    # runs of intervened samples: FF, F (closed by a no-command sample), F (after the end of a blow), FF
    b.signal("s1", 1.0, "PFFP.F.F|FFP|")
    b.trial("s1", "t2", participant="P1", condition="corrective", start_s=20, end_s=30)
    b.signal("s1", 21.0, "CCCC|PC")
    m = metrics(b.write())
    assert m["t1"]["interventions_samples"] == 6 and m["t1"]["filtered"] == 6
    assert m["t1"]["interventions_events"] == 4
    assert m["t2"]["interventions_samples"] == 5 and m["t2"]["corrected"] == 5
    assert m["t2"]["interventions_events"] == 2
    assert m["t1"]["decisions"] == 9 and m["t1"]["measured_commands"] == 9


def test_a_decision_no_measured_action_explains_still_counts(tmp_path: Path) -> None:
    from teleassist.schemas import AssistanceDecision

    b = LakeBuilder(tmp_path)
    b.trial("s1", "t1", participant="P1", condition="filter", start_s=0, end_s=10)
    for k, outcome in enumerate(("filtered", "filtered", "passed", "filtered")):
        b.add(
            "s1",
            AssistanceDecision(interface="snp", policy="filter", epsilon=0.9, measured="Hard Puff", outcome=outcome, output=""),
            (2 + k) * 10**9,
            name="snp",
        )
    m = metrics(b.write())
    assert m["t1"]["interventions_samples"] == 3 and m["t1"]["interventions_events"] == 2


def test_messages_outside_every_trial_are_ignored_and_unfinished_trials_left_out(tmp_path: Path) -> None:
    from teleassist.schemas import TrialEvent

    b = LakeBuilder(tmp_path)
    b.signal("s1", 0.5, "FFFF")  # before any trial
    b.trial("s1", "t1", participant="P1", condition="filter", start_s=1, end_s=10)
    b.signal("s1", 11.0, "FF")  # between trials
    b.add("s1", TrialEvent(kind="start", trial_id="open", participant="P1", condition="filter", config=TRIAL.to_json()), 20 * 10**9)
    b.signal("s1", 21.0, "FF")
    m = metrics(b.write())
    assert set(m) == {"t1"} and m["t1"]["interventions_samples"] == 0


def test_every_stream_has_a_view_even_when_the_lake_lacks_it(tmp_path: Path) -> None:
    b = LakeBuilder(tmp_path)
    b.trial("s1", "t1", participant="P1", condition="none", start_s=0, end_s=10)
    con = connect(b.write())
    names = set(views(con))
    assert set(STREAM_VIEWS.values()) <= names and {"sessions", "trials", "trial_metrics", "trial_states"} <= names
    assert con.sql("select count(*) from decisions").fetchall() == [(0,)]
    assert "session" in con.sql("select * from decisions").columns
    assert trial_metrics(con).select(COLUMNS).height == 1


def test_old_and_new_files_query_together(tmp_path: Path) -> None:
    """A file written before a field existed (here: without ``label``) reads alongside newer ones."""
    b = LakeBuilder(tmp_path)
    b.trial("old", "t1", participant="P1", condition="filter", start_s=0, end_s=10)
    b.signal("old", 1.0, "FFP")
    b.write(drop={Stream.MEASURED: "label"})
    b.trial("new", "t1", participant="P2", condition="filter", start_s=0, end_s=10)
    b.signal("new", 1.0, "FFP")
    con = connect(b.write())
    rows = con.sql("select session, count(*), count(label) from measured_actions group by session order by session").fetchall()
    assert rows == [("new", 3, 3), ("old", 3, 0)]
    assert sorted(trial_metrics(con)["interventions_events"].to_list()) == [1, 1]
    polars = scan(tmp_path, Stream.MEASURED).group_by("session").agg(pl.len(), pl.col("label").count()).sort("session").collect().rows()
    assert polars == [("new", 3, 3), ("old", 3, 0)]
    assert scan(tmp_path, Stream.PROBE).collect().height == 0 and "session" in scan(tmp_path, Stream.PROBE).collect_schema()
    assert view(con, "trial_metrics").height == 2
    with pytest.raises(UsageError, match="no view 'nope'"):
        view(con, "nope")


def test_numeric_looking_session_ids_stay_text(tmp_path: Path) -> None:
    b = LakeBuilder(tmp_path)
    b.trial("007", "t1", participant="007", condition="none", start_s=0, end_s=10)
    m = trial_metrics(connect(b.write()))
    assert m["session"].to_list() == ["007"] and m["participant"].to_list() == ["007"]


def test_connect_refuses_a_missing_lake(tmp_path: Path) -> None:
    with pytest.raises(UsageError, match="not a lake folder"):
        connect(tmp_path / "nope")
