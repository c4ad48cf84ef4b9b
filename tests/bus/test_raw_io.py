"""The recorder-facing bus API: batch raw subscriptions, raw publishers, publishers into another session, tracker state."""

from __future__ import annotations

import threading

from teleassist.bus import Node, Received, SequenceTracker, Verdict
from teleassist.schemas import MeasuredAction, Stream, decoder, encode, keys


def test_raw_subscription_delivers_batches_in_order_and_ends_when_closed(node_pair: tuple[Node, Node]) -> None:
    a, b = node_pair
    sub = b.subscribe_raw(keys.pattern(a.session_id))
    pub = a.publisher(Stream.MEASURED, "snp")
    assert pub.wait_matched(5.0)
    for i in range(500):
        pub.publish(MeasuredAction(interface="snp", action="Soft Puff", event_id=i))
    got: list[tuple[str, bytes, int]] = []
    while len(got) < 500:
        batch = sub.recv_batch(64)
        assert 0 < len(batch) <= 64
        got += batch
    dec = decoder(Stream.MEASURED)
    assert [dec.decode(p).event_id for _, p, _ in got] == list(range(500))
    assert {k for k, _, _ in got} == {pub.key_expr} and all(t > 0 for _, _, t in got)
    ended = threading.Event()

    def drain() -> None:
        while sub.recv_batch():
            pass
        ended.set()

    threading.Thread(target=drain, daemon=True).start()
    sub.close()
    assert ended.wait(5.0)
    sub.close()  # idempotent


def test_raw_publisher_puts_bytes_verbatim(node_pair: tuple[Node, Node]) -> None:
    a, b = node_pair
    b.subscribe(Stream.MEASURED)
    key = keys.key(a.session_id, Stream.MEASURED, "snp")
    raw = a.raw_publisher(key)
    assert raw.wait_matched(5.0) and raw.matched
    original = MeasuredAction(session=a.session_id, source="elsewhere", boot_ns=7, seq=41, t_ns=5, interface="snp", action="Hard Puff")
    raw.put(encode(original))
    ev = next(e for e in b.events(tick_s=0.05) if isinstance(e, Received))
    assert ev.msg == original and ev.key_expr == key


def test_a_publisher_into_another_session_stamps_that_session(bus, session_id: str) -> None:
    with Node(service="pub", session=session_id, bus=bus) as a, Node(service="sub", session="other", bus=bus) as b:
        b.subscribe(Stream.MEASURED)
        pub = a.publisher(Stream.MEASURED, "snp", session="other")
        assert pub.wait_matched(5.0)
        pub.publish(MeasuredAction(interface="snp", action="Soft Sip"))
        ev = next(e for e in b.events(tick_s=0.05) if isinstance(e, Received))
        assert ev.msg.session == "other" and ev.key_expr == "teleassist/other/measured/snp"


def test_tracker_state_survives_a_restart_so_downtime_is_a_gap() -> None:
    t = SequenceTracker()
    for seq in range(3):
        t.observe("k", "src", 1, seq)
    restarted = SequenceTracker()
    restarted.restore(t.snapshot())
    obs = restarted.observe("k", "src", 1, 10)
    assert obs.verdict is Verdict.GAP and obs.missing == 7
    assert SequenceTracker().observe("k", "src", 1, 10).verdict is Verdict.FIRST
