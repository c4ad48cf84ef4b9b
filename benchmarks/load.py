"""Load: the live pipeline at 10x the nominal input rate (2,500 raw samples/s) for 60 s.

A sip-and-puff is emulated below the adapter: a FIFO named ``js0`` in a
private device folder, written with Linux joystick events (axis 0 is the
pressure, as on the Origin Instruments Breeze), so every sample takes the
real path: device backend, adapter (raw + discretiser), inference, policy
(corrective), simulator (wall clock, watchdog armed), and the logger
records everything. The pressure is a stream of soft and hard blows from
``teleassist.synthetic.pressure`` held at the sample rate.

Two phases in the same run: a baseline at the nominal 250 samples/s, then
the load. Reported:

* the raw rate achieved, and the logger's loss: every raw sample the
  adapter published must be in the lake (by sequence number);
* p50/p99 from a raw sample's origin to the command applied by the
  simulator (its latency log), baseline and load; ratio = load / baseline;
* each service's resident memory: peak, and growth over the load phase
  (bounded means flat, not proportional to what went through); the logger's
  own process and its landing process (``lander``) apart.

    python benchmarks/load.py [--rate 2500] [--duration 60] [--baseline-s 15] [--keep DIR]
"""

from __future__ import annotations

import argparse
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
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from _common import bench_line, free_port

NOMINAL_HZ = 250.0
JS_EVENT = struct.Struct("IhBB")  # time (ms), value, type, number: <linux/joystick.h>
JS_BUTTON, JS_AXIS = 0x01, 0x02
INSTANCES = ("logger", "inference", "policy", "simulator", "adapter")

CONFIG = """
session = "load"
[services.logger]
rotate_s = 2.0
[services.inference]
participant = "synthetic"
[services.policy]
policy = "corrective"
[services.simulator]
clock = "wall"
participant = "synthetic"
watch = ["adapter", "inference", "policy"]
repeat = true
inter_trial_s = 0.0
latency_log = "{latency_log}"
[services.simulator.schedule]
trials_per_block = 1000
time_limit_s = 3600.0
[services.adapter]
interface = "sip_and_puff"
source = "device"
[services.adapter.device]
backend = "linux-js"
device = "js0"
dev_dir = "{dev_dir}"
"""


def pressure_stream(rate_hz: float, seconds: float, rng: np.random.Generator) -> np.ndarray:
    """Blows and pauses as a pressure value per sample at ``rate_hz`` (zero-order hold of the device's trace)."""
    from teleassist.synthetic.pressure import blow_trace

    out: list[np.ndarray] = []
    total = int(rate_hz * seconds)
    n = 0
    labels = ["Soft Puff", "Soft Sip", "Hard Puff", "Hard Sip"]
    while n < total:
        trace = blow_trace(labels[int(rng.integers(4))], rng, hold_s=float(rng.uniform(0.1, 0.6)))
        ticks = np.arange(0.0, float(trace.t_s[-1]), 1.0 / rate_hz)
        held = trace.pressure[np.searchsorted(trace.t_s, ticks, side="right") - 1]
        pause = np.zeros(int(rate_hz * rng.uniform(0.2, 0.5)))
        out += [held, pause]
        n += held.size + pause.size
    return np.concatenate(out)[:total]


class Device:
    """Writes joystick events into the FIFO at a steady rate, from its own thread.

    As the Breeze does, a blow holds its side's button (0 puff, 1 sip) and
    ends with the button's release: without the buttons every reading would
    be a release event (no command), and the load would never reach the
    inference, the decisions or the robot's motion.
    """

    def __init__(self, fifo: Path) -> None:
        self.fd = os.open(fifo, os.O_RDWR)  # never blocks on open, and keeps the FIFO alive between readers
        self.sent = 0
        self.late_s = 0.0
        self._held: int | None = None

    def _events(self, stamp: int, value: int) -> bytes:
        """One reading: the axis, with the button press or release it brings (same millisecond stamp: one reading)."""
        side = None if value == 0 else (0 if value > 0 else 1)  # axis > 0 is a puff (the adapter negates axis 0)
        out = b""
        if side != self._held:
            if self._held is not None:
                out += JS_EVENT.pack(stamp, 0, JS_BUTTON, self._held)
            if side is not None:
                out += JS_EVENT.pack(stamp, 1, JS_BUTTON, side)
            self._held = side
        return JS_EVENT.pack(stamp, value, JS_AXIS, 0) + out

    def play(self, pressure: np.ndarray, rate_hz: float) -> None:
        values = np.clip(np.round(-pressure * 32767), -32767, 32767).astype(int)  # the adapter negates axis 0
        batch = max(1, int(rate_hz / 500))  # one write per 2 ms at most
        period = batch / rate_hz
        start = time.perf_counter()
        for i in range(0, values.size, batch):
            due = start + (i // batch) * period
            wait = due - time.perf_counter()
            if wait > 0:
                time.sleep(wait)
            else:
                self.late_s = max(self.late_s, -wait)
            chunk = values[i : i + batch]
            os.write(self.fd, b"".join(self._events((self.sent + k) & 0xFFFFFFFF, int(v)) for k, v in enumerate(chunk)))
            self.sent += chunk.size

    def close(self) -> None:
        os.close(self.fd)


def _cpu(pid: int, missing: float, *, reaped: bool = False) -> float:
    """User + system CPU time of a process (with ``reaped``: plus its children that ended and were waited for), s."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return missing
    ticks = int(fields[11]) + int(fields[12]) + (int(fields[13]) + int(fields[14]) if reaped else 0)
    return ticks / os.sysconf("SC_CLK_TCK")


def family(pid: int) -> list[int]:
    """A service's process and its children (the logger's landing process counts as the logger)."""
    kids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                if int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1]) == pid:
                    kids.append(int(entry.name))
            except (OSError, IndexError):
                pass
    return [pid, *kids]


def cpu_s(procs: list[int]) -> float:
    """User + system CPU time of a service (its :func:`family`: process, live children, and those it reaped) so far, s."""
    pid, *kids = procs
    return _cpu(pid, float("nan"), reaped=True) + sum(_cpu(k, 0.0) for k in kids)


def _rss(pid: int, missing: float) -> float:
    try:
        text = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return missing
    m = re.search(r"VmRSS:\s+(\d+) kB", text)  # a zombie has none
    return int(m.group(1)) / 1024 if m else missing


def rss_mb(procs: list[int]) -> float:
    """Resident memory of a service (its :func:`family`: process and children), MB."""
    pid, *kids = procs
    return _rss(pid, float("nan")) + sum(_rss(k, 0.0) for k in kids)


class Memory:
    """Samples every service's resident memory (and CPU time) once a second."""

    def __init__(self, pids: dict[str, int]) -> None:
        self.pids = pids
        self.samples: list[tuple[float, dict[str, float]]] = []
        self.cpu: list[tuple[float, dict[str, float]]] = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.wait(1.0):
            now = time.monotonic()
            families = {i: family(p) for i, p in self.pids.items()}  # one scan of /proc per service and sample
            rss = {i: rss_mb(f) for i, f in families.items()}
            if "logger" in families:  # the logger's own process and its landing process apart
                pid, *kids = families["logger"]
                rss["logger"], rss["lander"] = _rss(pid, float("nan")), sum(_rss(k, 0.0) for k in kids)
            self.samples.append((now, rss))
            self.cpu.append((now, {i: cpu_s(f) for i, f in families.items()}))

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()

    def between(self, t0: float, t1: float) -> list[dict[str, float]]:
        return [s for t, s in self.samples if t0 <= t <= t1]

    def cpu_share(self, t0: float, t1: float) -> dict[str, float]:
        """Each service's CPU use between two times, in cores (1.0 = one core busy)."""
        inside = [(t, c) for t, c in self.cpu if t0 <= t <= t1]
        if len(inside) < 2:
            return {i: float("nan") for i in self.pids}
        (ta, a), (tb, b) = inside[0], inside[-1]
        return {i: (b[i] - a[i]) / (tb - ta) for i in self.pids}


SHED = (
    ("inference", "teleassist_inference_unanswered_total", 'reason="stale"'),
    ("policy", "teleassist_policy_blocked_total", 'reason="stale"'),
    ("policy", "teleassist_policy_shed_total", ""),
    ("simulator", "teleassist_simulator_commands_stale_total", ""),
    ("simulator", "teleassist_simulator_commands_applied_total", ""),
    ("simulator", "teleassist_simulator_watchdog_stops_total", ""),
)
"""What the services shed or stopped for under load (stale input), and what the robot applied."""


def scrape(logs: Path) -> dict[str, float]:
    """The SHED counters, from each service's /metrics (its URL is in its log)."""
    from urllib.request import urlopen

    out: dict[str, float] = {}
    for instance, name, labels in SHED:
        urls = re.findall(r"url=(http://\S+/metrics)", (logs / f"{instance}.log").read_text())
        page = urlopen(urls[-1], timeout=5).read().decode() if urls else ""
        found = re.search(rf"^{name}(?:\{{{labels}\}})? (\S+)$", page, re.M) if labels else re.search(rf"^{name} (\S+)$", page, re.M)
        out[f"{instance}:{name.removeprefix('teleassist_')}{'{' + labels + '}' if labels else ''}"] = (
            float(found.group(1)) if found else 0.0
        )
    return out


def store_model(store: Path) -> None:
    from teleassist.services.adapter.config import SyntheticUserConfig
    from teleassist.services.adapter.factory import store_user_model, synthetic_user_model
    from teleassist.services.interfaces import served

    store_user_model(synthetic_user_model(SyntheticUserConfig(), served("sip_and_puff")), store)


def latencies(log: Path, t0_ns: int, t1_ns: int) -> np.ndarray:
    pairs = np.fromfile(log, dtype=np.int64).reshape(-1, 2) if log.exists() else np.zeros((0, 2), np.int64)
    keep = (pairs[:, 0] >= t0_ns) & (pairs[:, 0] < t1_ns) & (pairs[:, 1] > pairs[:, 0])
    return (pairs[keep, 1] - pairs[keep, 0]) / 1e6


def lake_loss(lake: Path) -> tuple[int, int, int]:
    """(raw samples the adapter published, how many are in the lake, sequence gaps among them) per its incarnations."""
    import duckdb

    from teleassist.lake import layout

    rows = duckdb.sql(
        "SELECT boot_ns, count(DISTINCT seq), max(seq) + 1 FROM read_parquet(?, union_by_name = true) WHERE source = 'adapter' GROUP BY boot_ns",
        params=[layout.glob(lake, "raw")],
    ).fetchall()
    landed = sum(r[1] for r in rows)
    published = sum(r[2] for r in rows)
    return published, landed, published - landed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=10 * NOMINAL_HZ, metavar="HZ", help="raw samples per second under load (default: 2500)")
    ap.add_argument("--duration", type=float, default=60.0, metavar="SECONDS", help="length of the load phase (default: 60)")
    ap.add_argument(
        "--baseline-s", type=float, default=15.0, metavar="SECONDS", help="length of the nominal-rate phase before it (default: 15)"
    )
    ap.add_argument(
        "--keep",
        type=Path,
        metavar="DIR",
        help="keep the lake, logs, latency log and memory.csv (RSS per service, MB, once a second) here (default: a temporary folder, removed)",
    )
    args = ap.parse_args()

    work = Path(args.keep or tempfile.mkdtemp(prefix="teleassist-load-"))
    work.mkdir(parents=True, exist_ok=True)
    dev_dir, lake, logs = work / "input", work / "lake", work / "logs"
    dev_dir.mkdir(exist_ok=True)
    fifo = dev_dir / "js0"
    if not fifo.exists():
        os.mkfifo(fifo)
    latency_log = work / "latency.i64"
    config = work / "load.toml"
    config.write_text(CONFIG.format(latency_log=latency_log, dev_dir=dev_dir))
    store_model(work / ".teleassist" / "models")
    device = Device(fifo)
    rng = np.random.default_rng(2500)
    env = {k: v for k, v in os.environ.items() if not k.startswith("TELEASSIST_")}
    argv = [
        sys.executable,
        "-m",
        "teleassist",
        "up",
        "--config",
        str(config),
        "--rendezvous",
        f"tcp/127.0.0.1:{free_port()}",
        "--lake",
        str(lake),
        "--log-dir",
        str(logs),
    ]
    up = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=work)
    out: list[str] = []
    threading.Thread(target=lambda: out.extend(up.stdout), daemon=True).start()  # type: ignore[arg-type]
    try:
        deadline = time.monotonic() + 120
        while not all(any(f"{i} is up" in line for line in out) for i in INSTANCES):
            if up.poll() is not None or time.monotonic() > deadline:
                raise SystemExit("the pipeline did not come up:\n" + "".join(out))
            time.sleep(0.1)
        pids = {i: int(re.findall(rf"\[up\] {i} \(\w+\) started, pid (\d+)", "".join(out))[-1]) for i in INSTANCES}
        memory = Memory(pids)
        phases = {}
        for name, rate, seconds in (("baseline", NOMINAL_HZ, args.baseline_s), ("load", args.rate, args.duration)):
            pressure = pressure_stream(rate, seconds, rng)
            sent0, t0, m0 = device.sent, time.time_ns(), time.monotonic()
            device.play(pressure, rate)
            phases[name] = (t0, time.time_ns(), m0, time.monotonic(), device.sent - sent0)
        time.sleep(1.0)  # the last commands arrive
        memory.stop()
        shed = scrape(logs)
        restarts = [line.strip() for line in out if "exited with" in line]
    finally:
        up.send_signal(signal.SIGINT)
        up.wait(120)
        device.close()

    t0, t1, m0, m1, sent = phases["load"]
    achieved = sent / ((t1 - t0) / 1e9)
    base = latencies(latency_log, *phases["baseline"][:2])
    load = latencies(latency_log, t0, t1)
    published, landed, missing = lake_loss(lake)
    during = memory.between(m0, m1)
    third = max(1, len(during) // 3)
    measured = (*INSTANCES, "lander")
    peak = {i: max(s[i] for _, s in memory.samples) for i in measured}
    growth = {i: float(np.mean([s[i] for s in during[-third:]]) - np.mean([s[i] for s in during[:third]])) for i in measured}

    print(
        f"load: {sent} raw samples in {(t1 - t0) / 1e9:.1f} s = {achieved:.0f}/s (target {args.rate:.0f}/s); writer at most {device.late_s * 1e3:.1f} ms late"
    )
    for name, lat in (("baseline (250/s)", base), (f"load ({args.rate:.0f}/s)", load)):
        if lat.size:
            print(
                f"raw -> command applied, {name}: n={lat.size} p50={np.percentile(lat, 50):.2f} ms p99={np.percentile(lat, 99):.2f} ms max={lat.max():.2f} ms"
            )
    print(f"logger: {landed} of {published} raw samples the adapter published are in the lake ({missing} missing)")
    print("memory, MB (peak / growth over the load phase): " + ", ".join(f"{i} {peak[i]:.0f}/{growth[i]:+.1f}" for i in measured))
    cpu = memory.cpu_share(m0, m1)
    print(
        f"CPU over the load phase, cores (of {os.cpu_count()}): "
        + ", ".join(f"{i} {cpu[i]:.2f}" for i in INSTANCES)
        + f"; machine load average {os.getloadavg()[0]:.1f}"
    )
    print("shed and stopped for stale input (whole run): " + ", ".join(f"{k} {v:.0f}" for k, v in shed.items()))
    if restarts:
        print("RESTARTS: " + "; ".join(restarts))
    p99_load = float(np.percentile(load, 99)) if load.size else float("nan")
    p99_base = float(np.percentile(base, 99)) if base.size else float("nan")
    print(bench_line("load_raw_rate", f">= {args.rate:.0f}/s for {args.duration:.0f} s", achieved, "samples/s", achieved / args.rate))
    print(bench_line("load_logger_missing", "0", missing, "samples", None))
    print(
        bench_line(
            "load_p99_raw_to_command", "reported (ratio: vs 250/s baseline)", p99_load, "ms", p99_load / p99_base if p99_base else None
        )
    )
    print(bench_line("load_rss_growth_max", "bounded (flat)", max(growth.values()), "MB", None))
    if args.keep:  # resident memory per service over time, for a plot
        rows = [",".join(["t_s", *measured])] + [
            ",".join([f"{t - memory.samples[0][0]:.1f}", *(f"{s[i]:.1f}" for i in measured)]) for t, s in memory.samples
        ]
        (work / "memory.csv").write_text("\n".join(rows) + "\n")
    else:
        shutil.rmtree(work, ignore_errors=True)
    return 0 if missing == 0 and not restarts else 1


if __name__ == "__main__":
    sys.exit(main())
