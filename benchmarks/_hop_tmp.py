"""Bus latency through the teleassist runtime against bare eclipse-zenoh, in the same run.

Two set-ups, each run with the runtime (typed decode and validation,
sequence checks, metrics, header stamping and encode at every hop) and
bare (zenoh put of the same bytes, FIFO channel receive):

* ping-pong: this process publishes a probe, an echo process returns it;
  the round trip is timed here.
* relay chain: this process publishes, three relay processes forward it hop
  by hop (3 hops), and this process receives the last hop.

Blocks of the two variants alternate so that machine noise hits both alike.
Prints p50/p99/p99.9 in µs and the runtime/bare ratio at p50 (target <= 1.2).

    python benchmarks/bus_latency.py [--rounds 4000] [--payload 128]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import zenoh

sys.path.insert(0, str(Path(__file__).parent))
from _common import bench_line, free_port, percentiles_us  # noqa: E402

from teleassist.bus import BusConfig, Node, Received  # noqa: E402
from teleassist.schemas import LatencyProbe, Stream, encode  # noqa: E402
from teleassist.schemas import keys as K  # noqa: E402

SESSION = "bench"


def bare_key(hop: int) -> str:
    return f"benchbare/hop{hop}"


# --- relay processes --------------------------------------------------------------------------
def relay_runtime(bus: BusConfig, hop_in: int, hop_out: int) -> None:
    import atexit, statistics, signal as sg
    T = []
    def _read(self, sub):
        accept = self._accept
        fixed = None if "*" in sub.key_expr else sub.key_expr
        pc = time.perf_counter_ns
        from teleassist.bus.node import IN_ORDER, FIRST, Received
        A = []
        atexit.register(lambda: print("accept parts: bytes+time %.1f decode %.1f checks %.1f observe %.1f inc %.1f received %.1f" % tuple(statistics.median(x[i] for x in A[200:]) / 1e3 for i in range(6)), file=sys.stderr, flush=True))
        for sample in sub.handle.handler:
            a = pc()
            key_expr = fixed or str(sample.key_expr)
            payload = sample.payload.to_bytes()
            recv_ns = time.time_ns()
            t1 = pc()
            c = self._key_counters.get(key_expr) or self._counters(key_expr, sub)
            msg = sub.decoder.decode(payload)
            t2 = pc()
            if len(payload) > 100000: raise SystemExit
            if not key_expr.startswith(msg.session, 11) or key_expr[11 + len(msg.session)] != "/":
                raise SystemExit
            if sub.max_age_ns and recv_ns - msg.t_ns > sub.max_age_ns:
                raise SystemExit
            t3 = pc()
            obs = sub.tracker.observe(key_expr, msg.source, msg.boot_ns, msg.seq)
            if obs is not IN_ORDER and obs is not FIRST:
                pass
            t4 = pc()
            c.received.inc()
            t5 = pc()
            event = Received(key_expr, msg, recv_ns, obs)
            b = pc()
            A.append((t1 - a, t2 - t1, t3 - t2, t4 - t3, t5 - t4, b - t5))
            self._deliver(event)
            c = pc()
            T.append((b - a, c - b))
    Node._read = _read
    from teleassist.bus import node as N
    P = []
    def publish(self, msg, *, origin_ns=None):
        a = pc = time.perf_counter_ns()
        if type(msg) not in self._allowed:
            raise TypeError
        node = self._node
        msg.session = self.session
        msg.source = node.source
        msg.boot_ns = node.boot_ns
        msg.seq = self._seq
        msg.t_ns = time.time_ns()
        if origin_ns is not None:
            msg.origin_ns = origin_ns
        b = time.perf_counter_ns()
        data = N.encode(msg)
        c = time.perf_counter_ns()
        self._pub.put(data)
        d = time.perf_counter_ns()
        self._seq += 1
        self._published.inc()
        e = time.perf_counter_ns()
        P.append((b - a, c - b, d - c, e - d))
    N.Publisher.publish = publish
    def dump2():
        xs = P[200:]
        if xs:
            print("publish: stamp %.1f encode %.1f put %.1f inc %.1f us" % tuple(statistics.median(x[i] for x in xs) / 1e3 for i in range(4)), file=sys.stderr, flush=True)
    atexit.register(dump2)
    def dump(*_):
        if T:
            xs = T[200:]
            print(f"hop{hop_in}: accept p50 {statistics.median(x for x,_ in xs)/1e3:.1f} us, deliver+publish p50 {statistics.median(y for _,y in xs)/1e3:.1f} us, n={len(xs)}", file=sys.stderr, flush=True)
    atexit.register(dump)
    node = Node(service="relay", instance=f"relay{hop_in}", session=SESSION, bus=bus)
    node.install_signal_handlers()
    with node:
        node.subscribe(Stream.PROBE, name=f"hop{hop_in}")
        pub = node.publisher(Stream.PROBE, f"hop{hop_out}")

        def relay(ev: object) -> None:
            if isinstance(ev, Received):
                msg = ev.msg
                pub.publish(LatencyProbe(hop=msg.hop + 1, payload=msg.payload), origin_ns=msg.origin_ns)

        print("ready", flush=True)
        node.run(relay)


def relay_bare(bus: BusConfig, hop_in: int, hop_out: int) -> None:
    """The plainest zenoh relay: blocking FIFO receive, put. SIGTERM's default action ends it."""
    s = zenoh.open(bus.zenoh())
    pub = s.declare_publisher(bare_key(hop_out), congestion_control=zenoh.CongestionControl.BLOCK, express=False)  # the QoS of the runtime's publishers
    sub = s.declare_subscriber(bare_key(hop_in), zenoh.handlers.FifoChannel(65536))
    print("ready", flush=True)
    import statistics, signal as sg, os
    T = []
    def dump(*_):
        xs = T[200:]
        print(f"bare hop{hop_in}: recv->put {statistics.median(x for x,_ in xs)/1e3:.1f} put {statistics.median(y for _,y in xs)/1e3:.1f} us", file=sys.stderr, flush=True)
        os._exit(0)
    sg.signal(sg.SIGTERM, dump)
    pc = time.perf_counter_ns
    while True:
        smp = sub.recv()
        a = pc()
        p = smp.payload
        b = pc()
        pub.put(p)
        c = pc()
        T.append((c - a, c - b))


# --- the driver -------------------------------------------------------------------------------
class RuntimeEnd:
    """Sends the next probe from the handler of the previous one, as a service would."""

    def __init__(self, bus: BusConfig, first_hop: int, last_hop: int) -> None:
        self.node = Node(service="bench", session=SESSION, bus=bus).open()
        self.node.subscribe(Stream.PROBE, name=f"hop{last_hop}")
        self.pub = self.node.publisher(Stream.PROBE, f"hop{first_hop}")
        self._done = threading.Event()
        self._left = 0
        self._times: list[int] = []
        self._payload = b""
        self._t0 = 0
        self._thread = threading.Thread(target=self.node.run, args=(self._on_event,), daemon=True)
        self._thread.start()

    def _send(self) -> None:
        self._t0 = time.perf_counter_ns()
        self.pub.publish(LatencyProbe(payload=self._payload), origin_ns=time.time_ns())

    def _on_event(self, ev: object) -> None:
        if isinstance(ev, Received):
            self._times.append(time.perf_counter_ns() - self._t0)
            self._left -= 1
            if self._left > 0:
                self._send()
            else:
                self._done.set()

    def block(self, payload: bytes, n: int) -> list[int]:
        self._payload, self._left, self._times = payload, n, []
        self._done.clear()
        self._send()
        if not self._done.wait(10.0):
            raise RuntimeError(f"probe lost: {n - self._left} of {n} came back")
        return self._times

    def close(self) -> None:
        self.node.request_stop()
        self._thread.join()
        self.node.close()


class BareEnd:
    def __init__(self, bus: BusConfig, first_hop: int, last_hop: int) -> None:
        self.s = zenoh.open(bus.zenoh())
        self.sub = self.s.declare_subscriber(bare_key(last_hop), zenoh.handlers.FifoChannel(65536))
        self.pub = self.s.declare_publisher(bare_key(first_hop), congestion_control=zenoh.CongestionControl.BLOCK, express=False)  # the QoS of the runtime's publishers

    def block(self, payload: bytes, n: int) -> list[int]:
        out = []
        for _ in range(n):
            t0 = time.perf_counter_ns()
            self.pub.put(payload)
            self.sub.recv()
            out.append(time.perf_counter_ns() - t0)
        return out

    def close(self) -> None:
        self.sub.undeclare()
        self.pub.undeclare()
        self.s.close()


def spawn_relay(kind: str, bus: BusConfig, hop_in: int, hop_out: int) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, __file__, "--relay", kind, "--rendezvous", bus.rendezvous, "--hop-in", str(hop_in), "--hop-out", str(hop_out)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
    return proc


def measure(bus: BusConfig, hops: int, rounds: int, payload_size: int, block: int = 250) -> dict[str, list[int]]:
    """``hops`` relays; ping-pong is one echo relay from hop0 back to hop1."""
    relays = []
    for kind in ("runtime", "bare"):
        for h in range(hops):
            relays.append(spawn_relay(kind, bus, h, h + 1))
    ends = {"runtime": RuntimeEnd(bus, 0, hops), "bare": BareEnd(bus, 0, hops)}
    time.sleep(0.5)
    probe_bytes = len(encode(LatencyProbe(session=SESSION, source="bench", payload=b"x" * payload_size)))
    payload = b"x" * payload_size
    bare_payload = b"x" * probe_bytes  # bare zenoh carries as many bytes as the runtime's encoded probe
    try:
        ends["runtime"].block(payload, 200)  # warm-up
        ends["bare"].block(bare_payload, 200)
        out: dict[str, list[int]] = {"runtime": [], "bare": []}
        while len(out["runtime"]) < rounds:
            out["runtime"] += ends["runtime"].block(payload, block)
            out["bare"] += ends["bare"].block(bare_payload, block)
        return out
    finally:
        for end in ends.values():
            end.close()
        for r in relays:
            r.terminate()
        for r in relays:
            r.wait(5)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=4000, help="measured messages per variant and set-up (default 4000)")
    ap.add_argument("--payload", type=int, default=128, help="probe payload bytes (default 128)")
    ap.add_argument("--relay", choices=["runtime", "bare"], help=argparse.SUPPRESS)
    ap.add_argument("--rendezvous", help=argparse.SUPPRESS)
    ap.add_argument("--hop-in", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--hop-out", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.relay:
        import ctypes
        import signal

        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG: never outlive the driver
        bus = BusConfig(rendezvous=args.rendezvous)
        (relay_runtime if args.relay == "runtime" else relay_bare)(bus, args.hop_in, args.hop_out)
        return 0

    bus = BusConfig(rendezvous=f"tcp/127.0.0.1:{free_port()}")
    holder = zenoh.open(bus.zenoh())  # holds the rendezvous for the whole run
    results = {}
    try:
        for name, hops in (("pingpong", 1), ("relay3", 3)):
            r = measure(bus, hops, args.rounds, args.payload)
            rt, bare = percentiles_us(r["runtime"]), percentiles_us(r["bare"])
            ratio = rt["p50"] / bare["p50"]
            results[name] = {"runtime_us": rt, "bare_us": bare, "ratio_p50": ratio}
            print(f"{name:9} {'':8} {'p50':>9} {'p99':>9} {'p99.9':>9}   (µs, {int(rt['n'])} messages each)")
            for kind, p in (("runtime", rt), ("bare", bare)):
                print(f"{'':9} {kind:8} {p['p50']:9.1f} {p['p99']:9.1f} {p['p99.9']:9.1f}")
            print(f"{'':9} overhead ratio at p50: {ratio:.3f} (target <= 1.2)")
    finally:
        holder.close()
    for name, r in results.items():
        print(bench_line(f"bus_{name}_p50_ratio", "<=1.2", r["ratio_p50"], "ratio", r["ratio_p50"]))
        print(bench_line(f"bus_{name}_p99_us", "-", r["runtime_us"]["p99"], "us"))
    print(json.dumps({k: {"ratio_p50": v["ratio_p50"]} for k, v in results.items()}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
