"""Helpers shared by the benchmark scripts: percentiles, free ports and the BENCH output line."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

STUDY_PACK_ENV = "TELEASSIST_ARGALLAB_2020"


def study_pack() -> Path | None:
    """The 2020 study's fixture pack: ``$TELEASSIST_ARGALLAB_2020``, else ``../shared/fixtures/argallab-2020`` beside the checkout."""
    env = os.environ.get(STUDY_PACK_ENV)
    pack = Path(env) if env else Path(__file__).resolve().parents[1].parent / "shared" / "fixtures" / "argallab-2020"
    return pack if (pack / "README.md").is_file() else None


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def percentiles_us(samples_ns: list[int] | np.ndarray) -> dict[str, float]:
    a = np.asarray(samples_ns, dtype=np.float64) / 1e3
    return {
        "p50": float(np.percentile(a, 50)),
        "p99": float(np.percentile(a, 99)),
        "p99.9": float(np.percentile(a, 99.9)),
        "n": float(a.size),
    }


def bench_line(name: str, target: str, measured: float, unit: str, ratio: float | None = None) -> str:
    """The machine-readable line `make bench` collects into its summary table."""
    r = "-" if ratio is None else f"{ratio:.3f}"
    return f"BENCH name={name} target={target.replace(' ', '_')} measured={measured:.6g} unit={unit} ratio={r}"


def stop_processes(procs: list[subprocess.Popen], timeout_s: float = 5.0) -> None:
    """SIGTERM each, wait; one that outlives ``timeout_s`` is reported on stderr and killed, so a hang at exit is seen but costs no figures.

    Before the kill it gets SIGUSR1, on which the relays dump every thread's stack (faulthandler) to the shared stderr.
    """
    for p in procs:
        p.terminate()
    for p in procs:
        try:
            p.wait(timeout_s)
        except subprocess.TimeoutExpired:
            p.send_signal(signal.SIGUSR1)
            time.sleep(0.5)
            print(f"warning: {' '.join(map(str, p.args[-6:]))} did not exit within {timeout_s:g} s of SIGTERM; killed", file=sys.stderr)
            p.kill()
            p.wait()
