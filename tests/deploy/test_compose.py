"""deploy/: the compose file, the Dockerfile, Prometheus and Grafana, checked against the installed teleassist.

There is no Docker engine here, so every container's command line and
healthcheck is parsed by the real `teleassist` parser, its environment is
applied to the real configuration loader, and its service kind must be
installed; volumes, ports, the router endpoint and the scrape targets must
agree with each other.
"""

from __future__ import annotations

import itertools
import json
import re
import shutil
import subprocess
import sys
import tomllib
import zipfile
from fnmatch import fnmatch
from importlib.metadata import version
from pathlib import Path
from typing import Any

import pytest
import yaml
from deploy_helpers import DEPLOY, REPO

from teleassist.cli import build_parser
from teleassist.runtime.config import ENV_PREFIX, load_deployment, service_config
from teleassist.runtime.router import listen_endpoints, router_config
from teleassist.runtime.service import service_classes

COMPOSE = yaml.safe_load((DEPLOY / "docker-compose.yml").read_text())
SERVICES: dict[str, dict[str, Any]] = COMPOSE["services"]
METRICS_PORT = 9464
INFRA = {"zenoh-router", "prometheus", "grafana"}
DEFAULT_PROFILES = set((DEPLOY / ".env").read_text().split("COMPOSE_PROFILES=", 1)[1].split()[0].split(","))


def teleassist_services() -> dict[str, dict[str, Any]]:
    return {name: s for name, s in SERVICES.items() if name not in INFRA}


def instance_of(service: dict[str, Any]) -> tuple[str, str]:
    """(kind, instance) of a `teleassist run KIND --instance NAME` container."""
    args = build_parser().parse_args(service["command"])
    return args.service, args.instance


DOTENV = dict(line.split("=", 1) for line in (DEPLOY / ".env").read_text().splitlines() if line and not line.startswith("#"))


def interpolate(value: str) -> str:
    """Compose's ``${VAR:-default}`` with the values of deploy/.env (no other variable is set in CI)."""
    return re.sub(r"\$\{(\w+)(?::-([^}]*))?\}", lambda m: DOTENV.get(m.group(1)) or m.group(2) or "", value)


def env_of(service: dict[str, Any]) -> dict[str, str]:
    return {k: interpolate(str(v)) for k, v in service.get("environment", {}).items()}


def optional(name: str) -> bool:
    """A container only a non-default profile starts."""
    profiles = set(SERVICES[name].get("profiles", []))
    return bool(profiles) and not profiles & DEFAULT_PROFILES


def installed_kind(name: str) -> str:
    """The container's service kind; an optional container's kind may come from a package not installed here (skipped then)."""
    kind, _ = instance_of(SERVICES[name])
    if kind not in service_classes():
        if optional(name):
            pytest.skip(f"{name}: service kind {kind!r} is not installed here; its container is checked where it is")
        raise AssertionError(f"{name}: service kind {kind!r} is not installed (have {sorted(service_classes())})")
    return kind


def test_every_container_outside_the_infrastructure_runs_teleassist() -> None:
    assert set(SERVICES) - set(teleassist_services()) == INFRA
    for name, s in teleassist_services().items():
        assert s["image"].startswith("teleassist:") and s["build"] == {"context": "..", "dockerfile": "deploy/Dockerfile"}, name
        assert s["restart"] == "unless-stopped" and s["read_only"] is True and s["cap_drop"] == ["ALL"], name


def test_the_router_image_is_the_python_package_version() -> None:
    assert SERVICES["zenoh-router"]["image"] == f"eclipse/zenoh:{version('eclipse-zenoh')}"
    for name in ("prometheus", "grafana"):
        assert re.fullmatch(r"[\w./-]+:v?\d+\.\d+\.\d+", SERVICES[name]["image"]), f"{name} must be pinned to a release"


@pytest.mark.parametrize("name", sorted(teleassist_services()))
def test_every_command_and_healthcheck_is_a_real_teleassist_command(name: str) -> None:
    commands = set(build_parser()._subparsers._group_actions[0].choices)  # type: ignore[union-attr]
    s = SERVICES[name]
    assert s["command"][0] == "run" and "run" in commands and "health" in commands
    installed_kind(name)
    _, instance = instance_of(s)
    test = s["healthcheck"]["test"]
    assert test[:3] == ["CMD", "teleassist", "health"]
    health = build_parser().parse_args(test[2:])
    assert health.instances == [instance], f"the healthcheck asks for {health.instances}, the container runs {instance}"


@pytest.mark.parametrize("name", sorted(teleassist_services()))
def test_each_container_configuration_validates_as_the_service_reads_it(name: str) -> None:
    """The container's environment and --set flags on the embedded deployment, through the real loader."""
    s = SERVICES[name]
    kind = installed_kind(name)
    _, instance = instance_of(s)
    env = env_of(s)
    args = build_parser().parse_args(s["command"])
    deployment = load_deployment(None, environ=env)
    assert deployment.bus.mode == "client" and deployment.session == DOTENV["TELEASSIST_SESSION"]
    config = service_config(deployment, instance, service_classes()[kind].Config, environ=env, settings=args.set)
    assert (config.metrics_host, config.metrics_port) == ("0.0.0.0", METRICS_PORT)
    prefix = f"{ENV_PREFIX}_{instance.upper()}__"
    assert all(k.startswith(prefix) for k in env if k.startswith(f"{ENV_PREFIX}_")), f"per-instance variables must name {instance}"


def test_the_bus_endpoint_is_the_router_of_this_file() -> None:
    router = SERVICES["zenoh-router"]
    config_mount = next(v for v in router["volumes"] if v.endswith(":/etc/zenoh/router.json5:ro"))
    conf = router_config(DEPLOY / config_mount.split(":")[0])
    ports = {ep.rsplit(":", 1)[1] for ep in listen_endpoints(conf)}
    for name, s in teleassist_services().items():
        connect = env_of(s)["TELEASSIST_BUS_CONNECT"]
        proto, host_port = connect.split("/", 1)
        host, port = host_port.rsplit(":", 1)
        assert proto == "tcp" and host == "zenoh-router" and port in ports, f"{name}: {connect}"
        assert s["depends_on"], name


def test_volumes_are_declared_used_and_hold_the_data_folders() -> None:
    declared = set(COMPOSE["volumes"])
    used: set[str] = set()
    for name, s in SERVICES.items():
        for v in s.get("volumes", []):
            source, _target = v.split(":")[:2]
            if source.startswith((".", "/")):
                if source.startswith("."):
                    assert (DEPLOY / source).exists(), f"{name}: bind mount {source} does not exist"
                continue
            assert source in declared, f"{name}: volume {source} is not declared"
            used.add(source)
        if name in teleassist_services():
            mounts = {v.split(":")[1] for v in s["volumes"]}
            for key in ("TELEASSIST_LAKE", "TELEASSIST_MODEL_STORE"):
                assert env_of(s)[key] in mounts, f"{name}: {key} is not on a volume"
    assert used == declared


def test_published_ports_are_loopback_only_and_match_what_listens() -> None:
    seen: dict[str, str] = {}
    for name, s in SERVICES.items():
        for p in s.get("ports", []):
            host_ip, host_port, _container_port = p.split(":")
            assert host_ip == "127.0.0.1", f"{name} publishes {p} beyond loopback"
            assert host_port not in seen, f"{name} and {seen.get(host_port)} both publish {host_port}"
            seen[host_port] = name
    study = env_of(SERVICES["study"])
    assert SERVICES["study"]["ports"] == [f"127.0.0.1:{study['TELEASSIST__STUDY__PORT']}:{study['TELEASSIST__STUDY__PORT']}"]
    assert any(ep.endswith(":7447") for ep in listen_endpoints(router_config(DEPLOY / "zenoh" / "router.json5")))


def test_prometheus_scrapes_every_teleassist_container() -> None:
    prom = yaml.safe_load((DEPLOY / "prometheus" / "prometheus.yml").read_text())
    (job,) = prom["scrape_configs"]
    targets = {t for sc in job["static_configs"] for t in sc["targets"]}
    assert targets == {f"{name}:{METRICS_PORT}" for name in teleassist_services()}
    mount = next(v for v in SERVICES["prometheus"]["volumes"] if v.startswith("./prometheus/"))
    assert mount.split(":")[1] in SERVICES["prometheus"]["command"][0]


def default_topology() -> list[tuple[str, str]]:
    """(instance, kind) of the containers `docker compose up` starts with the profiles of .env."""
    out = []
    for s in teleassist_services().values():
        if not set(s.get("profiles", [])) or set(s["profiles"]) & DEFAULT_PROFILES:
            kind, instance = instance_of(s)
            out.append((instance, kind))
    return out


def test_compose_runs_the_embedded_deployment() -> None:
    """`docker compose up` and `teleassist up` (and so `up --profile compose`) start the same services."""
    deployment = load_deployment(None, environ={})
    embedded = [(i, deployment.kind_of(i)) for i, t in deployment.services.items() if t.get("enabled", True)]
    assert sorted(default_topology()) == sorted(embedded)


def test_containers_start_in_the_supervisors_order() -> None:
    """Each default container waits for the one `teleassist up` starts before it (consumers first)."""
    deployment = load_deployment(None, environ={})
    order = [i for i, t in deployment.services.items() if t.get("enabled", True)]
    by_instance = {
        instance_of(s)[1]: name for name, s in teleassist_services().items() if not set(s.get("profiles", [])) - DEFAULT_PROFILES
    }
    for before, after in itertools.pairwise(order):
        assert SERVICES[by_instance[after]]["depends_on"] == {by_instance[before]: {"condition": "service_healthy"}}, after


# --- the image ----------------------------------------------------------------------------------
DOCKERFILE = (DEPLOY / "Dockerfile").read_text()
IGNORED = [line.strip() for line in (REPO / ".dockerignore").read_text().splitlines() if line.strip() and not line.startswith("#")]


def _ignored(rel: str) -> bool:
    return any(fnmatch(rel, pat) or rel.split("/")[0] == pat for pat in IGNORED)


def test_the_dockerfile_is_slim_non_root_and_runs_teleassist() -> None:
    stages = re.findall(r"^FROM (\S+)", DOCKERFILE, re.M)
    assert stages and all(s == "python:${PYTHON_VERSION}-slim" for s in stages)
    assert re.search(r"^ARG PYTHON_VERSION=3\.11$", DOCKERFILE, re.M)
    users = re.findall(r"^USER (\S+)", DOCKERFILE, re.M)
    assert users and users[-1].split(":")[0] not in ("root", "0")
    assert re.findall(r"^ENTRYPOINT (.+)$", DOCKERFILE, re.M)[-1] == '["teleassist"]'
    env = dict(re.findall(r"(TELEASSIST_\w+)=(\S+)", DOCKERFILE))
    for s in teleassist_services().values():
        assert env_of(s)["TELEASSIST_LAKE"] == env["TELEASSIST_LAKE"]


def test_the_image_copies_every_package_folder_and_nothing_ignored() -> None:
    copied = {src.rstrip("/") for src, _ in re.findall(r"^COPY (?!--from)(\S+) (\S+)$", DOCKERFILE, re.M)} | {
        s for line in re.findall(r"^COPY (?!--from)(.+) \./$", DOCKERFILE, re.M) for s in line.split()
    }
    package_dirs = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-dir"].values())
    top = {d.split("/")[0] for d in package_dirs}
    assert top <= copied, f"not copied into the image: {top - copied}"
    for src in copied:
        assert (REPO / src).exists() and not _ignored(src), src
    for must_skip in (".venv", ".git", "lake", "tests"):
        assert _ignored(must_skip)


@pytest.mark.slow
def test_the_build_context_makes_a_complete_wheel(tmp_path: Path) -> None:
    """What the Dockerfile's build stage installs: a wheel from only the copied, non-ignored files."""
    context = tmp_path / "context"
    for src in ("pyproject.toml", "README.md", "src", "schemas", "services", "plugins", "analysis"):
        path = REPO / src
        if path.is_dir():
            shutil.copytree(
                path, context / src, ignore=lambda d, names: [n for n in names if _ignored(str((Path(d) / n).relative_to(REPO)))]
            )
        else:
            context.mkdir(exist_ok=True)
            shutil.copy(path, context / src)
    out = tmp_path / "wheels"
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation", "-w", str(out), str(context)],
        check=True,
        capture_output=True,
    )
    (wheel,) = out.glob("teleassist-*.whl")
    names = set(zipfile.ZipFile(wheel).namelist())
    assert "teleassist/runtime/default.toml" in names and "teleassist/schemas/json/index.json" in names
    entry_points = zipfile.ZipFile(wheel).read(next(n for n in names if n.endswith("entry_points.txt"))).decode()
    for kind in {k for _, k in default_topology()}:
        assert f"\n{kind} = " in entry_points


# --- Grafana ------------------------------------------------------------------------------------
DASHBOARD = json.loads((DEPLOY / "grafana" / "dashboards" / "teleassist.json").read_text())


def dashboard_exprs() -> list[str]:
    return [t["expr"] for p in DASHBOARD["panels"] for t in p.get("targets", [])]


def test_grafana_is_provisioned_with_the_dashboard() -> None:
    ds = yaml.safe_load((DEPLOY / "grafana" / "provisioning" / "datasources" / "prometheus.yml").read_text())["datasources"][0]
    provider = yaml.safe_load((DEPLOY / "grafana" / "provisioning" / "dashboards" / "teleassist.yml").read_text())["providers"][0]
    mounts = dict(v.split(":")[:2] for v in SERVICES["grafana"]["volumes"] if v.startswith("./"))
    assert mounts["./grafana/dashboards"] == provider["options"]["path"]
    assert ds["url"] == "http://prometheus:9090" and "prometheus" in SERVICES
    uids = {t["datasource"]["uid"] for p in DASHBOARD["panels"] for t in p.get("targets", [])}
    assert uids == {ds["uid"]}
    titles = " ".join(p["title"].lower() for p in DASHBOARD["panels"])
    for topic in ("per second", "latency histogram", "interventions", "gaps", "logger lag"):
        assert topic in titles


def metric_names_in(expr: str) -> set[str]:
    return set(re.findall(r"\bteleassist_[a-z0-9_]+", expr))


def test_the_dashboard_shows_what_the_brief_asks_for() -> None:
    names = set().union(*map(metric_names_in, dashboard_exprs()))
    for wanted in (
        "teleassist_pipeline_latency_seconds_bucket",
        "teleassist_bus_decode_errors_total",
        "teleassist_bus_sequence_gaps_total",
        "teleassist_bus_sequence_rejected_total",
        "teleassist_bus_messages_published_total",
        "teleassist_policy_decisions_total",
        "teleassist_logger_backlog_bytes",
    ):
        assert wanted in names
