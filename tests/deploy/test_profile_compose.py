"""`teleassist up --profile compose`: the compose topology as local processes, clients of a teleassist-hosted router.

The router runs deploy/zenoh/router.json5 (the compose router's own file,
its endpoint moved to a free loopback port), so a session that runs here
proves that file and client mode. The running services' /metrics are
scraped, and every metric the Grafana dashboard names must be among them.
"""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading
import urllib.request
import uuid
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import zenoh
from deploy_helpers import DEPLOY
from ports import free_port

from teleassist.bus import BusConfig, wait_until
from teleassist.runtime.config import load_deployment
from teleassist.runtime.health import check
from teleassist.schemas import Stream, keys


@dataclass
class Up:
    proc: subprocess.Popen[str]
    session: str
    endpoint: str
    log_dir: Path
    instances: list[str]
    lines: list[str] = field(default_factory=list)

    @property
    def bus(self) -> BusConfig:
        return BusConfig(mode="client", connect=[self.endpoint])

    def said(self, text: str) -> bool:
        return any(text in line for line in self.lines)

    def metrics_urls(self) -> dict[str, str]:
        urls = {}
        for instance in self.instances:
            log = (self.log_dir / f"{instance}.log").read_text()
            found = re.findall(r'msg="metrics endpoint up" url=(\S+)', log)
            if found:
                urls[instance] = found[-1]
        return urls


@pytest.fixture
def up(tmp_path: Path) -> Iterator[Up]:
    deployment = load_deployment(None, environ={})
    instances = [i for i, t in deployment.services.items() if t.get("enabled", True)]
    session = "t" + uuid.uuid4().hex[:10]
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    log_dir = tmp_path / "logs"
    env = {k: v for k, v in os.environ.items() if not k.startswith("TELEASSIST_")}
    argv = [sys.executable, "-m", "teleassist", "up", "--profile", "compose", "--router-config", str(DEPLOY / "zenoh" / "router.json5")]
    argv += [
        "--router-listen",
        endpoint,
        "--session",
        session,
        "--lake",
        str(tmp_path / "lake"),
        "--log-dir",
        str(log_dir),
        "--duration",
        "120",
    ]
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env, cwd=tmp_path)
    u = Up(proc, session, endpoint, log_dir, instances)

    def read() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            u.lines.append(line)

    threading.Thread(target=read, daemon=True).start()
    try:
        assert wait_until(lambda: all(u.said(f"{i} is up") for i in ["router", *instances]) or proc.poll() is not None, 90.0, 0.1), "".join(
            u.lines
        )
        assert proc.poll() is None, "".join(u.lines)
        yield u
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.wait(30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()


def scrape_names(url: str) -> set[str]:
    """Every sample name a /metrics endpoint exposes, families without samples yet included."""
    text = urllib.request.urlopen(url, timeout=5).read().decode()
    names = set()
    for line in text.splitlines():
        if line.startswith("# TYPE "):
            _, _, name, kind = line.split()
            names |= {
                "counter": {name, f"{name}_total"},
                "histogram": {f"{name}_bucket", f"{name}_sum", f"{name}_count"},
                "info": {f"{name}_info"},
            }.get(kind, {name})
        elif line and not line.startswith("#"):
            names.add(re.split(r"[{ ]", line, maxsplit=1)[0])
    return names


@pytest.mark.slow
def test_up_profile_compose_runs_every_service_as_a_client_of_the_router(up: Up) -> None:
    # every service is healthy through the router, as a compose healthcheck asks
    results = check(up.bus, up.session, ["router", *up.instances], timeout_s=5.0)
    assert all(r.healthy for r in results), [r.describe() for r in results]
    # every one joined as a client (the router logs each session), none in peer mode
    router_log = (up.log_dir / "router.log").read_text()
    assert router_log.count("whatami=client") >= len(up.instances) + 1  # + the supervisor
    assert "whatami=peer" not in router_log
    for instance in up.instances:  # each child runs exactly what its container runs, plus the client-mode flags
        pid = int(re.findall(rf"\[up\] {instance} \(\w+\) started, pid (\d+)", "".join(up.lines))[-1])
        argv = Path(f"/proc/{pid}/cmdline").read_bytes().decode().split("\0")
        run = argv[argv.index("run") :]
        assert run[:4] == ["run", run[1], "--instance", instance]
        assert "--mode" in run and run[run.index("--mode") + 1] == "client" and run[run.index("--connect") + 1] == up.endpoint
    # the session runs: robot states flow through the router
    with (
        zenoh.open(up.bus.zenoh()) as zs,
        zs.declare_subscriber(keys.pattern(up.session, Stream.STATE), zenoh.handlers.FifoChannel(64)) as sub,
    ):
        assert wait_until(lambda: sub.try_recv() is not None, 30.0), "no robot state through the router"


@pytest.mark.slow
def test_a_killed_router_is_restarted_and_the_clients_come_back(up: Up) -> None:
    pid = int(re.findall(r"router \(router\) started, pid (\d+)", "".join(up.lines))[-1])
    os.kill(pid, signal.SIGKILL)
    assert wait_until(lambda: up.said("router exited with signal 9"), 10.0)
    assert wait_until(lambda: len(re.findall(r"router \(router\) started", "".join(up.lines))) == 2, 15.0)

    def all_healthy() -> bool:
        try:
            return all(r.healthy for r in check(up.bus, up.session, up.instances, timeout_s=2.0))
        except Exception:
            return False

    assert wait_until(all_healthy, 60.0, 0.5), "the services did not come back after the router restart"


@pytest.mark.slow
def test_every_metric_on_the_dashboard_is_registered_by_a_running_service(up: Up) -> None:
    urls = up.metrics_urls()
    assert set(urls) == set(up.instances), f"no metrics endpoint logged for {set(up.instances) - set(urls)}"
    exposed = set().union(*(scrape_names(u) for u in urls.values()))
    dashboard = json.loads((DEPLOY / "grafana" / "dashboards" / "teleassist.json").read_text())
    wanted = {m for p in dashboard["panels"] for t in p.get("targets", []) for m in re.findall(r"\bteleassist_[a-z0-9_]+", t["expr"])}
    assert wanted, "the dashboard names no metric"
    assert wanted <= exposed, f"on the dashboard but registered by no service: {sorted(wanted - exposed)}"
