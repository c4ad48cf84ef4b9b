"""The logger's inbox never waits: what it cannot hold is dropped, counted per stream, and lands in _gaps as an overflow."""

from __future__ import annotations

import threading
from pathlib import Path

import polars as pl
from test_landing import measured, segment

from teleassist.lake.doctor import examine
from teleassist.lake.inbox import Inbox, overflow_record
from teleassist.lake.ingest import SegmentLander
from teleassist.lake.inventory import summarize
from teleassist.lake.tables import GAPS


def test_a_full_inbox_drops_and_counts_and_the_drop_lands_as_an_overflow_with_its_window(tmp_path: Path) -> None:
    records = [measured("s", i) for i in range(10)]
    inbox = Inbox(max_bytes=4 * len(records[0][1]))
    for key, payload, recv_ns in records:  # nobody takes: the writer is stuck on a stalled disk
        inbox.put(key, payload, recv_ns)
    taken, overflow = inbox.take(0.0)
    assert [r[2] for r in taken] == [1000, 1001, 1002, 1003]
    assert inbox.dropped == {"measured": 6}
    ((where, o),) = overflow.items()
    assert where == ("s", "measured") and (o.count, o.first_ns, o.last_ns) == (6, 1004, 1009)
    assert inbox.take(0.0) == ([], {})  # the overflow is handed over once

    # the writer puts what it has and the note into the WAL; landing turns the note into a _gaps row
    lander = SegmentLander(tmp_path, "w")
    landed = lander.land(0, segment(tmp_path, 0, [*taken, overflow_record("s", "measured", o)]))
    assert landed.rows == {"measured": 4, GAPS: 1}
    gaps = pl.read_parquet(str(tmp_path / GAPS / "session=s" / "*.parquet"))
    assert gaps.select("kind", "stream", "source", "missing", "from_ns", "to_ns").rows() == [("overflow", "measured", "w", 6, 1004, 1009)]
    # the publisher's sequence numbers say whose messages: seq 4..9 never came, which the next message shows as a gap
    lander.land(1, segment(tmp_path, 1, [measured("s", 10)]))
    gaps = pl.read_parquet(str(tmp_path / GAPS / "session=s" / "*.parquet"))
    assert sorted(gaps.select("kind", "prev_seq", "seq", "missing").rows()) == [("gap", 3, 10, 6), ("overflow", -1, -1, 6)]
    assert summarize(tmp_path).sessions[0].overflow == {"measured": 6}
    (finding,) = examine(tmp_path).findings
    assert "dropped 6 message(s) of stream measured in session s" in finding.problem


def test_put_never_waits_for_a_taker(tmp_path: Path) -> None:
    inbox = Inbox(max_bytes=1 << 20)
    done = threading.Event()

    def flood() -> None:
        for i in range(50_000):
            inbox.put("teleassist/s/raw/x", b"x" * 100, i)
        done.set()

    t = threading.Thread(target=flood)
    t.start()
    t.join(30.0)
    assert done.is_set()  # nobody took anything: the puts returned all the same
    assert inbox.bytes <= 1 << 20 and sum(inbox.dropped.values()) == 50_000 - (1 << 20) // 100


def test_receive_times_stay_in_order_whichever_thread_came_first() -> None:
    inbox = Inbox(max_bytes=1 << 20)
    for t in (10, 30, 20, 40, 35):  # two Zenoh threads that read the clock, then took turns at the lock
        inbox.put("teleassist/s/raw/x", b"x", t)
    assert [r[2] for r in inbox.take(0.0)[0]] == [10, 30, 30, 40, 40]
