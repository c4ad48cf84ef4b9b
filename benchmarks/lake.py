"""The logger's sustained ingest with zero loss, against a bare Zenoh callback subscriber in the same run; lake read-back.

Publishers are separate processes, each sending ``--messages`` raw sip-and-puff
samples as fast as the bus takes them (runtime publishers, header stamping,
blocking congestion control; ``express=False`` so Zenoh batches small
messages, as any high-rate stream should).

1. **bare**: a bare Zenoh callback subscriber alone counts the traffic: the
   bus's ceiling here. Measured before and after every logger run; a run's
   ratio is against the mean of the two around it (this shared machine's
   ceiling drifts by +-30 % within minutes).
2. **logger** (for each ``--fsync`` policy): ``teleassist run logger`` records
   the same traffic while the bare subscriber counts it again, at the bare
   subscriber's priority (``nice=0``: a deployed logger runs at 10 and yields the
   cores to the publishers, which is the scheduler's doing, not its capacity).
   Ingest rate =
   messages / time until the logger's WAL counter reached the total; then
   the logger is stopped, and every message must be in the lake exactly once
   (checked by sequence number per publisher) — zero loss or the run fails.
   A last run seals a segment every ``--backlog-mb`` / 4 so that landing
   runs all along: the sustained rate. The logger never pushes back on the
   publishers; a message it had to drop is counted
   (``teleassist_logger_dropped_total``) and fails the zero-loss check.
3. **read-back**: the whole lake read by DuckDB and by Polars.

    python benchmarks/lake.py [--publishers 2] [--messages 150000] [--fsync interval,always]

Targets: logger ingest >= 0.3 x the bare subscriber, and >= 50,000 msg/s.
"""

from __future__ import annotations

import argparse
import re
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from pathlib import Path

import zenoh

sys.path.insert(0, str(Path(__file__).parent))
from _common import bench_line, free_port

from teleassist.bus import BusConfig, Node
from teleassist.schemas import SipPuffSample, Stream

SESSION = "benchlake"


def publish(bus: BusConfig, index: int, n: int) -> None:
    """Child process: wait for 'go' on stdin, publish n samples, print the publish rate."""
    with Node(service="pub", instance=f"pub{index}", session=SESSION, bus=bus) as node:
        pub = node.publisher(Stream.RAW, f"snp{index}", express=False)
        if not pub.wait_matched(20.0):
            raise SystemExit("no subscriber")
        print("ready", flush=True)
        sys.stdin.readline()
        msg = SipPuffSample(interface=f"snp{index}", pressure=0.42, buttons=[0, 0])
        t0 = time.perf_counter()
        for _ in range(n):
            pub.publish(msg)
        print(f"{n / (time.perf_counter() - t0):.0f}", flush=True)
        time.sleep(1.0)  # let the last batch leave before the session closes


class BareCounter:
    """The baseline: a zenoh callback that counts samples and notes the first and last arrival."""

    def __init__(self, session: zenoh.Session, expected: int) -> None:
        self.count = 0
        self.first = self.last = 0.0
        self.expected = expected
        self.done = threading.Event()
        self.sub = session.declare_subscriber(f"teleassist/{SESSION}/raw/**", self._on)

    def _on(self, _sample: zenoh.Sample) -> None:
        now = time.perf_counter()
        if not self.count:
            self.first = now
        self.count += 1
        self.last = now
        if self.count >= self.expected:
            self.done.set()

    @property
    def rate(self) -> float:
        return self.count / (self.last - self.first) if self.last > self.first else 0.0

    def close(self) -> None:
        self.sub.undeclare()


def start_publishers(bus: BusConfig, count: int, n: int) -> list[subprocess.Popen[str]]:
    procs = [
        subprocess.Popen(
            [sys.executable, __file__, "--publish", str(i), "--rendezvous", bus.rendezvous, "--messages", str(n)],
            stdin=subprocess.PIPE,
            stdout=subprocess.PIPE,
            text=True,
        )
        for i in range(count)
    ]
    for p in procs:
        assert p.stdout is not None and p.stdout.readline().strip() == "ready"
    time.sleep(0.5)  # routes settle on every peer
    return procs


def go(procs: list[subprocess.Popen[str]]) -> float:
    t0 = time.perf_counter()
    for p in procs:
        assert p.stdin is not None
        p.stdin.write("go\n")
        p.stdin.flush()
    return t0


def finish(procs: list[subprocess.Popen[str]]) -> list[float]:
    rates = []
    for p in procs:
        assert p.stdout is not None
        rates.append(float(p.stdout.readline()))
        p.wait(30)
    return rates


class LoggerProc:
    def __init__(self, bus: BusConfig, lake: Path, workdir: Path, fsync: str, backlog_bytes: int = 512 << 20) -> None:
        cfg = workdir / "deploy.toml"
        cfg.write_text(f'session = "{SESSION}"\nlake = "{lake}"\n')
        self.log = workdir / f"logger-{fsync}.log"
        argv = [sys.executable, "-m", "teleassist", "run", "logger", "--config", str(cfg), "--rendezvous", bus.rendezvous]
        argv += [
            "--set",
            "metrics_port=0",
            "--set",
            "nice=0",
            "--set",
            f"wal_fsync={fsync}",
            "--set",
            "rotate_s=1.0",
            "--set",
            "streams=['raw']",
        ]
        argv += ["--set", f"rotate_bytes={min(64 << 20, max(1 << 20, backlog_bytes // 4))}"]
        self.proc = subprocess.Popen(argv, stdout=self.log.open("wb"), stderr=subprocess.STDOUT)
        deadline = time.monotonic() + 30
        while "msg=running" not in self.log.read_text():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(self.log.read_text())
            time.sleep(0.05)
        self.url = re.search(r"url=(http://\S+/metrics)", self.log.read_text()).group(1)  # type: ignore[union-attr]

    def metric(self, name: str) -> float:
        with urllib.request.urlopen(self.url, timeout=5) as r:
            m = re.search(rf"^{name}(?:{{[^}}]*}})? (\S+)$", r.read().decode(), re.M)
        return float(m.group(1)) if m else 0.0

    def wait_metric(self, name: str, target: float, timeout_s: float) -> float:
        """perf_counter time when the metric first read >= target (polled every 10 ms)."""
        deadline = time.monotonic() + timeout_s
        while self.metric(name) < target:
            if time.monotonic() > deadline:
                raise RuntimeError(f"{name} stuck at {self.metric(name)} < {target}")
            time.sleep(0.01)
        return time.perf_counter()

    def stop(self) -> None:
        self.proc.send_signal(signal.SIGINT)
        if self.proc.wait(60) != 0:
            raise RuntimeError(self.log.read_text())


def check_lake(lake: Path, publishers: int, n: int) -> None:
    """Zero loss: every publisher's seq 0..n-1 exactly once."""
    import duckdb

    rows = (
        duckdb.connect()
        .execute(
            "select key_expr, count(*), count(distinct seq), min(seq), max(seq) from read_parquet(?) group by 1 order by 1",
            [str(lake / "raw" / "*" / "*.parquet")],
        )
        .fetchall()
    )
    expected = [(f"teleassist/{SESSION}/raw/snp{i}", n, n, 0, n - 1) for i in range(publishers)]
    if rows != expected:
        raise RuntimeError(f"loss or duplication in the lake: {rows} != {expected}")


def read_back(lake: Path) -> tuple[int, float, float]:
    """(rows, DuckDB s, Polars s) to read every column of every stream of the lake."""
    import duckdb
    import polars as pl

    from teleassist.lake import layout
    from teleassist.lake.reader import arrow_table

    globs = [layout.glob(lake, s) for s in Stream if any(layout.parts(lake, s))]
    con = duckdb.connect()
    t0 = time.perf_counter()
    rows = sum(arrow_table(con.sql("select * from read_parquet(?, union_by_name = true)", params=[g])).num_rows for g in globs)
    t_duck = time.perf_counter() - t0
    t0 = time.perf_counter()
    n_pl = sum(pl.read_parquet(g).height for g in globs)
    t_pl = time.perf_counter() - t0
    assert n_pl == rows
    return rows, t_duck, t_pl


def bare_alone(bus: BusConfig, holder: zenoh.Session, publishers: int, n: int) -> float:
    """The baseline: the bare callback subscriber alone counting one round of the traffic, msg/s."""
    bare = BareCounter(holder, publishers * n)
    procs = start_publishers(bus, publishers, n)
    go(procs)
    if not bare.done.wait(120):
        raise RuntimeError(f"bare subscriber got {bare.count} of {publishers * n}")
    pub_rates = finish(procs)
    bare.close()
    print(f"bare zenoh callback subscriber alone: {bare.rate:,.0f} msg/s  (publishers: {', '.join(f'{r:,.0f}' for r in pub_rates)} msg/s)")
    return bare.rate


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--publishers", type=int, default=2, help="publisher processes (default 2)")
    ap.add_argument("--messages", type=int, default=150_000, help="messages per publisher and phase (default 150000)")
    ap.add_argument(
        "--fsync", default="interval,always", help="logger WAL fsync policies to measure, comma-separated (default interval,always)"
    )
    ap.add_argument(
        "--backlog-mb",
        type=float,
        default=16.0,
        help="unlanded WAL cap of the sustained run, MB (default 16; segments are a quarter of it)",
    )
    ap.add_argument("--publish", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--rendezvous", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.publish is not None:
        publish(BusConfig(rendezvous=args.rendezvous), args.publish, args.messages)
        return 0

    bus = BusConfig(rendezvous=f"tcp/127.0.0.1:{free_port()}")
    total = args.publishers * args.messages
    work = Path(tempfile.mkdtemp(prefix="teleassist-bench-lake-"))
    holder = zenoh.open(bus.zenoh())  # holds the rendezvous; also the bare subscriber's session
    try:
        bare_rates = [bare_alone(bus, holder, args.publishers, args.messages)]
        lake = work / "lake"
        runs = [(f, f, 512 << 20) for f in filter(None, args.fsync.split(","))] + [("sustained", "interval", int(args.backlog_mb * 1e6))]
        for name, fsync, backlog in runs:
            shutil.rmtree(lake, ignore_errors=True)
            logger = LoggerProc(bus, lake, work, fsync, backlog)
            bare2 = BareCounter(holder, total)
            procs = start_publishers(bus, args.publishers, args.messages)
            base_received = logger.metric("teleassist_logger_messages_received_total")  # the logger's own heartbeats are not in raw
            base_landed = logger.metric("teleassist_logger_rows_landed_total")
            t0 = go(procs)
            t_wal = logger.wait_metric("teleassist_logger_messages_received_total", base_received + total, 300)
            t_land = logger.wait_metric("teleassist_logger_rows_landed_total", base_landed + total, 300)
            finish(procs)
            bare2.done.wait(30)
            bare2.close()
            dropped = logger.metric("teleassist_logger_dropped_total")
            logger.stop()
            check_lake(lake, args.publishers, args.messages)
            bare_rates.append(bare_alone(bus, holder, args.publishers, args.messages))
            bare_rate = (bare_rates[-2] + bare_rates[-1]) / 2
            ingest = total / (t_wal - t0)
            landed = total / (t_land - t0)
            print(
                f"logger {name} (wal_fsync={fsync}, segments of {min(64 << 20, max(1 << 20, backlog // 4)) / 1e6:g} MB, {dropped:.0f} dropped): "
                f"ingest {ingest:,.0f} msg/s into the WAL, all {total:,} in Parquet at {landed:,.0f} msg/s, zero loss; "
                f"bare subscriber next to it: {bare2.rate:,.0f} msg/s ({bare2.count:,} received); bare alone before/after: "
                f"{bare_rates[-2]:,.0f} / {bare_rates[-1]:,.0f} msg/s"
            )
            print(bench_line(f"lake_logger_ingest_{name}", ">=50000_msg/s_and_>=0.3x_bare", ingest, "msg/s", ingest / bare_rate))
            print(bench_line(f"lake_logger_landed_{name}", "-", landed, "msg/s", landed / bare_rate))

        print(bench_line("lake_bare_subscriber", "baseline", statistics.median(bare_rates), "msg/s"))  # median of the runs alone
        rows, t_duck, t_pl = read_back(lake)
        print(f"read back the whole lake ({rows:,} rows, all columns): DuckDB {t_duck * 1e3:.0f} ms, Polars {t_pl * 1e3:.0f} ms")
        print(bench_line("lake_read_back_duckdb", "-", rows / t_duck, "rows/s"))
        print(bench_line("lake_read_back_polars", "-", rows / t_pl, "rows/s"))
    finally:
        holder.close()
        shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
