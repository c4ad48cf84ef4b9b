"""Compaction and schema evolution: readers never see a row twice, old and new files query together."""

from __future__ import annotations

import threading
from pathlib import Path

import duckdb
import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq
from test_landing import measured, segment

from teleassist.lake import layout, reader
from teleassist.lake.arrow import to_table
from teleassist.lake.compact import STAGING_DIR, CompactPolicy, clean_staging, compact_lake, compact_partition, compacted_names
from teleassist.lake.ingest import STATE_FILE, SegmentLander, wal_dir
from teleassist.lake.tables import partition
from teleassist.schemas import MeasuredAction, Stream


def land_parts(lake: Path, n_parts: int, per_part: int = 20) -> int:
    lander = SegmentLander(lake, "w")
    for n in range(n_parts):
        lander.land(n, segment(lake, n, [measured("s", n * per_part + i) for i in range(per_part)]))
    return n_parts * per_part


def test_compaction_merges_small_parts_and_remembers_what_it_replaced(tmp_path: Path) -> None:
    total = land_parts(tmp_path, 12)
    part_dir = partition(tmp_path, "measured", "s")
    before = sorted(p.name for p in part_dir.glob("*.parquet"))
    (result,) = compact_lake(tmp_path, CompactPolicy(min_files=4))
    (merged,) = result.merged
    assert result.replaced == 12 and result.rows == total
    assert [p.name for p in part_dir.glob("*.parquet")] == [merged.name]
    assert compacted_names(part_dir) == set(before)
    assert pl.read_parquet(merged)["seq"].to_list() == list(range(total))
    assert compact_partition(tmp_path, part_dir, CompactPolicy(min_files=2)) is None  # one part: nothing to do
    assert not list((tmp_path / STAGING_DIR).iterdir())


def test_readers_never_see_a_row_twice_while_partitions_are_swapped(tmp_path: Path) -> None:
    total = land_parts(tmp_path, 32)
    part_dir = partition(tmp_path, "measured", "s")
    size = max(p.stat().st_size for p in part_dir.glob("*.parquet"))
    seen: list[int] = []
    failures: list[str] = []
    stop = threading.Event()

    def read() -> None:
        con = duckdb.connect()
        while not stop.is_set():
            try:
                seen.append(con.execute("select count(*) from read_parquet(?)", [layout.glob(tmp_path, Stream.MEASURED)]).fetchone()[0])  # type: ignore[index]
                seen.append(pl.scan_parquet(str(part_dir / "*.parquet")).select(pl.len()).collect().item())
            except Exception as exc:  # a query that listed the old set may find a merged-away file gone; it retries
                failures.append(type(exc).__name__)

    t = threading.Thread(target=read)
    t.start()
    rounds = 0
    target = 2 * size + 1
    while len(list(part_dir.glob("*.parquet"))) > 1:
        assert compact_partition(tmp_path, part_dir, CompactPolicy(min_files=2, small_bytes=1 << 30, target_bytes=target)) is not None
        target *= 2
        rounds += 1
    stop.set()
    t.join()
    assert rounds >= 3
    assert seen and set(seen) == {total}, (set(seen), failures[:3])


def test_recovering_a_segment_whose_part_was_compacted_does_not_land_it_twice(tmp_path: Path) -> None:
    land_parts(tmp_path, 3)
    path = segment(tmp_path, 3, [measured("s", 60 + i) for i in range(20)])
    saved = path.read_bytes()
    SegmentLander(tmp_path, "w").land(3, path)
    compact_lake(tmp_path, CompactPolicy(min_files=2))
    path.write_bytes(saved)  # the crash: segment 3 still in the WAL, its state not saved
    (wal_dir(tmp_path, "w") / STATE_FILE).write_text('{"version": 1, "writer": "w", "done_through": 2, "tracks": []}')
    SegmentLander(tmp_path, "w").land(3, path, recovering=True)
    seqs = pl.read_parquet(layout.glob(tmp_path, Stream.MEASURED))["seq"].to_list()
    assert sorted(seqs) == list(range(80))


def test_old_and_new_schema_versions_query_together_and_compact_into_one_file(tmp_path: Path) -> None:
    """A field appended with a default: old files lack the column, new files have it."""
    part_dir = partition(tmp_path, "measured", "s")
    old_msgs = [MeasuredAction(session="s", seq=i, interface="snp", action="Soft Puff") for i in range(3)]
    old = to_table(Stream.MEASURED, [("teleassist/s/measured/snp", 100 + i, m) for i, m in enumerate(old_msgs)]).drop_columns(["saturated"])
    new = to_table(Stream.MEASURED, [("teleassist/s/measured/snp", 200 + i, m) for i, m in enumerate(old_msgs)])
    new = new.append_column(pa.field("pressure_pa", pa.float64()), pa.array([1.5, 2.5, 3.5]))
    for t, tab in ((100, old), (200, new)):
        layout.write_atomic(part_dir / layout.part_name(t, "w", t), lambda tmp, tab=tab: pq.write_table(tab, tmp))

    con = duckdb.connect()
    got = con.execute(
        "select recv_ns, saturated, pressure_pa from read_parquet(?, union_by_name = true, hive_partitioning = true) order by recv_ns",
        [layout.glob(tmp_path, Stream.MEASURED)],
    ).fetchall()
    assert got == [(100, None, None), (101, None, None), (102, None, None), (200, False, 1.5), (201, False, 2.5), (202, False, 3.5)]
    frames = [pl.read_parquet(p) for p in sorted(part_dir.glob("*.parquet"))]
    both = pl.concat(frames, how="diagonal_relaxed").sort("recv_ns")
    assert both["pressure_pa"].to_list() == [None, None, None, 1.5, 2.5, 3.5]
    # replay and export read both versions (the unknown column is ignored, the missing one takes its default)
    msgs = [m for _, _, m in reader.read_stream(tmp_path, "s", Stream.MEASURED)]
    assert [m.saturated for m in msgs] == [False] * 6 and all(isinstance(m, MeasuredAction) for m in msgs)

    (result,) = compact_lake(tmp_path, CompactPolicy(min_files=2))
    merged = pq.read_table(result.merged[0])
    assert {"saturated", "pressure_pa"} <= set(merged.schema.names) and merged.num_rows == 6


def test_staging_left_by_a_crashed_compaction_is_removed(tmp_path: Path) -> None:
    land_parts(tmp_path, 2)
    leftover = tmp_path / STAGING_DIR / "measured.session=s.123"
    leftover.mkdir(parents=True)
    (leftover / "part-x.parquet").write_bytes(b"half")
    assert clean_staging(tmp_path) == [leftover]
    assert len(list(partition(tmp_path, "measured", "s").glob("*.parquet"))) == 2


def test_a_merged_part_merged_again_and_parts_of_two_writers_come_out_complete_and_in_time_order(tmp_path: Path) -> None:
    """Parts that follow each other are streamed batch by batch; parts whose times interleave are sorted in memory."""
    part_dir = partition(tmp_path, "measured", "s")
    first = land_parts(tmp_path, 6, per_part=30_000)  # the merged part spans several row-group batches
    compact_partition(tmp_path, part_dir, CompactPolicy(min_files=4))
    lander = SegmentLander(tmp_path, "w")
    for n in range(6, 10):  # a second round: the merged part and four new ones (a live session's partition)
        lander.land(n, segment(tmp_path, n, [measured("s", first + (n - 6) * 10 + i) for i in range(10)]))
    compact_partition(tmp_path, part_dir, CompactPolicy(min_files=2, small_bytes=1 << 30))
    (merged,) = part_dir.glob("*.parquet")
    assert pl.read_parquet(merged)["seq"].to_list() == list(range(first + 40))
    assert pq.ParquetFile(merged).metadata.num_row_groups > 1

    other = partition(tmp_path, "measured", "t")
    for w, offset in (("a", 0), ("b", 5)):  # two writers whose recv_ns interleave
        SegmentLander(tmp_path, w).land(0, segment(tmp_path, 0, [measured("t", i, source=w) for i in range(offset, 100, 10)], writer=w))
    result = compact_partition(tmp_path, other, CompactPolicy(min_files=2))
    assert result is not None
    recv = pl.read_parquet(result.merged[0])["recv_ns"].to_list()
    assert recv == sorted(recv) and len(recv) == 20 and len(list(other.glob("*.parquet"))) == 1
