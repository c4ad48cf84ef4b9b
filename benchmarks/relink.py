"""How fast a restarted logger is linked to every publisher again, over many SIGKILLs of a live session's logger.

A wall-clock synthetic session runs under ``teleassist up``; the logger is
SIGKILLed ``--restarts`` times at random moments and the supervisor
restarts it. For every restart the logger's own log gives:

* **relink**: from its Zenoh session being open (the ``metrics endpoint up``
  line, right after the node opens) to its recordings declared with every
  other service of the session seen on the bus (the ``recording`` line, with
  ``services_seen``): the history query then reaches every publisher, and
  what was published meanwhile comes back from their caches;
* **restart**: from the kill to that same line (the supervisor's backoff and
  the interpreter's start-up included).

After the last restart the session stops and the script counts, per
stream, the messages an independent subscriber saw that are not in the
lake (but the logger's own heartbeats, whose last ones die with a killed
logger), and the ones landed twice: both must be 0.

    python benchmarks/relink.py [--restarts 20]
"""

from __future__ import annotations

import argparse
import datetime as dt
import os
import random
import re
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections import Counter
from pathlib import Path

import duckdb
import msgspec
import numpy as np
import zenoh

sys.path.insert(0, str(Path(__file__).parent))
from _common import bench_line, free_port

from teleassist.bus import BusConfig
from teleassist.lake import layout
from teleassist.runtime.supervisor import Backoff
from teleassist.schemas import Stream, keys

SESSION = "relink"
SERVICES = ("logger", "inference", "policy", "simulator", "adapter")
TOML = """
session = "relink"
[services.logger]
rotate_s = 1.0
[services.inference]
participant = "synthetic"
[services.policy]
policy = "none"
[services.simulator]
clock = "wall"
participant = "synthetic"
repeat = true
[services.simulator.schedule]
trials_per_block = 50
[services.adapter]
interface = "sip_and_puff"
source = "synthetic"
[services.adapter.synthetic]
participant = "synthetic"
seed = 3
"""
_T = re.compile(r"^t=(\S+) ")


class Recorder:
    """(key, source, boot, seq) of every message of the session, from a plain Zenoh subscriber."""

    def __init__(self, bus: BusConfig) -> None:
        self._zs = zenoh.open(bus.zenoh())
        self._decode = msgspec.msgpack.Decoder(dict).decode
        self.seen: set[tuple[str, str, int, int]] = set()
        self._sub = self._zs.declare_subscriber(keys.pattern(SESSION), zenoh.handlers.FifoChannel(1 << 16))
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        for s in self._sub.handler:
            h = self._decode(s.payload.to_bytes())
            self.seen.add((str(s.key_expr), h["source"], h["boot_ns"], h["seq"]))

    def close(self) -> None:
        self._sub.undeclare()
        self._thread.join(2.0)
        self._zs.close()


def stamp(line: str) -> float:
    return dt.datetime.fromisoformat(_T.match(line).group(1).replace("Z", "+00:00")).timestamp()  # type: ignore[union-attr]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--restarts", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = random.Random(args.seed)
    work = Path(tempfile.mkdtemp(prefix="relink-"))
    (work / "session.toml").write_text(TOML)
    bus = BusConfig(rendezvous=f"tcp/127.0.0.1:{free_port()}")
    env = {k: v for k, v in os.environ.items() if not k.startswith("TELEASSIST_")}
    argv = [sys.executable, "-m", "teleassist", "up", "--config", str(work / "session.toml"), "--rendezvous", bus.rendezvous]
    argv += ["--lake", str(work / "lake"), "--log-dir", str(work / "logs"), "--duration", "900"]
    up = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=work)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(up.stdout), daemon=True).start()  # type: ignore[arg-type]

    def said(text: str) -> bool:
        return any(text in line for line in list(lines))

    deadline = time.monotonic() + 120
    while not all(said(f"{s} is up") for s in SERVICES):
        if up.poll() is not None or time.monotonic() > deadline:
            raise SystemExit("the session did not come up:\n" + "".join(lines))
        time.sleep(0.1)
    rec = Recorder(bus)
    log = work / "logs" / "logger.log"
    kills: list[float] = []
    try:
        backoff = Backoff()
        for i in range(args.restarts):
            if i and i % (backoff.max_restarts - 1) == 0:  # let the logger run long enough that the supervisor does not give it up
                time.sleep(backoff.reset_after_s + 1.0)
            time.sleep(rng.uniform(1.0, 3.0))
            pids = re.findall(r"\[up\] logger \(\w+\) started, pid (\d+)", "".join(lines))
            recording_before = log.read_text().count("msg=recording")
            kills.append(time.time())
            os.kill(int(pids[-1]), signal.SIGKILL)
            deadline = time.monotonic() + 60
            while log.read_text().count("msg=recording") <= recording_before:
                if time.monotonic() > deadline:
                    raise SystemExit("the logger did not come back:\n" + log.read_text()[-3000:])
                time.sleep(0.05)
        time.sleep(3.0)
    finally:
        up.send_signal(signal.SIGINT)
        up.wait(120)
        rec.close()

    text = log.read_text().splitlines()
    opened = [stamp(x) for x in text if 'msg="metrics endpoint up"' in x]
    recording = [(stamp(x), int(re.search(r"services_seen=(\d+)", x).group(1))) for x in text if "msg=recording" in x]  # type: ignore[union-attr]
    relink = [r - o for o, (r, _) in zip(opened[1:], recording[1:], strict=True)]
    restart = [r - k for k, (r, _) in zip(kills, recording[1:], strict=True)]
    seen_counts = Counter(n for _, n in recording[1:])

    con = duckdb.connect()
    rows = []
    for stream in Stream:
        if any(layout.parts(work / "lake", stream)):
            rows += con.execute(
                "select key_expr, source, boot_ns, seq from read_parquet(?, union_by_name = true)", [layout.glob(work / "lake", stream)]
            ).fetchall()
    landed = set(rows)
    own = keys.key(SESSION, Stream.HEARTBEAT, "logger")  # a killed logger's last beats die with it: not counted
    missing = Counter(keys.parse(k)[1].value for k, *_ in rec.seen - landed if k != own)
    print(f"{args.restarts} SIGKILLs of the logger; services seen when it declared its recordings: {dict(seen_counts)}")
    print(f"relink (session open -> recording, every service seen): p50 {np.median(relink) * 1e3:.0f} ms, max {max(relink) * 1e3:.0f} ms")
    print(f"restart (kill -> recording): p50 {np.median(restart):.2f} s, max {max(restart):.2f} s")
    print(
        f"messages an independent subscriber saw: {len(rec.seen):,}; not in the lake: {sum(missing.values())} {dict(missing)}; "
        f"landed twice: {len(rows) - len(landed)}"
    )
    print(bench_line("logger_relink_p50_ms", "<=1000", float(np.median(relink)) * 1e3, "ms", float(np.median(relink))))
    print(bench_line("logger_relink_max_ms", "<=1000", max(relink) * 1e3, "ms", max(relink)))
    print(bench_line("logger_restart_p50_s", "-", float(np.median(restart)), "s"))
    print(bench_line("logger_restarts_missing", "0", float(sum(missing.values())), "messages"))
    print(bench_line("logger_restarts_duplicated", "0", float(len(rows) - len(landed)), "messages"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
