"""Security: loopback-only defaults, `teleassist doctor`, pseudonymous participant data, no pickle anywhere."""

from __future__ import annotations

import argparse
import ast
import time
from pathlib import Path

import msgspec
import pyarrow.parquet as pq
import pytest
from deploy_helpers import DEPLOY, REPO

from teleassist import posture
from teleassist.bus import BusConfig
from teleassist.cli import build_parser, main
from teleassist.lake import arrow, layout
from teleassist.model.user_model import PARTICIPANT_PATTERN
from teleassist.runtime.config import ServiceConfig, default_config_path
from teleassist.runtime.router import router_config
from teleassist.runtime.service import service_classes
from teleassist.schemas import MESSAGE_TYPES, Stream, TrialEvent, keys

SOURCE_DIRS = ("src", "schemas", "services", "plugins", "analysis", "benchmarks")


def exposed(findings: list[posture.Finding]) -> list[str]:
    return [f"{f.where}: {f.what}" for f in findings if f.level == "exposed"]


# --- loopback-only defaults ------------------------------------------------------------------
def test_the_bus_defaults_stay_on_this_machine() -> None:
    bus = BusConfig()
    listen, connect = bus.endpoints()
    assert all(posture.endpoint_is_local(ep) for ep in listen + connect), (listen, connect)
    assert bus.multicast_scouting is False
    assert exposed(posture.check_bus(bus)) == []
    assert exposed(posture.check_router(router_config(None))) == []


def test_every_installed_service_listens_on_loopback_by_default() -> None:
    configs = {"ServiceConfig": ServiceConfig, **{kind: cls.Config for kind, cls in service_classes().items()}}
    for kind, config_type in configs.items():
        config = msgspec.convert({}, config_type)
        hosts = list(posture.host_fields(config))
        assert ("metrics_host", "127.0.0.1", 0) in hosts or kind != "ServiceConfig"
        for field, host, _ in hosts:
            assert posture.is_loopback(host), f"{kind}.{field} defaults to {host!r}"


def _options(parser: argparse.ArgumentParser, prefix: str = "teleassist") -> list[tuple[str, argparse.Action]]:
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out += _options(sub, f"{prefix} {name}")
        else:
            out.append((prefix, action))
    return out


def test_every_command_line_default_address_is_loopback() -> None:
    checked = 0
    for command, action in _options(build_parser()):
        default = action.default
        if not isinstance(default, str) or not (
            action.dest.endswith("host") or action.dest in ("listen", "bind", "rendezvous", "router_listen")
        ):
            continue
        checked += 1
        assert posture.endpoint_is_local(default) if "/" in default else posture.is_loopback(default), (
            f"{command} --{action.dest} defaults to {default}"
        )
    assert checked >= 1  # at least `teleassist router --metrics-host`


def test_the_embedded_deployment_exposes_nothing() -> None:
    assert default_config_path().exists()
    assert exposed(posture.check_deployment(None, environ={})) == []


# --- teleassist doctor ------------------------------------------------------------------------
@pytest.mark.parametrize(
    "bus, level",
    [
        (BusConfig(multicast_scouting=True), "exposed"),
        (BusConfig(listen=["tcp/0.0.0.0:7448"]), "exposed"),
        (BusConfig(mode="client", connect=["tcp/10.0.0.5:7447"], username="lab", password="x"), "exposed"),
        (BusConfig(mode="client", connect=["tls/lab-server.example:7447"]), "exposed"),
        (BusConfig(mode="client", connect=["tls/lab-server.example:7447"], username="lab", tls_root_ca="/etc/ca.pem"), "ok"),
        (BusConfig(mode="client", connect=["tcp/127.0.0.1:7447"]), "ok"),
        (BusConfig(mode="client", connect=["tcp/[::1]:7447"]), "ok"),
    ],
)
def test_bus_findings(bus: BusConfig, level: str) -> None:
    findings = posture.check_bus(bus)
    worst = "exposed" if posture.exposed(findings) else "ok"
    assert worst == level, findings


def test_service_listeners_are_reported() -> None:
    class WebConfig(ServiceConfig, kw_only=True):
        host: str = "127.0.0.1"
        port: int = 8000

    assert exposed(posture.check_service("study", WebConfig())) == []
    found = exposed(posture.check_service("study", WebConfig(host="0.0.0.0", metrics_host="0.0.0.0", metrics_port=9464)))
    assert found == [
        "services.study.metrics_host: /metrics of study on 0.0.0.0:9464 is reachable from other machines and has no authentication",
        "services.study.host: the web app of study on 0.0.0.0:8000 is reachable from other machines and has no authentication",
    ]
    assert exposed(posture.check_service("policy", ServiceConfig(metrics_host="0.0.0.0", metrics_port=-1))) == []  # /metrics off


def test_the_deploy_routers_posture() -> None:
    onboard = posture.check_router(router_config(DEPLOY / "zenoh" / "onboard-router.json5"))
    assert exposed(onboard) == []
    assert any(f.level == "ok" and "over TLS, clients authenticated" in f.what for f in onboard)
    # the compose router relies on the Docker network: the doctor says so, it does not hide it
    compose = exposed(posture.check_router(router_config(DEPLOY / "zenoh" / "router.json5")))
    assert any("clear text" in f for f in compose) and any("anyone who reaches" in f for f in compose)


def test_doctor_command(tmp_path: Path, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch) -> None:
    for name in ("TELEASSIST_BUS_MODE", "TELEASSIST_BUS_CONNECT", "TELEASSIST_BUS_PASSWORD"):
        monkeypatch.delenv(name, raising=False)
    safe = tmp_path / "safe.toml"
    safe.write_text('session = "s1"\n')
    assert main(["doctor", "--config", str(safe)]) == 0
    assert "0 exposed" in capsys.readouterr().out
    risky = tmp_path / "risky.toml"
    risky.write_text(
        'session = "s1"\n[bus]\nmode = "client"\nconnect = ["tcp/192.0.2.10:7447"]\npassword = "hunter2"\nusername = "lab"\nmulticast_scouting = true\n'
    )
    assert main(["doctor", "--config", str(risky), "--router", str(DEPLOY / "zenoh" / "onboard-router.json5"), "--quiet"]) == 1
    out = capsys.readouterr().out
    assert "EXPOSED  bus.connect" in out and "crosses the network in clear text" in out
    assert "EXPOSED  bus.multicast_scouting" in out
    assert "warning  bus.password" in out and "TELEASSIST_BUS_PASSWORD" in out
    assert "3 exposed" not in out and "2 exposed" in out
    # the environment counts, as the services read it
    monkeypatch.setenv("TELEASSIST_BUS_MODE", "client")
    monkeypatch.setenv("TELEASSIST_BUS_CONNECT", "tcp/198.51.100.7:7447")
    assert main(["doctor", "--config", str(safe), "--quiet"]) == 1
    assert "tcp/198.51.100.7:7447" in capsys.readouterr().out


# --- participant data -------------------------------------------------------------------------
def test_no_lake_schema_has_a_column_for_identity() -> None:
    for stream in Stream:
        names = set(arrow.stream_schema(stream).names)
        assert not names & posture.PERSONAL_COLUMNS, f"{stream.value}: {names & posture.PERSONAL_COLUMNS}"
    for cls in MESSAGE_TYPES:
        for field in msgspec.structs.fields(cls):
            assert field.name not in posture.PERSONAL_COLUMNS, f"{cls.__name__}.{field.name}"


def _lake_with(tmp_path: Path, participants: list[str]) -> Path:
    rows = []
    for i, p in enumerate(participants):
        msg = TrialEvent(kind="start", trial_id=f"t{i}", participant=p, session="s1", source="test", seq=i)
        rows.append((keys.key("s1", Stream.TRIAL), time.time_ns(), msg))
    table = arrow.to_table(Stream.TRIAL, rows)
    layout.write_atomic(
        layout.partition_dir(tmp_path, Stream.TRIAL, "s1") / layout.part_name(1, "test", 0), lambda tmp: pq.write_table(table, tmp)
    )
    return tmp_path


def test_participant_ids_in_a_lake_must_be_pseudonyms(tmp_path: Path) -> None:
    assert exposed(posture.check_lake(_lake_with(tmp_path / "ok", ["P01", "002", "site-a.17"]))) == []
    found = exposed(posture.check_lake(_lake_with(tmp_path / "bad", ["P01", "Jane Doe", "jane@example.org"])))
    assert sorted(found) == sorted(
        f"lake trial.participant: participant id {v!r} is not a pseudonym ({PARTICIPANT_PATTERN})" for v in ("Jane Doe", "jane@example.org")
    )


# --- no pickle --------------------------------------------------------------------------------
_UNSAFE_MODULES = frozenset({"pickle", "cPickle", "_pickle", "dill", "cloudpickle", "joblib", "shelve", "marshal"})
_UNSAFE_CALLS = frozenset({"read_pickle", "load_pickle"})


def unsafe_loads(tree: ast.AST) -> list[str]:
    """Imports of pickle-like modules, ``read_pickle`` calls, ``allow_pickle=True`` and ``torch.load`` without ``weights_only=True``."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [a.name for a in node.names if a.name.split(".")[0] in _UNSAFE_MODULES]
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] in _UNSAFE_MODULES:
            found.append(node.module or "")
        elif isinstance(node, ast.Call):
            name = node.func.attr if isinstance(node.func, ast.Attribute) else node.func.id if isinstance(node.func, ast.Name) else ""
            kwargs = {k.arg: k.value for k in node.keywords}
            if name in _UNSAFE_CALLS:
                found.append(name)
            if isinstance(kwargs.get("allow_pickle"), ast.Constant) and kwargs["allow_pickle"].value is True:
                found.append(f"{name}(allow_pickle=True)")
            if name == "load" and isinstance(node.func, ast.Attribute) and getattr(node.func.value, "id", "") == "torch":
                weights_only = kwargs.get("weights_only")
                if not (isinstance(weights_only, ast.Constant) and weights_only.value is True):
                    found.append("torch.load without weights_only=True")
    return found


def test_the_scanner_finds_pickle_loading() -> None:
    bad = (
        "import pickle\nfrom dill import loads\nimport numpy as np\nnp.load('x', allow_pickle=True)\npd.read_pickle('y')\ntorch.load('m')\n"
    )
    assert unsafe_loads(ast.parse(bad)) == [
        "pickle",
        "dill",
        "load(allow_pickle=True)",
        "read_pickle",
        "torch.load without weights_only=True",
    ]
    assert unsafe_loads(ast.parse("import numpy as np\nnp.load('x')\ntorch.load('m', weights_only=True)\n")) == []


def test_no_pickle_loading_anywhere_in_the_source_tree() -> None:
    files = [p for d in SOURCE_DIRS for p in (REPO / d).rglob("*.py")]
    assert len(files) > 50
    offenders = {
        str(p.relative_to(REPO)): found for p in files if (found := unsafe_loads(ast.parse(p.read_text(encoding="utf-8"), str(p))))
    }
    assert offenders == {}
