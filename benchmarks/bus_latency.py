"""Bus latency through the teleassist runtime against bare eclipse-zenoh, in the same run.

Two set-ups, each run with the runtime (typed decode and validation,
sequence checks, metrics, header stamping and encode at every hop) and
bare (zenoh put of the same bytes, FIFO channel receive):

* ping-pong: this process publishes a probe, an echo process returns it;
  the round trip is timed here.
* relay chain: this process publishes, three relay processes forward it hop
  by hop (3 hops), and this process receives the last hop.

Bare runs on Zenoh's own defaults (no timestamps), so the ratio counts all
that the runtime adds, history included. Three diagnostic variants:

* **codec**, a floor: at every hop only what any typed Python relay must do
  (msgspec decode of the probe, a new probe, encode, put) without the
  runtime's checks, metrics and dispatch. Its ratio to bare shows how much
  of the overhead is the Python message work itself.
* **timestamps**, bare on a session that stamps every sample with its
  clock, as the runtime's sessions do (a history query asks for an age).
* **history**, bare with the runtime's publisher: timestamps on and Zenoh's
  advanced publisher keeping the stream's history (cache, sample numbers,
  liveliness; :mod:`teleassist.bus.history`). Its ratio to bare is what the
  history costs, and its ratio to timestamps what the advanced publisher
  itself costs against a plain one on the same session.

Blocks of the variants alternate so that machine noise hits all alike,
and their order turns each round, so that each variant comes first, second
and last in turn.
Prints p50/p99/p99.9 in µs and the runtime/bare ratio at p50 (target <= 1.2)
for each of ``--repeat`` whole runs (one run's ratio moves by ±0.06 with what
else this shared host runs), then their medians.

    python benchmarks/bus_latency.py [--rounds 4000] [--payload 128] [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import zenoh
import zenoh.ext

sys.path.insert(0, str(Path(__file__).parent))
from _common import bench_line, free_port, percentiles_us, stop_processes

from teleassist.bus import DEFAULT_HISTORY, BusConfig, Node, Received
from teleassist.bus.publisher import declare_publisher
from teleassist.schemas import LatencyProbe, Stream, decoder, encode

SESSION = "bench"


def bare_key(hop: int) -> str:
    return f"benchbare/hop{hop}"


def history_key(hop: int) -> str:
    return f"benchhistory/hop{hop}"


def bare_config(bus: BusConfig) -> zenoh.Config:
    """The bus's endpoints with Zenoh's default timestamping (none in peer and client mode)."""
    conf = bus.zenoh()
    conf.insert_json5("timestamping/enabled", json.dumps({"router": True, "peer": False, "client": False}))
    return conf


def history_publisher(s: zenoh.Session, key: str) -> zenoh.ext.AdvancedPublisher:
    """The runtime's own publisher on a bare key: what keeping the history costs a put."""
    return declare_publisher(s, key, Stream.PROBE, DEFAULT_HISTORY[Stream.PROBE])


def timestamps_key(hop: int) -> str:
    return f"benchtimestamps/hop{hop}"


def codec_key(hop: int) -> str:
    return f"benchcodec/hop{hop}"


def codec_probe(payload: bytes, seq: int, origin_ns: int, hop: int = 0) -> bytes:
    """An encoded probe with a header stamped by hand, as the codec floor sends it."""
    return encode(
        LatencyProbe(
            hop=hop, payload=payload, session=SESSION, source="codec", boot_ns=1, seq=seq, t_ns=time.time_ns(), origin_ns=origin_ns
        )
    )


# --- relay processes --------------------------------------------------------------------------
def relay_runtime(bus: BusConfig, hop_in: int, hop_out: int) -> None:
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


def relay_codec(bus: BusConfig, hop_in: int, hop_out: int) -> None:
    """Decode, build, encode, put: the Python work of a typed relay, nothing else."""
    s = zenoh.open(bus.zenoh())
    pub = s.declare_publisher(codec_key(hop_out), congestion_control=zenoh.CongestionControl.BLOCK, express=False)
    sub = s.declare_subscriber(codec_key(hop_in), zenoh.handlers.FifoChannel(65536))
    dec = decoder(Stream.PROBE)
    print("ready", flush=True)
    seq = 0
    while True:
        msg = dec.decode(sub.recv().payload.to_bytes())
        pub.put(codec_probe(msg.payload, seq, msg.origin_ns, msg.hop + 1))
        seq += 1


def relay_bare(bus: BusConfig, hop_in: int, hop_out: int) -> None:
    """The plainest zenoh relay: blocking FIFO receive, put. SIGTERM's default action ends it."""
    s = zenoh.open(bare_config(bus))
    pub = s.declare_publisher(
        bare_key(hop_out), congestion_control=zenoh.CongestionControl.BLOCK, express=False
    )  # the QoS of the runtime's publishers
    sub = s.declare_subscriber(bare_key(hop_in), zenoh.handlers.FifoChannel(65536))
    print("ready", flush=True)
    while True:
        pub.put(sub.recv().payload)


def relay_timestamps(bus: BusConfig, hop_in: int, hop_out: int) -> None:
    """The bare relay on a timestamping session (the runtime's), with a plain publisher."""
    s = zenoh.open(bus.zenoh())
    pub = s.declare_publisher(timestamps_key(hop_out), congestion_control=zenoh.CongestionControl.BLOCK, express=False)
    sub = s.declare_subscriber(timestamps_key(hop_in), zenoh.handlers.FifoChannel(65536))
    print("ready", flush=True)
    while True:
        pub.put(sub.recv().payload)


def relay_history(bus: BusConfig, hop_in: int, hop_out: int) -> None:
    """The bare relay, putting through the runtime's history-keeping publisher on a timestamping session."""
    s = zenoh.open(bus.zenoh())
    pub = history_publisher(s, history_key(hop_out))
    sub = s.declare_subscriber(history_key(hop_in), zenoh.handlers.FifoChannel(65536))
    print("ready", flush=True)
    while True:
        pub.put(sub.recv().payload)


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
    key = staticmethod(bare_key)

    def __init__(self, bus: BusConfig, first_hop: int, last_hop: int) -> None:
        self.s = zenoh.open(bare_config(bus))
        self.sub = self.s.declare_subscriber(self.key(last_hop), zenoh.handlers.FifoChannel(65536))
        self.pub: zenoh.Publisher | zenoh.ext.AdvancedPublisher = self.s.declare_publisher(
            self.key(first_hop), congestion_control=zenoh.CongestionControl.BLOCK, express=False
        )  # the QoS of the runtime's publishers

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


class TimestampsEnd(BareEnd):
    """The timestamps variant's driver: the bare loop on a timestamping session."""

    key = staticmethod(timestamps_key)

    def __init__(self, bus: BusConfig, first_hop: int, last_hop: int) -> None:
        self.s = zenoh.open(bus.zenoh())
        self.sub = self.s.declare_subscriber(self.key(last_hop), zenoh.handlers.FifoChannel(65536))
        self.pub = self.s.declare_publisher(self.key(first_hop), congestion_control=zenoh.CongestionControl.BLOCK, express=False)


class HistoryEnd(BareEnd):
    """The history variant's driver: the bare loop through the runtime's publisher, timestamps on."""

    key = staticmethod(history_key)

    def __init__(self, bus: BusConfig, first_hop: int, last_hop: int) -> None:
        self.s = zenoh.open(bus.zenoh())
        self.sub = self.s.declare_subscriber(self.key(last_hop), zenoh.handlers.FifoChannel(65536))
        self.pub = history_publisher(self.s, self.key(first_hop))


class CodecEnd(BareEnd):
    """The codec floor's driver: encode a probe, put, receive, decode."""

    key = staticmethod(codec_key)

    def __init__(self, bus: BusConfig, first_hop: int, last_hop: int) -> None:
        super().__init__(bus, first_hop, last_hop)
        self.dec = decoder(Stream.PROBE)

    def block(self, payload: bytes, n: int) -> list[int]:
        out = []
        for seq in range(n):
            t0 = time.perf_counter_ns()
            self.pub.put(codec_probe(payload, seq, time.time_ns()))
            self.dec.decode(self.sub.recv().payload.to_bytes())
            out.append(time.perf_counter_ns() - t0)
        return out


def spawn_relay(kind: str, bus: BusConfig, hop_in: int, hop_out: int) -> subprocess.Popen[str]:
    proc = subprocess.Popen(
        [sys.executable, __file__, "--relay", kind, "--rendezvous", bus.rendezvous, "--hop-in", str(hop_in), "--hop-out", str(hop_out)],
        stdout=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout is not None and proc.stdout.readline().strip() == "ready"
    return proc


RELAYS = {"runtime": relay_runtime, "bare": relay_bare, "codec": relay_codec, "timestamps": relay_timestamps, "history": relay_history}
VARIANTS = tuple(RELAYS)


def measure(bus: BusConfig, hops: int, rounds: int, payload_size: int, block: int = 250) -> dict[str, list[int]]:
    """``hops`` relays; ping-pong is one echo relay from hop0 back to hop1."""
    relays = []
    for kind in VARIANTS:
        for h in range(hops):
            relays.append(spawn_relay(kind, bus, h, h + 1))
    ends = {
        "runtime": RuntimeEnd(bus, 0, hops),
        "bare": BareEnd(bus, 0, hops),
        "codec": CodecEnd(bus, 0, hops),
        "timestamps": TimestampsEnd(bus, 0, hops),
        "history": HistoryEnd(bus, 0, hops),
    }
    time.sleep(0.5)
    probe_bytes = len(encode(LatencyProbe(session=SESSION, source="bench", payload=b"x" * payload_size)))
    payload = b"x" * payload_size
    bare_payload = b"x" * probe_bytes  # bare zenoh carries as many bytes as the runtime's encoded probe
    try:
        sent = {"runtime": payload, "bare": bare_payload, "codec": payload, "timestamps": bare_payload, "history": bare_payload}
        for kind in VARIANTS:
            ends[kind].block(sent[kind], 200)  # warm-up
        out: dict[str, list[int]] = {kind: [] for kind in VARIANTS}
        turn = 0
        while len(out["runtime"]) < rounds:
            for kind in VARIANTS[turn:] + VARIANTS[:turn]:  # each variant takes each place in the round in turn
                out[kind] += ends[kind].block(sent[kind], block)
            turn = (turn + 1) % len(VARIANTS)
        return out
    finally:
        for end in ends.values():
            end.close()
        stop_processes(relays)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rounds", type=int, default=4000, help="measured messages per variant and set-up (default 4000)")
    ap.add_argument("--payload", type=int, default=128, help="probe payload bytes (default 128)")
    ap.add_argument(
        "--repeat",
        type=int,
        default=5,
        help="whole runs of both set-ups; the figures are their medians (default 5: one run's ratio moves by ±0.06)",
    )
    ap.add_argument("--relay", choices=VARIANTS, help=argparse.SUPPRESS)
    ap.add_argument("--rendezvous", help=argparse.SUPPRESS)
    ap.add_argument("--hop-in", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--hop-out", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.relay:
        import ctypes
        import faulthandler
        import signal

        ctypes.CDLL(None).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG: never outlive the driver
        faulthandler.register(signal.SIGUSR1, all_threads=True)  # stop_processes asks a relay that hangs at exit where it is
        bus = BusConfig(rendezvous=args.rendezvous)
        RELAYS[args.relay](bus, args.hop_in, args.hop_out)
        return 0

    bus = BusConfig(rendezvous=f"tcp/127.0.0.1:{free_port()}")
    holder = zenoh.open(bus.zenoh())  # holds the rendezvous for the whole run
    results: dict[str, list[dict]] = {"pingpong": [], "relay3": []}
    try:
        for run in range(1, args.repeat + 1):
            for name, hops in (("pingpong", 1), ("relay3", 3)):
                r = measure(bus, hops, args.rounds, args.payload)
                rt, bare, codec, stamped, hist = (percentiles_us(r[kind]) for kind in VARIANTS)
                ratio = rt["p50"] / bare["p50"]
                results[name].append(
                    {
                        "runtime_us": rt,
                        "bare_us": bare,
                        "codec_us": codec,
                        "timestamps_us": stamped,
                        "history_us": hist,
                        "ratio_p50": ratio,
                        "codec_ratio_p50": codec["p50"] / bare["p50"],
                        "history_ratio_p50": hist["p50"] / bare["p50"],
                        "history_ratio_p99": hist["p99"] / bare["p99"],
                        "advanced_ratio_p50": hist["p50"] / stamped["p50"],
                        "advanced_ratio_p99": hist["p99"] / stamped["p99"],
                    }
                )
                print(f"run {run} {name:9} {'':8} {'p50':>9} {'p99':>9} {'p99.9':>9}   (µs, {int(rt['n'])} messages each)")
                for kind, p in (("runtime", rt), ("bare", bare), ("codec", codec), ("timestamps", stamped), ("history", hist)):
                    print(f"{'':15} {kind:10} {p['p50']:9.1f} {p['p99']:9.1f} {p['p99.9']:9.1f}")
                print(
                    f"{'':15} overhead ratio at p50: {ratio:.3f} (target <= 1.2); codec floor (decode + encode only): "
                    f"{codec['p50'] / bare['p50']:.3f}; history's cost (bare with the runtime's publisher) "
                    f"p50 {hist['p50'] / bare['p50']:.3f}, p99 {hist['p99'] / bare['p99']:.3f}; the advanced publisher against a plain "
                    f"one, both timestamped: p50 {hist['p50'] / stamped['p50']:.3f}, p99 {hist['p99'] / stamped['p99']:.3f}",
                    flush=True,
                )
    finally:
        holder.close()
    medians = {}
    for name, runs in results.items():
        ratios = [r["ratio_p50"] for r in runs]
        m = {
            k: float(np.median([r[k] for r in runs]))
            for k in ("ratio_p50", "codec_ratio_p50", "history_ratio_p50", "history_ratio_p99", "advanced_ratio_p50", "advanced_ratio_p99")
        }
        m["p99_us"] = float(np.median([r["runtime_us"]["p99"] for r in runs]))
        medians[name] = m
        print(
            f"{name}: p50 ratio per run {', '.join(f'{x:.3f}' for x in ratios)}; median {m['ratio_p50']:.3f} (target <= 1.2; met in {sum(x <= 1.2 for x in ratios)} of {len(ratios)}); codec floor median {m['codec_ratio_p50']:.3f}; history p50 {m['history_ratio_p50']:.3f}, p99 {m['history_ratio_p99']:.3f}; advanced over plain p50 {m['advanced_ratio_p50']:.3f}, p99 {m['advanced_ratio_p99']:.3f}"
        )
    for name, m in medians.items():
        print(bench_line(f"bus_{name}_p50_ratio", "<=1.2", m["ratio_p50"], "ratio", m["ratio_p50"]))
        print(bench_line(f"bus_{name}_p99_us", "-", m["p99_us"], "us"))
        print(bench_line(f"bus_{name}_codec_floor_p50_ratio", "-", m["codec_ratio_p50"], "ratio", m["codec_ratio_p50"]))
        print(bench_line(f"bus_{name}_history_p50_ratio", "-", m["history_ratio_p50"], "ratio", m["history_ratio_p50"]))
        print(bench_line(f"bus_{name}_advanced_over_plain_p50_ratio", "-", m["advanced_ratio_p50"], "ratio", m["advanced_ratio_p50"]))
    print(json.dumps({"runs": results, "medians": medians}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
