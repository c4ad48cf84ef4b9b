"""Lake test helpers: a logger process on a private bus, metrics scraping, and reading a lake back."""

from __future__ import annotations

import re
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import duckdb
import polars as pl

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.lake import layout
from teleassist.schemas import Stream


def deployment_file(tmp_path: Path, session: str, extra: str = "") -> Path:
    path = tmp_path / "deploy.toml"
    path.write_text(f'session = "{session}"\n{extra}')
    return path


class LoggerProcess:
    """``teleassist run logger`` as a child process, with its /metrics port known."""

    def __init__(
        self, tmp_path: Path, bus: BusConfig, session: str, lake: Path, *settings: str, instance: str = "logger", config: str = ""
    ) -> None:
        self.argv = [
            sys.executable,
            "-m",
            "teleassist",
            "run",
            "logger",
            "--instance",
            instance,
            "--config",
            str(deployment_file(tmp_path, session, config)),
        ]
        self.argv += ["--session", session, "--lake", str(lake), "--rendezvous", bus.rendezvous]
        self.settings = list(settings)
        self.session = session
        self.instance = instance
        self.bus = bus
        self.log = tmp_path / f"{instance}.log"
        self.proc: subprocess.Popen[bytes] | None = None
        self.port = 0

    def start(self, probe: Node | None = None) -> LoggerProcess:
        """Start and wait until it records (its log says so) and, with ``probe``, its liveliness token is seen."""
        argv = [*self.argv, "--set", "metrics_port=0"]
        for s in self.settings:
            argv += ["--set", s]
        self.log.write_bytes(b"")
        with self.log.open("ab") as log:
            self.proc = subprocess.Popen(argv, stdout=log, stderr=log)
        proc = self.proc
        assert wait_until(lambda: "msg=running" in self.output() or proc.poll() is not None, 30.0), self.output()
        assert proc.poll() is None, self.output()
        self.port = int(re.search(r"url=http://127.0.0.1:(\d+)/metrics", self.output()).group(1))  # type: ignore[union-attr]
        if probe is not None:
            token = f"teleassist/{self.session}/alive/logger/{self.instance}"
            assert wait_until(lambda: token in probe.alive(), 20.0), self.output()
        return self

    def _scrape(self) -> str | None:
        try:
            with urllib.request.urlopen(f"http://127.0.0.1:{self.port}/metrics", timeout=2) as r:
                return r.read().decode()
        except OSError:
            return None

    def metric(self, name: str) -> float:
        text = self._scrape() or ""
        m = re.search(rf"^{name} (\S+)$", text, re.M)
        return float(m.group(1)) if m else 0.0

    def received(self) -> int:
        """Messages this incarnation has appended to its WAL (``teleassist_logger_messages_received_total``)."""
        return int(self.metric("teleassist_logger_messages_received_total"))

    def kill(self) -> None:
        """SIGKILL, and check that its landing process went with it (it must not write behind a successor's back)."""
        assert self.proc is not None
        pid = self.proc.pid
        assert wait_until(lambda: len(child_pids(pid, "teleassist.lake.lander")) == 1, 10.0), self.output()
        (lander,) = child_pids(pid, "teleassist.lake.lander")
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(10)
        assert wait_until(lambda: (_stat(lander) or ("Z",))[0] == "Z", 10.0), f"landing process {lander} outlived the logger"

    def stop(self) -> int:
        """SIGINT once what it sealed is landed: the stop then lands only the WAL's tail, within a bound that holds
        on a loaded host (a backlog of tens of MB, landed and compacted at stop, took 6-24 s there)."""
        proc = self.proc
        assert proc is not None
        wait_until(lambda: proc.poll() is not None or self.metric("teleassist_logger_backlog_bytes") == 0, 120.0)
        proc.send_signal(signal.SIGINT)
        return proc.wait(20)

    def output(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""


def _stat(pid: int) -> tuple[str, int] | None:
    """(state, parent pid) of a process from /proc; None when it is gone."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    return fields[0], int(fields[1])


def child_pids(parent: int, needle: str) -> list[int]:
    """Live (not zombie) processes whose parent is ``parent`` and whose command line contains ``needle`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        st = _stat(int(entry.name)) if entry.name.isdigit() else None
        if st is None or st[0] == "Z" or st[1] != parent:
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if needle in cmdline:
            found.append(int(entry.name))
    return found


def read_all(lake: Path, stream: Stream) -> pl.DataFrame:
    """Every part of a stream, each file read by both DuckDB and Polars (they must agree), with the session."""
    files = [str(p) for p in layout.parts(lake, stream)]
    assert files, f"no {stream.value} parts in {lake}"
    con = duckdb.connect()
    frames = []
    for f in files:
        frame = pl.read_parquet(f, hive_partitioning=True)
        assert con.execute("select count(*) from read_parquet(?)", [f]).fetchone() == (frame.height,)
        frames.append(frame)
    df = pl.concat(frames, how="diagonal_relaxed")
    glob = layout.glob(lake, stream)
    assert con.execute("select count(*) from read_parquet(?, hive_partitioning = true, union_by_name = true)", [glob]).fetchone() == (
        df.height,
    )
    return df
