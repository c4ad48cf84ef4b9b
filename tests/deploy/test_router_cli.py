"""`teleassist router` and `teleassist health` on loopback: configuration errors, liveliness, session log, metrics, probes."""

from __future__ import annotations

import re
import threading
import urllib.request
from pathlib import Path

import pytest
from deploy_helpers import DEPLOY, RouterProcess
from ports import free_port

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.cli import main
from teleassist.errors import ConfigError
from teleassist.runtime.health import check
from teleassist.runtime.router import listen_endpoints, router_config
from teleassist.schemas import Heartbeat, Stream


def test_router_configuration_errors_name_the_file(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match=r"router configuration .*missing\.json5"):
        router_config(tmp_path / "missing.json5")
    peer = tmp_path / "peer.json5"
    peer.write_text('{ mode: "peer" }')
    with pytest.raises(ConfigError, match="mode is 'peer'; a router configuration needs mode \"router\""):
        router_config(peer)
    broken = tmp_path / "broken.json5"
    broken.write_text("{ listen: ")
    with pytest.raises(ConfigError, match=r"broken.json5"):
        router_config(broken)


def test_listen_flags_replace_the_files_endpoints() -> None:
    conf = router_config(DEPLOY / "zenoh" / "router.json5", listen=["tcp/127.0.0.1:1234"])
    assert listen_endpoints(conf) == ["tcp/127.0.0.1:1234"]
    assert listen_endpoints(router_config(None)) == ["tcp/127.0.0.1:7447"]


def test_router_cli_rejects_a_bad_session(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["router", "--session", "no spaces"]) == 2
    assert "invalid session id 'no spaces'" in capsys.readouterr().err


def test_router_serves_clients_logs_sessions_and_health_sees_them(
    router_process: type[RouterProcess], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = router_process(["--listen", endpoint, "--session", "s1", "--metrics-port", "0"])
    bus = BusConfig(mode="client", connect=[endpoint])
    url = re.search(r"url=(\S+)", "".join(router.lines)).group(1)  # type: ignore[union-attr]
    with Node(service="policy", session="s1", bus=bus) as node:
        beats = node.publisher(Stream.HEARTBEAT, "policy")
        quiet = threading.Event()

        def beat() -> None:  # every 50 ms, as the service runner does
            while not quiet.wait(0.05):
                beats.publish(Heartbeat(service="policy", instance="policy"))

        beater = threading.Thread(target=beat, daemon=True)
        beater.start()
        try:
            results = check(bus, "s1", ["policy", "router", "inference"], timeout_s=5.0)
        finally:
            quiet.set()
            beater.join()
        assert [r.healthy for r in results] == [True, True, False]
        assert results[2].describe() == "inference: unhealthy: no liveliness token on the bus"
        page = urllib.request.urlopen(url, timeout=5).read().decode()
        assert re.search(r'teleassist_router_sessions\{whatami="client"\} [1-9]', page), page
    assert wait_until(lambda: any('msg="session left"' in line for line in router.lines), 10.0)
    assert any('msg="session connected"' in line and "whatami=client" in line for line in router.lines)
    config = tmp_path / "s1.toml"
    config.write_text('session = "s1"\n')
    assert main(["health", "router", "--config", str(config), "--mode", "client", "--connect", endpoint]) == 0
    assert capsys.readouterr().out == "router: healthy (router)\n"
    assert router.stop() == 0
    assert main(["health", "router", "--config", str(config), "--mode", "client", "--connect", endpoint, "--quiet"]) == 1
    assert "cannot join the bus (client mode" in capsys.readouterr().err
