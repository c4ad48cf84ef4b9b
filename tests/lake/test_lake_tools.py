"""`teleassist lake info|doctor|compact|export` on lakes built by the real landing code."""

from __future__ import annotations

import json
from pathlib import Path

import msgspec
import polars as pl
import pytest
from mcap.reader import make_reader
from test_landing import measured, segment

from teleassist.cli import main
from teleassist.lake import layout
from teleassist.lake.ingest import SegmentLander, pending_segments
from teleassist.lake.tables import GAPS
from teleassist.schemas import InferenceResult, Stream, encode, keys


@pytest.fixture
def lake(tmp_path: Path) -> Path:
    """Session s: 40 measured actions (a gap of 2) and 3 inference results in 4 parts; session t: 5 measured actions."""
    lake = tmp_path / "lake"
    lander = SegmentLander(lake, "w")
    inference = [
        (
            keys.key("s", Stream.INFERENCE, "snp"),
            encode(
                InferenceResult(
                    session="s",
                    source="inf",
                    seq=i,
                    interface="snp",
                    measured="Soft Puff",
                    inferred="Soft Puff",
                    posterior=[0.8, 0.2],
                    labels=["Soft Puff", "Hard Puff"],
                    entropy=0.4,
                )
            ),
            5_000 + i,
        )
        for i in range(3)
    ]
    seqs = [i for i in range(42) if i not in (20, 21)]
    lander.land(0, segment(lake, 0, [measured("s", i) for i in seqs[:20]]))
    lander.land(1, segment(lake, 1, [measured("s", i) for i in seqs[20:]] + inference))
    lander.land(2, segment(lake, 2, [measured("t", i) for i in range(5)]))
    lander.land(3, segment(lake, 3, [(keys.key("s", Stream.MEASURED, "snp"), b"\xc1", 9_000)]))
    return lake


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str]:
    code = main(list(argv))
    return code, capsys.readouterr().out


def test_info_lists_sessions_rows_spans_gaps_and_rejects(lake: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code, out = run(capsys, "lake", "info", "--lake", str(lake), "--json")
    assert code == 0
    info = json.loads(out)
    s, t = info["sessions"]
    assert (s["session"], t["session"]) == ("s", "t")
    rows = {d["dataset"]: d["rows"] for d in s["datasets"]}
    assert rows == {"measured": 40, "inference": 3, GAPS: 1, "_rejected": 1}
    assert (s["gap_events"], s["missing"], s["rejected"]) == (1, 2, {"undecodable": 1})
    assert (s["first_ns"], s["last_ns"]) == (1_000, 5_002)
    code, text = run(capsys, "lake", "info", "--lake", str(lake), "--session", "t")
    assert code == 0 and "session t" in text and "session s" not in text and "measured" in text


def test_doctor_quarantines_broken_files_lands_stranded_wal_and_cleans_leftovers(lake: Path, capsys: pytest.CaptureFixture[str]) -> None:
    part = next(layout.parts(lake, Stream.INFERENCE, "s"))
    part.write_bytes(b"PAR1 this is not parquet")
    (tmp := part.with_name(".part-x.parquet.tmp")).write_bytes(b"half")
    stranded = segment(lake, 7, [measured("u", 0)], writer="gone")
    assert run(capsys, "lake", "doctor", "--lake", str(lake), "--dry-run")[0] == 1
    assert part.exists() and tmp.exists() and stranded.exists()

    code, out = run(capsys, "lake", "doctor", "--lake", str(lake))
    assert code == 1
    assert "unreadable" in out and "landed (1 rows)" in out and "temporary file" in out
    moved = lake / layout.QUARANTINE_DIR / part.relative_to(lake)
    assert moved.read_bytes().startswith(b"PAR1") and "unreadable" in moved.with_name(moved.name + ".why").read_text()
    assert not part.exists() and not tmp.exists() and not pending_segments(lake, "gone")
    assert pl.read_parquet(next(layout.parts(lake, Stream.MEASURED, "u")))["seq"].to_list() == [0]

    code, out = run(capsys, "lake", "doctor", "--lake", str(lake))
    assert code == 0 and "healthy" in out
    assert json.loads(run(capsys, "lake", "info", "--lake", str(lake), "--json")[1])["quarantined"] == 1


def test_compact_command_merges_parts_without_changing_rows(lake: Path, capsys: pytest.CaptureFixture[str]) -> None:
    before = pl.read_parquet(layout.glob(lake, Stream.MEASURED), hive_partitioning=True).sort("session", "seq")
    code, out = run(capsys, "lake", "compact", "--lake", str(lake), "--dataset", "measured")
    assert code == 0 and "compacted 1 partition(s)" in out
    assert len(list(layout.parts(lake, Stream.MEASURED, "s"))) == 1
    assert pl.read_parquet(layout.glob(lake, Stream.MEASURED), hive_partitioning=True).sort("session", "seq").equals(before)
    assert run(capsys, "lake", "compact", "--lake", str(lake), "--dataset", "nope")[0] == 2


def test_export_to_mcap_gives_foxglove_json_channels_with_json_schemas(
    lake: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "s.mcap"
    code, text = run(capsys, "lake", "export", "--lake", str(lake), "--session", "s", "--format", "mcap", "--out", str(out))
    assert code == 0 and "43 messages" in text
    with out.open("rb") as f:
        r = make_reader(f)
        summary = r.get_summary()
        assert summary is not None and summary.statistics.message_count == 43
        assert {s.name: s.encoding for s in summary.schemas.values()} == {
            "teleassist.MeasuredAction": "jsonschema",
            "teleassist.InferenceResult": "jsonschema",
        }
        schema = json.loads(next(s for s in summary.schemas.values() if s.name == "teleassist.InferenceResult").data)
        assert "posterior" in schema["properties"]
        messages = list(r.iter_messages())
    times = [m.log_time for _, _, m in messages]
    assert times == sorted(times)
    topics = {c.topic for _, c, _ in messages}
    assert topics == {"/teleassist/s/measured/snp", "/teleassist/s/inference/snp"}
    last = json.loads(messages[-1][2].data)
    assert last["posterior"] == [0.8, 0.2] and last["session"] == "s" and messages[-1][2].sequence == 2


def test_export_to_csv_writes_one_file_per_stream_with_lists_as_json(
    lake: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "csv"
    code, _ = run(
        capsys, "lake", "export", "--lake", str(lake), "--session", "s", "--format", "csv", "--out", str(out), "--exclude", "measured"
    )
    assert code == 0 and sorted(p.name for p in out.iterdir()) == ["inference.csv"]
    df = pl.read_csv(out / "inference.csv")
    assert df.height == 3 and df["session"].unique().to_list() == ["s"]
    assert [json.loads(v) for v in df["posterior"]] == [[0.8, 0.2]] * 3
    assert msgspec.json.decode(df["labels"][0]) == ["Soft Puff", "Hard Puff"]


def test_tools_name_a_missing_lake_in_one_line(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["lake", "info", "--lake", str(tmp_path / "nowhere")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "nowhere does not exist" in err


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("measured.nope=1", "has no field 'nope'"),
        ("measured.seq=3", "header fields are set by the replay"),
        ("nowhere.x=1", "unknown stream 'nowhere'"),
        ("measured", "STREAM.FIELD=VALUE"),
    ],
)
def test_replay_rejects_a_bad_override_before_touching_the_bus(
    lake: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str], override: str, message: str
) -> None:
    config = tmp_path / "deploy.toml"
    config.write_text('session = "s"\n')
    assert main(["replay", "--config", str(config), "--lake", str(lake), "--session", "s", "--override", override]) == 2
    assert message in capsys.readouterr().err
