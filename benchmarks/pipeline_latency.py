"""Pipeline latency: from a raw sample the adapter reads and publishes to the command the simulator applies, against bare Zenoh, in the same run.

The pipeline is the real thing: `teleassist up` runs adapter, inference,
policy and simulator as processes. The adapter reads a sip-and-puff (a
Breeze-class js device) from a FIFO standing in for ``/dev/input/js0``; this
script writes a soft-puff reading into it every 4 ms (250 Hz). Each reading
becomes a raw sample (stamped when read), a measured "Soft Puff", a
known-goal inference, a filter decision and a command; the simulator
records origin and apply time of every command it applies
(``latency_log``). Critical path: adapter → inference → policy → simulator,
3 hops.

The baseline, interleaved with it (2 ms apart, same rate, same machine):
this process puts a payload as large as an inference result with its
origin time, two bare relay processes (``bus_latency.py``'s) forward it,
and this process receives it: also 3 hops.

Prints p50/p99/p99.9 in µs and the pipeline/bare ratio at p50 and p99 for
each of ``--repeat`` whole runs (the ratio of one run moves by ±0.1 with
what else this shared host runs, so one run proves little), then their medians.
Targets: p99 <= 2 ms, overhead ratio <= 1.5 (at p50).

``--form interface`` decides on the interface form instead: the inference
also reads ``raw/<if>`` and answers a measured action once the raw sample it
descends from arrived (an intent model trained on a synthetic phase 2 is
stored for the participant), so the critical path holds the raw sample's
publication and the tracker's step too.

    python benchmarks/pipeline_latency.py [--events 10000] [--rate 250] [--policy filter] [--form known_goal] [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).parent))
from _common import bench_line, free_port, percentiles_us, stop_processes
from bus_latency import bare_key, spawn_relay

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.model.intent import IntentStore
from teleassist.model.noise import synthetic_model
from teleassist.plugins.devices.linux import JS_EVENT_AXIS, JS_EVENT_BUTTON
from teleassist.schemas import Heartbeat, InferenceResult, Stream, encode
from teleassist.services.adapter.config import SyntheticUserConfig
from teleassist.services.adapter.factory import store_user_model
from teleassist.services.adapter.synthetic import person
from teleassist.services.interfaces import served
from teleassist.sim.interface_form import train_synthetic_intent

WARMUP = 500
CONFIG = """
session = "bench"
lake = "{lake}"
[bus]
rendezvous = "{rendezvous}"
[services.inference]
participant = "bench"
forms = ["{form}"]
[services.policy]
form = "{form}"
[services.simulator]
clock = "wall"
inter_trial_s = 0.0
watch = []
latency_log = "{log}"
[services.simulator.schedule]
conditions = ["{policy}"]
trials_per_block = 1
time_limit_s = 3600.0
[services.adapter]
source = "device"
[services.adapter.device]
backend = "linux-js"
device = "js0"
dev_dir = "{dev}"
"""


def js_event(ms: int, value: int, kind: int, number: int) -> bytes:
    return struct.pack("<IhBB", ms & 0xFFFFFFFF, value, kind, number)


class BareSink:
    """Receives the last hop and records receive time minus the origin carried in the payload."""

    def __init__(self, session: zenoh.Session, hop: int) -> None:
        self.sub = session.declare_subscriber(bare_key(hop), zenoh.handlers.FifoChannel(65536))
        self.latencies: list[int] = []
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        for sample in self.sub.handler:
            payload = sample.payload.to_bytes()
            self.latencies.append(time.time_ns() - int.from_bytes(payload[:8], "little"))

    def close(self) -> None:
        self.sub.undeclare()
        self._thread.join(5.0)


def measure(args: argparse.Namespace) -> tuple[np.ndarray, np.ndarray]:
    """One run: start the pipeline, feed ``args.events`` readings and as many bare probes; (pipeline, bare) latencies in ns."""
    work = Path(tempfile.mkdtemp(prefix="teleassist-bench-"))
    dev = work / "dev"
    dev.mkdir()
    fifo = dev / "js0"
    os.mkfifo(fifo)
    device = os.open(fifo, os.O_RDWR)  # held open, so the adapter never reads an end of file (an unplug)
    bus = BusConfig(rendezvous=f"tcp/127.0.0.1:{free_port()}")
    log = work / "latency.bin"
    user, _ = store_user_model(synthetic_model("paper", 0.1, 0.2, participant="bench"), work / ".teleassist" / "models")
    if args.form == "interface":
        interface = served("sip_and_puff")
        body = person(interface.plugin, interface.config, interface.instance, SyntheticUserConfig(distortion="noise"))
        intent = train_synthetic_intent(user, body, interface, draw_measured=True, prompts_per_command=8)
        IntentStore(work / ".teleassist" / "models").save(intent)
    config = work / "bench.toml"
    config.write_text(CONFIG.format(lake=work / "lake", rendezvous=bus.rendezvous, log=log, policy=args.policy, dev=dev, form=args.form))
    up = subprocess.Popen(
        [sys.executable, "-m", "teleassist", "up", "--config", str(config)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
    )
    relays = []
    try:
        with Node(service="bench", session="bench", bus=bus) as node:
            node.subscribe(Stream.HEARTBEAT)
            beats: set[str] = set()
            for ev in node.events(tick_s=0.1):
                if getattr(ev, "msg", None).__class__ is Heartbeat:
                    beats.add(ev.msg.instance)  # type: ignore[union-attr]
                if {"adapter", "inference", "policy", "simulator"} <= beats:
                    break
        relays = [spawn_relay("bare", bus, h, h + 1) for h in range(2)]
        zs = zenoh.open(bus.zenoh())
        sink = BareSink(zs, 2)
        pub = zs.declare_publisher(
            bare_key(0), congestion_control=zenoh.CongestionControl.BLOCK, express=False
        )  # the QoS of the runtime's publishers
        filler = b"x" * (
            len(
                encode(
                    InferenceResult(
                        interface="sip_and_puff",
                        measured="Soft Puff",
                        inferred="Soft Puff",
                        labels=["Hard Puff", "Hard Sip", "Soft Puff", "Soft Sip"],
                        posterior=[0.1, 0.1, 0.7, 0.1],
                        entropy=0.5,
                        session="bench",
                        source="inference",
                    )
                )
            )
            - 8
        )
        for _ in range(500):  # until the bare chain's routes exist end to end (a put before them reaches nobody)
            pub.put(time.time_ns().to_bytes(8, "little") + filler)
            if wait_until(lambda: bool(sink.latencies), 0.02):
                break
        assert wait_until(lambda: bool(sink.latencies), 10.0), "the bare relay chain does not answer"
        sink.latencies.clear()
        period = 1.0 / args.rate
        total = args.events + WARMUP
        os.write(device, js_event(0, 1, JS_EVENT_BUTTON, 0))  # the puff side's button: a blow is going on
        t0 = time.perf_counter()
        for i in range(total):
            wait = t0 + i * period - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            os.write(device, js_event(4 * i + 1, 3000 + 300 * (i % 2), JS_EVENT_AXIS, 0))  # soft puff, two levels so every reading changes
            wait = t0 + (i + 0.5) * period - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            pub.put(time.time_ns().to_bytes(8, "little") + filler)
        assert wait_until(lambda: len(sink.latencies) >= total, 10.0), f"bare: {len(sink.latencies)} of {total} arrived"
        sink.close()
        pub.undeclare()
        zs.close()
    finally:
        up.send_signal(signal.SIGINT)
        up.wait(30)  # the supervisor stops its services itself; not exiting is a failure of teleassist, not of this script
        stop_processes(relays)
        os.close(device)
    pairs = np.fromfile(log, dtype=np.int64).reshape(-1, 2)
    pipeline = (pairs[:, 1] - pairs[:, 0])[WARMUP:]
    if pipeline.size < args.events * 0.99:
        print(f"warning: only {pipeline.size} of {args.events} pipeline events were applied", file=sys.stderr)
    return pipeline, np.asarray(sink.latencies[WARMUP:], dtype=np.int64)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--events", type=int, default=10_000, help="measured events per variant, after a 500-event warm-up (default 10000)")
    ap.add_argument("--rate", type=float, default=250.0, help="readings per second, Hz (default 250)")
    ap.add_argument("--policy", default="filter", help="assistance in force: filter or corrective use the inference (default filter)")
    ap.add_argument(
        "--form", choices=["known_goal", "interface"], default="known_goal", help="inference form decided on (default known_goal)"
    )
    ap.add_argument(
        "--repeat", type=int, default=3, help="whole runs, each against its own bare chain; the figures are their medians (default 3)"
    )
    args = ap.parse_args()

    print(
        f"raw sample -> applied command, {args.rate:g} Hz, policy {args.policy}, form {args.form}, 3 hops   p50      p99      p99.9   (µs)"
    )
    runs = []
    for run in range(1, args.repeat + 1):
        pipeline, bare = measure(args)
        p, b = percentiles_us(pipeline), percentiles_us(bare)
        runs.append({"pipeline_us": p, "bare_us": b, "ratio_p50": p["p50"] / b["p50"], "ratio_p99": p["p99"] / b["p99"]})
        print(f"  run {run}: pipeline ({int(p['n'])} events)                         {p['p50']:8.1f} {p['p99']:8.1f} {p['p99.9']:8.1f}")
        print(f"  run {run}: bare zenoh relay chain ({int(b['n'])} events)           {b['p50']:8.1f} {b['p99']:8.1f} {b['p99.9']:8.1f}")
        print(
            f"  run {run}: overhead ratio {runs[-1]['ratio_p50']:.3f} at p50, {runs[-1]['ratio_p99']:.3f} at p99; pipeline p99 {p['p99'] / 1000:.3f} ms",
            flush=True,
        )
    r50 = float(np.median([r["ratio_p50"] for r in runs]))
    r99 = float(np.median([r["ratio_p99"] for r in runs]))
    p50 = float(np.median([r["pipeline_us"]["p50"] for r in runs]))
    p99 = float(np.median([r["pipeline_us"]["p99"] for r in runs]))
    met = sum(r["ratio_p50"] <= 1.5 for r in runs)
    print(
        f"  median of {len(runs)} runs: overhead ratio {r50:.3f} at p50 (target <= 1.5; met in {met} of {len(runs)} runs), {r99:.3f} at p99; pipeline p99 {p99 / 1000:.3f} ms (target <= 2 ms)"
    )
    print(bench_line("pipeline_latency_p50_us", "-", p50, "us", r50))
    print(bench_line("pipeline_latency_p99_us", "<=2000", p99, "us", r99))
    print(bench_line("pipeline_overhead_ratio_p50", "<=1.5", r50, "ratio", r50))
    print(json.dumps({"runs": runs, "median_ratio_p50": r50, "median_ratio_p99": r99}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
