"""Fuzzing every subscriber of a live session with more than 10,000 hostile payloads.

The services run as supervised processes; a fuzzer puts the cases of
fuzz_cases.py on every stream × name of the session. Afterwards: no service
crashed or raised, every service counted exactly the cases on each key it
subscribes to (decode rejections plus sequence drops), the logger received
every case, and the robot never moved. The adapter reads raw samples from
the bus (``source = "bus"``, the study page's path) and nothing but the
fuzzer's hostile payloads arrive there, so any motion would be the fuzzer's.
"""

from __future__ import annotations

import itertools
import re
import time
from collections import Counter
from collections.abc import Iterator
from pathlib import Path

import pytest
import zenoh
from fuzz_cases import cases
from live_session import INSTANCES, LiveSession, Recorder, live, sample_value, session_toml

from teleassist.bus import wait_until
from teleassist.schemas import keys

pytestmark = pytest.mark.slow


def counted(page: str) -> Counter[str]:
    """Rejections plus sequence drops per key label, from one service's /metrics."""
    out: Counter[str] = Counter()
    for name in ("teleassist_bus_decode_errors_total", "teleassist_bus_sequence_rejected_total"):
        for line in page.splitlines():
            m = re.match(rf"{name}\{{(.*)\}} (\S+)$", line)
            if m:
                out[dict(re.findall(r'(\w+)="([^"]*)"', m.group(1)))["key_expr"]] += int(float(m.group(2)))
    return out


@pytest.fixture
def session(tmp_path: Path) -> Iterator[tuple[LiveSession, Recorder]]:
    yield from live(tmp_path, session_toml(adapter="bus"))


def test_fuzzing_every_subscriber(session: tuple[LiveSession, Recorder]) -> None:
    s, rec = session
    assert wait_until(lambda: rec.last_state() is not None, 30.0), "the simulator publishes no state"
    services = [i for i in INSTANCES if i != "logger"]
    before = {i: counted(s.metrics(i)) for i in services}
    logger_before = sample_value(s.metrics("logger"), "teleassist_logger_messages_received_total")
    pids = {i: s.pid(i) for i in INSTANCES}
    all_cases = cases(s.session)
    assert len(all_cases) >= 10_000
    expected: Counter[str] = Counter(keys.metric_label(c.key_expr) for c in all_cases if c.verdict in ("reject", "drop"))
    shed = sum(c.verdict == "shed" and c.key_expr.endswith("/command/sip_and_puff") for c in all_cases)  # others: another interface
    shed_before = sample_value(s.metrics("simulator"), "teleassist_simulator_commands_stale_total")

    with zenoh.open(s.bus.zenoh()) as zs:
        # a put before this session has its link to a service is never routed there: wait for every peer
        # (the services, the supervisor, the recorder), then for their declarations to arrive
        peers = len(INSTANCES) + 2
        assert wait_until(lambda: len(zs.info.peers_zid()) >= peers, 30.0), f"linked to {len(zs.info.peers_zid())} of {peers} peers"
        time.sleep(0.5)
        pubs = {
            key: zs.declare_publisher(key, congestion_control=zenoh.CongestionControl.BLOCK, reliability=zenoh.Reliability.RELIABLE)
            for key in {c.key_expr for c in all_cases}
        }
        fuzz_start = time.time_ns()
        for case in all_cases:
            pubs[case.key_expr].put(case.make())

        def settled() -> bool:
            now = {i: counted(s.metrics(i)) - before[i] for i in services}
            return all(n == expected[label] for i in services for label, n in now[i].items()) and all(now[i] for i in services)

        assert wait_until(settled, 60.0, 0.5), {
            i: {label: (n, expected[label]) for label, n in (counted(s.metrics(i)) - before[i]).items() if n != expected[label]}
            for i in services
        }
        for p in pubs.values():
            p.undeclare()

    after = {i: counted(s.metrics(i)) - before[i] for i in services}
    for instance in services:  # every case on a key the service listens to was counted, exactly once
        assert after[instance], f"{instance} counted none of the cases"
        wrong = {label: (n, expected[label]) for label, n in after[instance].items() if n != expected[label]}
        assert not wrong, f"{instance}: counted vs sent per key: {wrong}"
        page = s.metrics(instance)
        assert sample_value(page, "teleassist_service_errors_total") == 0, f"{instance} raised while handling an event"
    stale = sample_value(s.metrics("simulator"), "teleassist_simulator_commands_stale_total") - shed_before
    assert stale >= shed, f"the simulator shed {stale:.0f} of the {shed} commands from long-gone raw samples"
    print("\ncases counted per service:", {i: sum(after[i].values()) for i in services}, "of", len(all_cases), "sent")

    def logged() -> float:  # the logger keeps every payload, hostile ones included (what does not decode goes to _rejected)
        return sample_value(s.metrics("logger"), "teleassist_logger_messages_received_total") - logger_before

    assert wait_until(lambda: logged() >= len(all_cases), 60.0, 0.5), f"the logger received {logged():.0f} of {len(all_cases)} cases"
    assert {i: s.pid(i) for i in INSTANCES} == pids and "exited with" not in s.output(), s.output()  # zero crashes
    fuzz_end = time.time_ns()
    assert wait_until(lambda: rec.last_state() is not None and rec.last_state().t_ns > fuzz_end, 5.0)
    # the robot was watched throughout: the simulator's states (50 Hz) from before the first case to after the last was
    # counted, with no gap over 0.5 s (forged states the recorder could decode are not the simulator's)
    watched = [st.t_ns for st in rec.states if st.source == "simulator" and st.t_ns >= fuzz_start - 100_000_000]
    assert watched and watched[0] <= fuzz_start and watched[-1] >= fuzz_end - 100_000_000, (fuzz_start, fuzz_end, watched[:1], watched[-1:])
    assert max(b - a for a, b in itertools.pairwise(watched)) < 500_000_000
    moved = [st for st in rec.states if st.moving]
    assert not moved, f"the robot moved: {moved[:3]}"
    assert len({(round(st.x, 6), round(st.y, 6), st.trial_id) for st in rec.states}) == len({st.trial_id for st in rec.states})
