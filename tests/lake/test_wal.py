"""The WAL format: what was written reads back; a torn or corrupted block costs that block only, and is reported."""

from __future__ import annotations

from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from teleassist.lake.wal import FILE_HEADER, SegmentRead, WalWriter, read_segment, segments

records = st.lists(
    st.tuples(st.text("abcdefgh/_.-", min_size=1, max_size=40), st.binary(max_size=300), st.integers(0, 2**63 - 1)), min_size=1, max_size=20
)


def write(tmp: Path, blocks: list[list[tuple[str, bytes, int]]]) -> Path:
    w = WalWriter(tmp, 7, fsync="never")
    for b in blocks:
        w.append(b)
    _, path, size = w.close()
    assert path.stat().st_size == size
    return path


def read(path: Path) -> tuple[list[list[tuple[str, bytes, int]]], SegmentRead]:
    report = SegmentRead()
    return list(read_segment(path, report)), report


@settings(max_examples=60, deadline=None)
@given(st.lists(records, min_size=1, max_size=5))
def test_blocks_read_back_exactly(tmp_path_factory, blocks) -> None:
    path = write(tmp_path_factory.mktemp("wal"), blocks)
    got, report = read(path)
    assert got == blocks
    assert report.damaged == [] and report.records == sum(map(len, blocks))


def test_a_cut_at_any_byte_keeps_every_whole_block_before_it(tmp_path: Path) -> None:
    blocks = [[("teleassist/s/measured/a", bytes([i]) * (10 + i), 1000 + i)] * (i + 1) for i in range(3)]
    path = write(tmp_path, blocks)
    data = path.read_bytes()
    ends = []  # byte offset where each block ends
    for i in range(1, len(blocks) + 1):
        ends.append(len(write(tmp_path / str(i), blocks[:i]).read_bytes()))
    for cut in range(len(data) + 1):
        path.write_bytes(data[:cut])
        got, report = read(path)
        whole = sum(1 for e in ends if e <= cut)
        assert got == blocks[:whole], cut
        valid_end = ends[whole - 1] if whole else (len(FILE_HEADER) if cut >= len(FILE_HEADER) else 0)
        assert sum(n for _, n in report.damaged) == cut - valid_end, cut  # the torn tail is reported, to be quarantined


def test_a_corrupted_block_is_skipped_and_reported_and_later_blocks_survive(tmp_path: Path) -> None:
    blocks = [[("k/a", b"x" * 50, i)] for i in range(3)]
    path = write(tmp_path, blocks)
    one = len(write(tmp_path / "one", blocks[:1]).read_bytes())
    data = bytearray(path.read_bytes())
    data[one + 30] ^= 0xFF  # inside the second block's body
    path.write_bytes(bytes(data))
    got, report = read(path)
    assert got == [blocks[0], blocks[2]]
    ((offset, length),) = report.damaged
    assert offset == one and length == one - len(FILE_HEADER)


def test_segments_are_listed_in_order_and_sealing_opens_the_next(tmp_path: Path) -> None:
    w = WalWriter(tmp_path, 9, fsync="always")
    w.append([("k/a", b"1", 1)])
    n, _, _ = w.seal()
    w.append([("k/a", b"2", 2)])
    w.close()
    assert n == 9 and [s for s, _ in segments(tmp_path)] == [9, 10]
    assert [list(read_segment(p)) for _, p in segments(tmp_path)] == [[[("k/a", b"1", 1)]], [[("k/a", b"2", 2)]]]
