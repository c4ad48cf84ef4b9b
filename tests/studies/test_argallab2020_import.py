"""`teleassist import argallab-2020`: a hand-written study folder, then the real fixture pack cross-checked against its raw CSVs."""

from __future__ import annotations

import csv
import gzip
import hashlib
import io
import json
from collections import Counter
from dataclasses import replace
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from teleassist.analysis.metrics import trial_metrics
from teleassist.analysis.views import connect
from teleassist.cli import main
from teleassist.errors import TeleassistError
from teleassist.lake import layout
from teleassist.lake.arrow import from_table
from teleassist.model.errors import DataError
from teleassist.schemas import Stream
from teleassist.studies.argallab2020 import fixture_pack
from teleassist.studies.argallab2020.importer import EPOCH_NS, GAP_NS, import_argallab2020
from teleassist.studies.argallab2020.trials import BASE_COLUMNS, INFERENCE_COLUMNS

HEADER = list(BASE_COLUMNS[:14]) + list(INFERENCE_COLUMNS) + list(BASE_COLUMNS[14:])
CONFIG = {  # the fixture README's example configuration (trial 13, run under corrective assistance)
    "trial": 13,
    "env_params": {
        "r_to_g_relative_orientation": {"enum": "RGOrient", "name": "TOP_LEFT", "value": 1},
        "num_turns": 3,
        "start_direction": {"enum": "StartDirection", "name": "Y", "value": 1},
        "assistance_type": 1,
        "robot_position": [22.5, 5.0],
        "robot_orientation": 0.0,
        "goal_position": [7.5, 15.0],
        "goal_orientation": 1.5707963267948966,
        "start_mode": "x",
        "location_of_turn": 1,
    },
}


def state(t: float, x: float, y: float, mode: str, loc: str = "p0") -> dict[str, str]:
    return {
        "time": str(t),
        "robot_continuous_position": f"[{x}, {y}]",
        "robot_continuous_orientation": "0.0",
        "robot_linear_velocity": "[0.0, 0.0]",
        "robot_angular_velocity": "0.0",
        "discrete_location": loc,
        "discrete_orientation": "0.0",
        "robot_state_mode": mode,
    }


def after(t: float, label: str, p: float) -> dict[str, str]:
    return {"time": str(t), "sip_puff_frame_id": label, "sip_puff_axes": f"[{p}]", "sip_puff_buttons": "[0, 0, 0, 0]"}


def before(t: float, label: str) -> dict[str, str]:
    return {"time": str(t), "sip_puff_before_frame_id": label}


def inference(t: float, a: str, intended: str, h: float, corrected: str, changed: bool) -> dict[str, str]:
    return {
        "time": str(t),
        "optimal_a": a,
        "u_intended": intended,
        "normalized_h": str(h),
        "u_corrected": corrected,
        "is_corrected_or_filtered": str(changed),
        "is_u_intended_equals_um": str(not changed),
    }


ASSISTED = [
    {"time": "0.0", "trial_marker": "start"},
    state(0.01, 22.5, 5.0, "x"),
    before(0.10, "Zero Band"),
    after(0.101, "Zero Band", -0.001),
    before(0.11, "Hard Puff"),
    inference(0.112, "move_p", "Soft Puff", 0.4, "Soft Puff", True),
    after(0.113, "Soft Puff", -0.6),
    before(0.12, "Soft Puff"),
    inference(0.122, "move_p", "Soft Puff", 0.2, "Soft Puff", False),
    after(0.123, "Soft Puff", -0.2),
    state(0.13, 22.0, 5.0, "x"),
    after(0.14, "input stopped", -0.0),
    state(0.15, 7.5, 15.0, "y", "p4"),
    before(0.20, "Soft Puff"),
    after(0.202, "Zero Band", -0.1),  # at the goal: no inference, no command
    before(0.25, "Soft Sip"),  # its output was never recorded
    {"time": "0.6", "trial_marker": "end"},
]
PLAIN = [
    {"time": "0.0", "trial_marker": "start"},
    state(0.01, 22.5, 5.0, "x"),
    before(0.10, "Soft Sip"),
    after(0.101, "Soft Sip", 0.1),
    after(0.2, "input stopped", -0.0),
    state(1.0, 20.0, 5.0, "y"),
    state(2.0, 20.0, 5.0, "t"),
    {"time": "55.01", "trial_marker": "end"},
]


def write_log(path: Path, rows: list[dict[str, str]], *, assisted: bool) -> None:
    header = HEADER if assisted else list(BASE_COLUMNS)
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=header, restval="", lineterminator="\n")
    w.writeheader()
    w.writerows(rows)
    data = buf.getvalue().encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(gzip.compress(data) if path.suffix == ".gz" else data)


@pytest.fixture
def src(tmp_path: Path) -> Path:
    root = tmp_path / "study"
    write_log(root / "trials" / "S1" / "S1_corrective_assistance_0_13.csv", ASSISTED, assisted=True)
    write_log(root / "trials" / "S1" / "S1_no_assistance_1_13.csv.gz", PLAIN, assisted=False)
    (root / "trial_configs").mkdir()
    (root / "trial_configs" / "13.json").write_text(json.dumps(CONFIG))
    return root


def read(lake: Path, stream: Stream, session: str = "argallab2020-S1") -> list:
    (path,) = layout.parts(lake, stream, session)
    return list(from_table(pq.read_table(path)))


def digests(lake: Path) -> dict[str, str]:
    return {str(p.relative_to(lake)): hashlib.sha256(p.read_bytes()).hexdigest() for p in layout.parts(lake)}


def test_a_study_folder_becomes_linked_messages_of_the_live_streams(src: Path, tmp_path: Path) -> None:
    lake = tmp_path / "lake"
    report = import_argallab2020(src, lake, processes=1)
    (s,) = report.subjects
    assert s.session == "argallab2020-S1" and s.trials == 2 and s.decisions == 2 and s.decisions_matched is None
    assert any("models" in m for m in report.missing) and any("calibration" in m for m in report.missing)
    assert any("was made for corrective" in n for n in s.notes)  # the no-assistance file reuses config 13
    assert s.unpaired_samples == 1 and s.unpaired_commands == 0

    measured = [m for m in read(lake, Stream.MEASURED) if m.t_ns < EPOCH_NS + 2 * 10**9]
    assert [(m.label, m.action, m.event_id, m.end) for m in measured] == [
        ("Zero Band", "", 1, False),
        ("Hard Puff", "Hard Puff", 1, False),
        ("Soft Puff", "Soft Puff", 1, False),
        ("input stopped", "", 1, True),
        ("Soft Puff", "Soft Puff", 2, False),
        ("Soft Sip", "Soft Sip", 2, False),
    ]
    start = EPOCH_NS + 10**9  # no calibration and no model: the first trial starts 1 s after the session
    assert measured[1].t_ns == start + 110_000_000 and measured[1].origin_ns == measured[1].t_ns and measured[1].magnitude == 0.6
    assert measured[5].magnitude == 0.0  # never paired: its pressure is unknown
    decisions = read(lake, Stream.DECISION)
    assert [(d.outcome, d.output, d.measured, d.origin_ns, d.event_id) for d in decisions] == [
        ("corrected", "Soft Puff", "Hard Puff", measured[1].t_ns, 1),
        ("passed", "Soft Puff", "Soft Puff", measured[2].t_ns, 1),
    ]
    inferences = read(lake, Stream.INFERENCE)
    assert (
        inferences[0].inferred == "Soft Puff"
        and inferences[0].entropy == 0.4
        and inferences[0].posterior == []
        and inferences[0].optimal_action == "move_p"
    )
    commands = [c for c in read(lake, Stream.COMMAND) if c.t_ns < start + 10**9]
    assert [(c.action, c.outcome, c.end, c.origin_ns) for c in commands] == [
        ("", "passed", False, measured[0].t_ns),
        ("Soft Puff", "corrected", False, measured[1].t_ns),
        ("Soft Puff", "passed", False, measured[2].t_ns),
        ("", "passed", True, measured[3].t_ns),
        ("", "filtered", False, measured[4].t_ns),
    ]
    raw = read(lake, Stream.RAW)
    assert [r.pressure for r in raw[:4]] == [-0.001, -0.6, -0.2, -0.1] and all(r.buttons == [] for r in raw)

    events = read(lake, Stream.TRIAL)
    assert [(e.kind, e.trial_id) for e in events] == [
        ("start", "S1-corrective-0-13"),
        ("success", "S1-corrective-0-13"),
        ("end", "S1-corrective-0-13"),
        ("start", "S1-none-1-13"),
        ("timeout", "S1-none-1-13"),
        ("end", "S1-none-1-13"),
    ]
    end = events[2]
    assert (end.participant, end.condition, end.block, end.trial) == ("S1", "corrective", 0, 13)
    assert end.success and end.time_s == 0.6 and end.final_distance == 0.0 and end.mode_switches == 1
    assert json.loads(end.config)["goal"] == [7.5, 15.0] and end.t_ns == start + 600_000_000
    assert events[3].t_ns == events[2].t_ns + GAP_NS  # trials back to back, GAP_NS apart
    controls = read(lake, Stream.CONTROL)
    assert [(c.policy, c.trial_id) for c in controls] == [("corrective", "S1-corrective-0-13"), ("none", "S1-none-1-13")]
    assert [e.kind for e in read(lake, Stream.SESSION)] == ["start", "end"]
    for stream in (Stream.MEASURED, Stream.COMMAND, Stream.STATE):
        msgs = read(lake, stream)
        assert [m.seq for m in msgs] == list(range(len(msgs))) and [m.t_ns for m in msgs] == sorted(m.t_ns for m in msgs)

    rows = {r["trial_id"]: r for r in trial_metrics(connect(lake)).to_dicts()}
    assert rows["S1-corrective-0-13"]["success"] and rows["S1-corrective-0-13"]["interventions_samples"] == 1
    assert rows["S1-none-1-13"]["time_s"] == 50.0 and not rows["S1-none-1-13"]["success"] and rows["S1-none-1-13"]["mode_switches"] == 2


def test_import_is_idempotent_refusing_replacing_or_skipping(src: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    lake = tmp_path / "lake"
    argv = ["import", "argallab-2020", str(src), "--lake", str(lake), "--jobs", "1"]
    assert main(argv) == 0
    assert "argallab2020-S1: imported, 2 trials" in capsys.readouterr().out
    first = digests(lake)
    assert main(argv) == 1
    assert "already in the lake" in capsys.readouterr().err
    assert digests(lake) == first
    stale = layout.partition_dir(lake, Stream.MEASURED, "argallab2020-S1") / layout.part_name(1, "argallab2020", 7)
    stale.write_bytes(next(iter(layout.parts(lake, Stream.MEASURED))).read_bytes())
    assert main([*argv, "--replace"]) == 0
    assert "replaced" in capsys.readouterr().out
    assert digests(lake) == first and not stale.exists()
    assert main([*argv, "--skip-existing"]) == 0
    assert "already in the lake, skipped" in capsys.readouterr().out
    assert main([*argv, "--replace", "--skip-existing"]) == 2


def test_missing_or_empty_sources_are_clear_errors(tmp_path: Path) -> None:
    with pytest.raises(DataError, match="not a folder"):
        import_argallab2020(tmp_path / "nope", tmp_path / "lake")
    (tmp_path / "empty").mkdir()
    with pytest.raises(DataError, match="nothing to import"):
        import_argallab2020(tmp_path / "empty", tmp_path / "lake")


@pytest.mark.parametrize(
    "column, value, message",
    [
        (
            "robot_continuous_position",
            "[22.5]",
            r"S1_corrective_assistance_0_13.csv:3: robot_continuous_position '\[22.5\]' is not a list of 2",
        ),
        (
            "robot_continuous_orientation",
            "nan",
            r"S1_corrective_assistance_0_13.csv:3: robot_continuous_orientation 'nan' is not a finite number",
        ),
    ],
)
def test_a_malformed_log_names_the_file_and_line(src: Path, tmp_path: Path, column: str, value: str, message: str) -> None:
    bad = [dict(r) for r in ASSISTED]
    bad[1][column] = value
    write_log(src / "trials" / "S1" / "S1_corrective_assistance_0_13.csv", bad, assisted=True)
    with pytest.raises(TeleassistError, match=message):
        import_argallab2020(src, tmp_path / "lake", processes=1)
    assert not list(layout.parts(tmp_path / "lake"))


# --- the real study data ------------------------------------------------------

PACK = fixture_pack()
needs_pack = pytest.mark.skipif(PACK is None, reason="argallab-2020 fixture pack not found (set TELEASSIST_ARGALLAB_2020)")


@pytest.fixture(scope="module")
def pack_lake(tmp_path_factory: pytest.TempPathFactory) -> Path:
    if PACK is None:
        pytest.skip("argallab-2020 fixture pack not found")
    lake = tmp_path_factory.mktemp("pack") / "lake"
    assert main(["import", "argallab-2020", str(PACK), "--lake", str(lake)]) == 0
    return lake


def raw_trials(pack: Path) -> dict[tuple[str, str, int, int], dict]:
    """Every trial computed straight from the CSVs with the csv module (independently of the importer and the views)."""
    goals = {int(p.stem): json.loads(p.read_text())["env_params"]["goal_position"] for p in (pack / "trial_configs").glob("[0-9]*.json")}
    out = {}
    for path in sorted((pack / "trials").glob("*/*.csv.gz")):
        subject, condition, _, block, trial = path.name.removesuffix(".csv.gz").split("_")
        with gzip.open(path, "rt", newline="") as f:
            rows = list(csv.DictReader(f))
        end = next(float(r["time"]) for r in reversed(rows) if r["trial_marker"] == "end")
        x, y = json.loads([r for r in rows if r["robot_continuous_position"]][-1]["robot_continuous_position"])
        gx, gy = goals[int(trial)]
        distance = abs(x - gx) + abs(y - gy)
        out[(subject, {"no": "none"}.get(condition, condition), int(block), int(trial))] = {
            "time_s": min(end, 50.0),
            "success": distance <= 0.1 and end <= 50.0,
            "final_distance": distance,
            "mode_switches": sum(r["mode_frame_id"] == "user" for r in rows),
            "measured": sum(bool(r["sip_puff_before_frame_id"]) for r in rows),
            "inferences": sum(bool(r.get("optimal_a")) for r in rows),
        }
    return out


@needs_pack
@pytest.mark.fixtures
@pytest.mark.slow
def test_the_fixture_pack_imports_with_every_trial_and_outcome(pack_lake: Path) -> None:
    assert PACK is not None
    con = connect(pack_lake)
    metrics = trial_metrics(con)
    counts = Counter(zip(metrics["participant"], metrics["condition"]))
    assert set(metrics["participant"]) == {"002", "003", "004"}
    assert all(n == 12 for n in counts.values()) and len(counts) == 9 and metrics.height == 108
    expected = raw_trials(PACK)
    measured = dict(con.sql('select trial_id, count(*) from trial_measured where not "end" group by trial_id').fetchall())
    decisions = dict(con.sql("select trial_id, count(*) from trial_decisions group by trial_id").fetchall())
    for r in metrics.to_dicts():
        e = expected[(r["participant"], r["condition"], r["block"], r["trial"])]
        assert r["success"] == e["success"] and r["mode_switches"] == e["mode_switches"], r["trial_id"]
        assert abs(r["time_s"] - e["time_s"]) < 1e-6 and abs(r["final_distance"] - e["final_distance"]) < 1e-9, r["trial_id"]
        assert measured.get(r["trial_id"], 0) == e["measured"] and decisions.get(r["trial_id"], 0) == e["inferences"], r["trial_id"]
    sessions = con.sql("select participant, trials from sessions order by participant").fetchall()
    assert sessions == [("002", 36), ("003", 36), ("004", 36)]
    for path in layout.parts(pack_lake, session="argallab2020-003"):  # imported messages pass the bounds (msgspec.convert validates)
        table = pq.read_table(path)
        sample = [table.slice(0, 2000), table.slice(max(0, table.num_rows - 2000))]
        assert all(sum(1 for _ in from_table(t)) == t.num_rows for t in sample)


@needs_pack
@pytest.mark.fixtures
@pytest.mark.slow
def test_imported_calibration_and_models_round_trip(pack_lake: Path) -> None:
    from teleassist.model.fitting import FitOptions, fit_distortion, fit_internal_model, trials_from_messages
    from teleassist.model.user_model import UserModel
    from teleassist.model.vocabulary import SNP_POINT_ROBOT
    from teleassist.studies.argallab2020.calibration import read_calibration
    from teleassist.studies.argallab2020.models import read_study_model

    assert PACK is not None
    for subject in ("002", "003"):
        internal, distortion = trials_from_messages(read(pack_lake, Stream.CALIBRATION, f"argallab2020-{subject}"))
        recording = read_calibration(PACK / "calibration" / subject)
        assert len(internal) == 72 and len(distortion) == len(recording.distortion)
        # the calibration messages carry labels and blow ids, not pressures: per-blow counting then takes a blow's most frequent label
        unweighed = [replace(t, magnitudes=()) for t in recording.distortion]
        for options in (FitOptions(), FitOptions(counting="per-blow")):
            ours = (
                fit_internal_model(internal, SNP_POINT_ROBOT, options)[0],
                fit_distortion(distortion, SNP_POINT_ROBOT.interface, options)[0],
            )
            theirs = (
                fit_internal_model(recording.internal, SNP_POINT_ROBOT, options)[0],
                fit_distortion(unweighed, SNP_POINT_ROBOT.interface, options)[0],
            )
            assert np.array_equal(ours[0], theirs[0]) and np.array_equal(ours[1], theirs[1])
    assert not list(layout.parts(pack_lake, Stream.CALIBRATION, "argallab2020-004"))
    for subject in ("002", "003", "004"):
        (announcement,) = read(pack_lake, Stream.MODEL, f"argallab2020-{subject}")
        model = UserModel.from_json(announcement.model_json)
        study = read_study_model(PACK / "models" / f"{subject}.json")
        assert np.array_equal(model.p_ui_given_a, study.p_ui_given_a) and np.array_equal(model.p_um_given_ui, study.p_um_given_ui)
        assert hashlib.sha256(announcement.model_json.encode()).hexdigest() == announcement.digest
        assert model.metadata.fitted_at == "" and model.metadata.source["file"] == f"models/{subject}.json"


@needs_pack
@pytest.mark.fixtures
@pytest.mark.slow
def test_analyze_reproduces_the_study_on_the_imported_pack(pack_lake: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "out"
    assert main(["analyze", "--lake", str(pack_lake), "--out", str(out)]) == 0
    assert "108 trials of 3 participant(s)" in capsys.readouterr().out
    with open(out / "summary.csv", newline="") as f:
        summary = {r["condition"]: r for r in csv.DictReader(f)}
    assert float(summary["corrective"]["success_pct"]) == 100.0
    assert float(summary["corrective"]["time_mean"]) < float(summary["none"]["time_mean"])
    assert float(summary["filter"]["mode_switches_max"]) == float(summary["corrective"]["mode_switches_max"]) == 5
    with open(out / "stats.csv", newline="") as f:
        stats = {(r["metric"], r["test"]): r for r in csv.DictReader(f)}
    time = stats[("time_s", "kruskal-conover")]
    assert float(time["p"]) < 0.001 and float(time["p_none_corrective"]) < 0.001 and float(time["p_filter_corrective"]) < 0.001
    assert float(stats[("mode_switches", "kruskal-conover")]["p_none_filter"]) < 0.001
    assert (out / "figures" / "performance.png").stat().st_size > 10_000
