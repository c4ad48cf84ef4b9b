"""WAL segments to Parquet: every payload lands somewhere, redo after a crash never duplicates, gaps are data."""

from __future__ import annotations

from pathlib import Path

import duckdb
import msgspec
import polars as pl
import pyarrow.parquet as pq
import pytest

from teleassist.lake import layout
from teleassist.lake.ingest import STATE_FILE, SegmentLander, wal_dir
from teleassist.lake.tables import GAPS, REJECTED, UNKNOWN_SESSION
from teleassist.lake.wal import FILE_HEADER, WalWriter
from teleassist.schemas import SCHEMA_VERSION, MeasuredAction, Stream, encode, keys


def measured(session: str, seq: int, *, source: str = "adapter", boot_ns: int = 1, **kw: object) -> tuple[str, bytes, int]:
    msg = MeasuredAction(session=session, source=source, boot_ns=boot_ns, seq=seq, t_ns=10 + seq, interface="snp", action="Soft Puff", **kw)  # type: ignore[arg-type]
    return keys.key(session, Stream.MEASURED, "snp"), encode(msg), 1_000 + seq


def segment(lake: Path, n: int, records: list[tuple[str, bytes, int]], writer: str = "w") -> Path:
    w = WalWriter(wal_dir(lake, writer), n, fsync="never")
    w.append(records)
    return w.close()[1]


def rows(lake: Path, dataset: str, session: str) -> pl.DataFrame:
    files = sorted((lake / dataset / f"session={session}").glob("*.parquet"))
    return pl.concat([pl.read_parquet(f) for f in files], how="diagonal_relaxed") if files else pl.DataFrame()


def test_every_payload_lands_as_a_row_or_byte_for_byte_in_rejected(tmp_path: Path) -> None:
    garbage = b"\xc1\xff"  # 0xc1 is never valid MessagePack
    bad_value = msgspec.msgpack.encode(
        {"type": "measured_action", "interface": "snp", "action": "Soft Puff", "magnitude": 7.0, "session": "a"}
    )
    records = [
        measured("a", 0),
        measured("b", 0),
        (keys.key("a", Stream.MEASURED, "snp"), garbage, 5),
        (keys.key("a", Stream.MEASURED, "snp"), bad_value, 6),
        ("teleassist/a/nonsense/x", b"zz", 7),
        (keys.key("a", Stream.MEASURED, "snp"), measured("b", 1)[1], 8),  # header says b, key says a
        ("teleassist/no session/x", b"q", 9),
    ]
    path = segment(tmp_path, 0, records)
    landed = SegmentLander(tmp_path, "w").land(0, path)
    assert not path.exists()
    assert landed.rows == {"measured": 2, REJECTED: 5}
    assert landed.rejected == {"undecodable": 1, "invalid": 1, "bad_key": 2, "session_mismatch": 1}
    assert rows(tmp_path, "measured", "a")["seq"].to_list() == [0]
    assert rows(tmp_path, "measured", "b")["seq"].to_list() == [0]
    rej = rows(tmp_path, REJECTED, "a").sort("recv_ns")
    assert rej["payload"].to_list() == [garbage, bad_value, b"zz", measured("b", 1)[1]]
    assert rej["reason"].to_list() == ["undecodable", "invalid", "bad_key", "session_mismatch"]
    assert "magnitude" in rej["detail"][1]
    assert rows(tmp_path, REJECTED, UNKNOWN_SESSION)["payload"].to_list() == [b"q"]


def test_gaps_joins_and_repeats_are_recorded_also_across_a_restart_and_nothing_lands_twice(tmp_path: Path) -> None:
    lander = SegmentLander(tmp_path, "w")
    lander.land(0, segment(tmp_path, 0, [measured("s", 5), measured("s", 6), measured("s", 8), measured("s", 8)]))
    restarted = SegmentLander(tmp_path, "w")  # a new process: state comes from state.json
    # what a restarted logger recovers from the publisher's history overlaps what its predecessor landed
    history = [measured("s", i) for i in (5, 6, 8, 12, 13)]
    landed = restarted.land(1, segment(tmp_path, 1, [*history, measured("s", 0, source="other")]))
    assert landed.duplicates == 3  # 5, 6 and 8
    gaps = rows(tmp_path, GAPS, "s")
    assert sorted(gaps.select("kind", "prev_seq", "seq", "missing", "count").rows()) == [
        ("duplicate", 8, 8, 0, 1),  # a repeat on the bus
        ("duplicate", 8, 8, 0, 1),  # and the history's 8
        ("gap", 6, 8, 1, 1),
        ("gap", 8, 12, 3, 3),
        ("joined", -1, 5, 5, 5),
        ("out_of_order", 5, 6, 0, 2),  # the recovered history's 5 and 6, landed before
    ]
    # every gap spans the publication times of the messages around it
    assert sorted(gaps.filter(pl.col("kind") == "gap").select("from_ns", "to_ns").rows()) == [(16, 18), (18, 22)]
    assert rows(tmp_path, "measured", "s")["seq"].to_list() == [5, 6, 8, 12, 13, 0]


def test_a_redo_after_a_crash_replaces_parts_instead_of_duplicating_them(tmp_path: Path) -> None:
    records = [measured("s", i) for i in range(50)]
    path = segment(tmp_path, 3, records)
    saved = path.read_bytes()
    SegmentLander(tmp_path, "w").land(3, path)
    names = sorted(p.name for p in layout.parts(tmp_path, Stream.MEASURED))
    # crash after the parts were renamed into place but before the state was saved: redo from the old state
    path.write_bytes(saved)
    (wal_dir(tmp_path, "w") / STATE_FILE).unlink()
    SegmentLander(tmp_path, "w").land(3, path)
    assert sorted(p.name for p in layout.parts(tmp_path, Stream.MEASURED)) == names
    assert rows(tmp_path, "measured", "s").height == 50
    # crash after the state was saved but before the segment was deleted: nothing is landed again
    path.write_bytes(saved)
    again = SegmentLander(tmp_path, "w").land(3, path)
    assert again.skipped and not path.exists()
    assert rows(tmp_path, "measured", "s").height == 50
    assert rows(tmp_path, GAPS, "s").height == 0


def test_a_message_of_a_newer_schema_lands_and_keeps_its_unknown_fields_in_rejected(tmp_path: Path) -> None:
    class MeasuredActionV2(MeasuredAction, tag="measured_action", kw_only=True):
        pressure_pa: float = 0.0

    newer = MeasuredActionV2(
        session="s", source="a", seq=0, interface="snp", action="Soft Puff", pressure_pa=12.5, schema_version=SCHEMA_VERSION + 1
    )
    payload = encode(newer)
    SegmentLander(tmp_path, "w").land(0, segment(tmp_path, 0, [(keys.key("s", Stream.MEASURED, "snp"), payload, 1)]))
    assert rows(tmp_path, "measured", "s")["action"].to_list() == ["Soft Puff"]
    (kept,) = rows(tmp_path, REJECTED, "s").iter_rows(named=True)
    assert kept["reason"] == "newer_schema"
    assert msgspec.msgpack.decode(kept["payload"])["pressure_pa"] == 12.5


def test_parts_describe_themselves(tmp_path: Path) -> None:
    SegmentLander(tmp_path, "w").land(4, segment(tmp_path, 4, [measured("s", 0)]))
    (part,) = layout.parts(tmp_path, Stream.MEASURED)
    meta = pq.read_schema(part).metadata
    assert meta[b"teleassist.stream"] == b"measured" and meta[b"teleassist.writer"] == b"w" and meta[b"teleassist.wal_segment"] == b"4"
    assert part.name == layout.part_name(1_000, "w", 4)
    assert duckdb.connect().execute("select session, seq from read_parquet(?, hive_partitioning = true)", [str(part)]).fetchall() == [
        ("s", 0)
    ]


@pytest.mark.parametrize("cut", [0.3, 0.7])
def test_a_torn_wal_tail_is_quarantined_not_dropped(tmp_path: Path, cut: float) -> None:
    w = WalWriter(wal_dir(tmp_path, "w"), 0, fsync="never")
    w.append([measured("s", 0)])
    w.append([measured("s", 1)])
    path = w.close()[1]
    data = path.read_bytes()
    whole = len(FILE_HEADER) + (len(data) - len(FILE_HEADER)) // 2  # the two blocks are the same size
    torn = data[: whole + int((len(data) - whole) * cut)]
    path.write_bytes(torn)
    landed = SegmentLander(tmp_path, "w").land(0, path)
    (q,) = (tmp_path / layout.QUARANTINE_DIR).rglob("*.bin")
    assert landed.damaged_bytes == q.stat().st_size > 0
    assert torn.endswith(q.read_bytes())
    assert rows(tmp_path, "measured", "s")["seq"].to_list() == [0]


def test_a_session_id_is_a_plain_segment_never_a_pattern(tmp_path: Path) -> None:
    from teleassist.lake.tables import partition, partitions

    SegmentLander(tmp_path, "w").land(0, segment(tmp_path, 0, [measured("a", 0), measured("b", 0)]))
    assert [layout.session_of(p) for p in partitions(tmp_path, "measured")] == ["a", "b"]
    for pattern in ("*", "a*", "[ab]", "../measured"):
        with pytest.raises(ValueError):
            partitions(tmp_path, "measured", pattern)
        with pytest.raises(ValueError):
            list(layout.parts(tmp_path, Stream.MEASURED, pattern))
    for empty in ("", "*"):  # a write target is never a glob
        with pytest.raises(ValueError):
            layout.partition_dir(tmp_path, Stream.MEASURED, empty)
        with pytest.raises(ValueError):
            partition(tmp_path, "measured", empty)
