"""Pipeline latency: from a raw sample the adapter reads and publishes to the command the simulator applies, against bare Zenoh, in the same run.

The pipeline is the real thing: `teleassist up` runs adapter, inference,
policy, simulator and a logger recording everything into a lake. The adapter
reads a sip-and-puff (a Breeze-class js device) from a FIFO standing in for
``/dev/input/js0``; this script writes a soft-puff reading into it every 4 ms
(250 Hz). Each reading becomes a raw sample (stamped when read), a measured
"Soft Puff", a known-goal inference, a filter decision and a command; the
simulator records origin and apply time of every command it applies
(``latency_log``). Critical path: adapter -> inference -> policy -> simulator,
3 hops.

Two profiles: ``default`` (a process per service) and ``colocated`` (``up
--profile colocated``: the four stages as nodes of one process, handing each
other messages in-process; the logger still gets every one over Zenoh).

The baseline, interleaved with each (2 ms apart, same rate, same machine):
this process puts a payload as large as an inference result with its
origin time, two bare relay processes (``bus_latency.py``'s) forward it,
and this process receives it: also 3 hops.

Three conditions, each profile measured in each:

* ``normal``;
* ``stalled``: the lake's disk stops answering for the whole measurement.
  The lake is its own ext4 file system on a loop device, in every condition,
  and here it is frozen (``fsfreeze``) once the session runs: every write to
  it blocks until it is thawed, so the logger's WAL writer hangs and what it
  receives piles up in its memory (the figure printed is its buffered bytes
  at the end, proof that the stall was real). Needs root, mkfs.ext4, mount
  and fsfreeze; else the lake is a plain folder and this condition is skipped.
* ``busy``: one CPU burner process per core (``while True: pass``, at the
  same priority) from the warm-up to the end: the pipeline and the bare
  chain share the cores with them.

Prints p50/p99/p99.9 in µs and the ratio to the bare chain at p50 and p99 for
every profile, condition and run of ``--repeat`` whole runs, then which
targets held in every run (not in the median of one call). Targets: default
profile ratio <= 1.5 at p50 (normal, and with the lake stalled), p99 <= 2 ms
with the lake stalled; co-located p50 and p99 below the bare chain's.

``--form interface`` decides on the interface form instead: the inference
also reads ``raw/<if>`` and answers a measured action once the raw sample it
descends from arrived (an intent model trained on a synthetic phase 2 is
stored for the participant), so the critical path holds the raw sample's
publication and the tracker's step too.

    python benchmarks/pipeline_latency.py [--events 5000] [--rate 250] [--policy filter] [--form known_goal] [--repeat 3]
        [--profile default --profile colocated] [--condition normal --condition stalled --condition busy]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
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
[services.logger]
rotate_s = 1.0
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


PROFILES = {"default": "local", "colocated": "colocated"}
"""This script's name of each profile -> ``up --profile``."""
CONDITIONS = ("normal", "stalled", "busy")
INSTANCES = {"logger", "adapter", "inference", "policy", "simulator"}


def _run(*argv: str) -> bool:
    return subprocess.run(argv, capture_output=True, timeout=60).returncode == 0


class LakeDisk:
    """The lake as its own ext4 file system on a loop device, which :meth:`freeze` stalls (every write blocks until :meth:`thaw`)."""

    @staticmethod
    def unavailable() -> str | None:
        """Why there can be none here, or None."""
        if os.geteuid() != 0:
            return "not root"
        missing = [t for t in ("mkfs.ext4", "mount", "umount", "fsfreeze") if shutil.which(t) is None]
        return f"missing {', '.join(missing)}" if missing else None

    def __init__(self, work: Path) -> None:
        self.image, self.mount = work / "lake.img", work / "lake"
        self.mount.mkdir()
        with self.image.open("wb") as f:
            f.truncate(1 << 30)
        if not (_run("mkfs.ext4", "-q", "-F", str(self.image)) and _run("mount", "-o", "loop", str(self.image), str(self.mount))):
            raise RuntimeError("cannot mount a loop device here")
        self.frozen = False

    def freeze(self) -> None:
        assert _run("fsfreeze", "-f", str(self.mount)), "fsfreeze failed"
        self.frozen = True

    def thaw(self) -> None:
        if self.frozen:
            _run("fsfreeze", "-u", str(self.mount))
            self.frozen = False

    def close(self) -> None:
        self.thaw()
        _run("umount", str(self.mount))
        self.image.unlink(missing_ok=True)


@contextmanager
def burning(on: bool) -> Iterator[None]:
    """One busy-looping process per core while the block runs (``on``), at this process's priority."""
    procs = [subprocess.Popen([sys.executable, "-c", "while True: pass"]) for _ in range(os.cpu_count() or 1)] if on else []
    try:
        yield
    finally:
        stop_processes(procs, 2.0)


def logger_buffered(log_dir: Path) -> float:
    """The logger's ``teleassist_logger_buffered_bytes`` from its /metrics (its URL is in its log)."""
    url = re.findall(r'msg="metrics endpoint up" url=(\S+)', (log_dir / "logger.log").read_text())[-1]
    text = urllib.request.urlopen(url, timeout=10).read().decode()
    found = re.findall(r"^teleassist_logger_buffered_bytes (\S+)$", text, re.M)
    return float(found[0]) if found else float("nan")


@dataclass
class Measured:
    pipeline: np.ndarray
    bare: np.ndarray
    note: str = ""


def measure(args: argparse.Namespace, profile: str, condition: str) -> Measured:
    """One session: start the pipeline, feed ``args.events`` readings and as many bare probes under ``condition``; latencies in ns."""
    work = Path(tempfile.mkdtemp(prefix="teleassist-bench-"))
    dev = work / "dev"
    dev.mkdir()
    fifo = dev / "js0"
    os.mkfifo(fifo)
    device = os.open(fifo, os.O_RDWR)  # held open, so the adapter never reads an end of file (an unplug)
    disk = LakeDisk(work) if LakeDisk.unavailable() is None else None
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
    log_dir = work / "logs"
    nice = [] if not args.nice else ["nice", "-n", str(args.nice)]  # every service inherits it; the bare chain runs at 0
    up = subprocess.Popen(
        [
            *nice,
            sys.executable,
            "-m",
            "teleassist",
            "up",
            "--config",
            str(config),
            "--profile",
            PROFILES[profile],
            "--log-dir",
            str(log_dir),
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    relays: list[subprocess.Popen] = []
    note = ""
    try:
        with Node(service="bench", session="bench", bus=bus) as node:
            node.subscribe(Stream.HEARTBEAT)
            beats: set[str] = set()
            for ev in node.events(tick_s=0.1):
                if getattr(ev, "msg", None).__class__ is Heartbeat:
                    beats.add(ev.msg.instance)  # type: ignore[union-attr]
                if beats >= INSTANCES:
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
        if condition == "stalled":
            assert disk is not None
            disk.freeze()
        period = 1.0 / args.rate
        total = args.events + WARMUP
        with burning(condition == "busy"):
            os.write(device, js_event(0, 1, JS_EVENT_BUTTON, 0))  # the puff side's button: a blow is going on
            t0 = time.perf_counter()
            for i in range(total):
                wait = t0 + i * period - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                os.write(
                    device, js_event(4 * i + 1, 3000 + 300 * (i % 2), JS_EVENT_AXIS, 0)
                )  # soft puff, two levels: every reading changes
                wait = t0 + (i + 0.5) * period - time.perf_counter()
                if wait > 0:
                    time.sleep(wait)
                pub.put(time.time_ns().to_bytes(8, "little") + filler)
            assert wait_until(lambda: len(sink.latencies) >= total, 10.0), f"bare: {len(sink.latencies)} of {total} arrived"
        if disk is not None and disk.frozen:
            note = f"logger held {logger_buffered(log_dir) / 1e6:.1f} MB in memory at the end of the stall"
        sink.close()
        pub.undeclare()
        zs.close()
    finally:
        if disk is not None:
            disk.thaw()  # before the stop: the logger lands what it held
        up.send_signal(signal.SIGINT)
        up.wait(60)  # the supervisor stops its services itself; not exiting is a failure of teleassist, not of this script
        stop_processes(relays)
        os.close(device)
        if disk is not None:
            disk.close()
    pairs = np.fromfile(log, dtype=np.int64).reshape(-1, 2)
    pipeline = (pairs[:, 1] - pairs[:, 0])[WARMUP:]
    if pipeline.size < args.events * 0.99:
        print(f"warning: only {pipeline.size} of {args.events} pipeline events were applied", file=sys.stderr)
    return Measured(pipeline, np.asarray(sink.latencies[WARMUP:], dtype=np.int64), note)


@dataclass(frozen=True)
class Target:
    """One target of one profile in one condition, checked in each run: ``holds(that profile's figures of the run)``."""

    name: str
    profile: str
    condition: str
    holds: Callable[[dict], bool]


TARGETS = (
    Target("default: ratio <= 1.5 at p50", "default", "normal", lambda f: f["ratio_p50"] <= 1.5),
    Target("default: ratio <= 1.5 at p50 with the lake stalled", "default", "stalled", lambda f: f["ratio_p50"] <= 1.5),
    Target("default: p99 <= 2 ms with the lake stalled", "default", "stalled", lambda f: f["pipeline_us"]["p99"] <= 2000),
    *(
        Target(f"co-located: p50 and p99 below the bare chain ({c})", "colocated", c, lambda f: f["ratio_p50"] < 1 and f["ratio_p99"] < 1)
        for c in CONDITIONS
    ),
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--events", type=int, default=5_000, help="measured events per session, after a 500-event warm-up (default 5000)")
    ap.add_argument("--rate", type=float, default=250.0, help="readings per second, Hz (default 250)")
    ap.add_argument("--policy", default="filter", help="assistance in force: filter or corrective use the inference (default filter)")
    ap.add_argument(
        "--form", choices=["known_goal", "interface"], default="known_goal", help="inference form decided on (default known_goal)"
    )
    ap.add_argument("--repeat", type=int, default=3, help="whole runs of every profile and condition (default 3)")
    ap.add_argument("--profile", action="append", choices=list(PROFILES), help="profiles to measure (repeatable; default both)")
    ap.add_argument("--condition", action="append", choices=CONDITIONS, help="conditions to measure (repeatable; default all three)")
    ap.add_argument(
        "--nice",
        type=int,
        default=0,
        help="run the session (`up`, hence every service) at this niceness, e.g. -10 (below 0 needs root); the bare chain stays at 0",
    )
    args = ap.parse_args()
    profiles = args.profile or list(PROFILES)
    conditions = args.condition or list(CONDITIONS)
    why = LakeDisk.unavailable()
    if why is not None and "stalled" in conditions:
        print(f"no stalled-disk condition: {why} (a loop device and fsfreeze need root)", file=sys.stderr)
        conditions.remove("stalled")

    print(
        f"raw sample -> applied command, {args.rate:g} Hz, policy {args.policy}, form {args.form}, 3 hops, {args.events} events per session"
        + (f", the session at niceness {args.nice}" if args.nice else "")
    )
    print(f"{'':34} {'p50':>8} {'p99':>8} {'p99.9':>8}  (µs)   ratio to its bare chain at p50, p99")
    runs: list[dict[str, dict[str, dict]]] = []
    for run in range(1, args.repeat + 1):
        figures: dict[str, dict[str, dict]] = {}
        for condition in conditions:
            figures[condition] = {}
            for profile in profiles:
                m = measure(args, profile, condition)
                p, b = percentiles_us(m.pipeline), percentiles_us(m.bare)
                f = figures[condition][profile] = {
                    "pipeline_us": p,
                    "bare_us": b,
                    "ratio_p50": p["p50"] / b["p50"],
                    "ratio_p99": p["p99"] / b["p99"],
                }
                label = f"run {run} {condition:7} bare beside {profile}"
                print(f"{label:34} {b['p50']:8.1f} {b['p99']:8.1f} {b['p99.9']:8.1f}")
                label = f"run {run} {condition:7} {profile}"
                print(
                    f"{label:34} {p['p50']:8.1f} {p['p99']:8.1f} {p['p99.9']:8.1f}         {f['ratio_p50']:.3f}, {f['ratio_p99']:.3f}"
                    + (f"   ({m.note})" if m.note else ""),
                    flush=True,
                )
        runs.append(figures)

    print(f"targets, in each of {len(runs)} runs:")
    for t in TARGETS:
        if t.condition in conditions and t.profile in profiles:
            held = [t.holds(r[t.condition][t.profile]) for r in runs]
            print(
                f"  {t.name}: {'held in every run' if all(held) else 'NOT in every run'} ({', '.join('yes' if h else 'no' for h in held)})"
            )
    for condition in conditions:
        for profile in profiles:
            rs = [r[condition][profile] for r in runs]
            r50 = float(np.median([r["ratio_p50"] for r in rs]))
            p50 = float(np.median([r["pipeline_us"]["p50"] for r in rs]))
            p99 = float(np.median([r["pipeline_us"]["p99"] for r in rs]))
            name = f"pipeline_{profile}_{condition}"
            print(bench_line(f"{name}_p50_us", "-", p50, "us", r50))
            print(bench_line(f"{name}_p99_us", "<=2000" if (profile, condition) == ("default", "stalled") else "-", p99, "us"))
            target = {"default": "<=1.5", "colocated": "<1"}[profile]
            print(bench_line(f"{name}_ratio_p50", target, r50, "ratio", r50))
    print(json.dumps({"runs": runs}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
