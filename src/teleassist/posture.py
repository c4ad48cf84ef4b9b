"""Security posture of a deployment: what it exposes beyond this machine, and whether that is protected.

``teleassist doctor`` prints these findings. Three levels:

* ``exposed``: reachable from other machines without protection (clear text,
  no authentication, announced by multicast): the doctor exits non-zero;
* ``warning``: protected, but weaker than it should be (a password in the
  file, a private key readable by others, no access control on a router);
* ``ok``: loopback only, or protected by TLS and authentication.

Everything is read from the configuration as the services would see it
(file, then environment), and every surface is reported, so a lab can see at
a glance what a deployment opens: bus endpoints, /metrics endpoints, the web
app, the router's listeners.
"""

from __future__ import annotations

import ipaddress
import json
import os
import stat
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import msgspec

from teleassist.bus.config import BusConfig

Level = Literal["exposed", "warning", "ok"]

_ENCRYPTED = frozenset({"tls", "quic"})
_LOCAL_ONLY = frozenset({"unixsock-stream", "unixpipe"})


@dataclass(frozen=True)
class Finding:
    level: Level
    where: str
    """The configuration path, e.g. ``bus.connect`` or ``services.policy.metrics_host``."""
    what: str
    fix: str = ""


def is_loopback(host: str) -> bool:
    """True for loopback addresses and ``localhost``; an unspecified address (0.0.0.0, ::) listens everywhere."""
    host = host.strip("[]")
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False  # a host name: another machine


def split_endpoint(endpoint: str) -> tuple[str, str]:
    """(protocol, host) of a Zenoh locator such as ``tls/10.0.0.5:7447#iface=eth0``."""
    proto, _, rest = endpoint.partition("/")
    address = rest.split("#", 1)[0].split("?", 1)[0]
    host = address.rsplit(":", 1)[0] if ":" in address and not address.endswith("]") else address
    return proto, host


def endpoint_is_local(endpoint: str) -> bool:
    proto, host = split_endpoint(endpoint)
    return proto in _LOCAL_ONLY or is_loopback(host)


# --- the bus of the services -------------------------------------------------------------------
def check_bus(bus: BusConfig, *, raw: Mapping[str, Any] | None = None, where: str = "bus") -> list[Finding]:
    """Findings for a service-side bus configuration; ``raw`` is the file's own [bus] table (before the environment)."""
    out: list[Finding] = []
    if bus.multicast_scouting:
        out.append(
            Finding(
                "exposed",
                f"{where}.multicast_scouting",
                "multicast scouting announces the bus on every network interface",
                "multicast_scouting = false",
            )
        )
    if bus.mode == "peer":
        listen, connect = bus.endpoints()
        for ep in listen:
            if endpoint_is_local(ep):
                out.append(Finding("ok", f"{where}.listen", f"peer mode listens on {ep} (this machine only)"))
            else:
                out.append(
                    Finding(
                        "exposed",
                        f"{where}.listen",
                        f"peer mode listens on {ep}: anyone who reaches it joins the bus, in clear text",
                        'keep peers on loopback; across machines use mode = "client" with a TLS router',
                    )
                )
        for ep in connect:
            if not endpoint_is_local(ep):
                out.append(
                    _clear_text(ep, where)
                    if split_endpoint(ep)[0] not in _ENCRYPTED
                    else Finding("ok", f"{where}.connect", f"connects to peer {ep} over TLS")
                )
        return out
    authenticated = bool(bus.username) or bool(bus.tls_cert)
    for ep in bus.connect:
        if endpoint_is_local(ep):
            out.append(Finding("ok", f"{where}.connect", f"client of the router at {ep} (this machine only)"))
            continue
        if split_endpoint(ep)[0] not in _ENCRYPTED:
            out.append(_clear_text(ep, where))
        elif not authenticated:
            out.append(
                Finding(
                    "exposed",
                    f"{where}.connect",
                    f"client of the router at {ep} without a user or client certificate: that router must let anyone in",
                    "set bus.username (password in TELEASSIST_BUS_PASSWORD) or tls_cert/tls_key",
                )
            )
        else:
            out.append(Finding("ok", f"{where}.connect", f"client of the router at {ep} over TLS, authenticated"))
    if raw and raw.get("password"):
        out.append(
            Finding(
                "warning",
                f"{where}.password",
                "the bus password is written in the configuration file",
                "remove it from the file and set TELEASSIST_BUS_PASSWORD",
            )
        )
    if bus.tls_key:
        out.extend(_key_file(bus.tls_key, f"{where}.tls_key"))
    return out


def _clear_text(ep: str, where: str) -> Finding:
    return Finding(
        "exposed",
        f"{where}.connect",
        f"bus traffic to {ep} crosses the network in clear text",
        f"use tls/{ep.partition('/')[2]} with a router configured for TLS",
    )


def _key_file(path: str, where: str) -> list[Finding]:
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return [Finding("warning", where, f"private key {path} is not readable here")]
    if mode & (stat.S_IRGRP | stat.S_IROTH):
        return [Finding("warning", where, f"private key {path} is readable by other users", f"chmod 600 {path}")]
    return []


# --- the services' own listeners ---------------------------------------------------------------
def host_fields(config: msgspec.Struct) -> Iterable[tuple[str, str, int | None]]:
    """(field, host, port) of every listening address a service config has: ``host``/``*_host`` fields with their ``port``/``*_port``."""
    for field in msgspec.structs.fields(config):
        if field.name == "host" or field.name.endswith("_host"):
            value = getattr(config, field.name)
            if isinstance(value, str):
                prefix = field.name[: -len("host")]
                port = getattr(config, f"{prefix}port", None)
                yield field.name, value, port if isinstance(port, int) else None


def check_service(instance: str, config: msgspec.Struct) -> list[Finding]:
    out = []
    for field, host, port in host_fields(config):
        where = f"services.{instance}.{field}"
        if port is not None and port < 0:
            continue  # the endpoint is disabled
        shown = f"{host}:{port if port else '<free port>'}"
        what = "/metrics" if field == "metrics_host" else "the web app" if field == "host" else field
        if is_loopback(host):
            out.append(Finding("ok", where, f"{what} of {instance} on {shown} (this machine only)"))
        else:
            out.append(
                Finding(
                    "exposed",
                    where,
                    f"{what} of {instance} on {shown} is reachable from other machines and has no authentication",
                    f'{field} = "127.0.0.1" (or a reverse proxy with TLS and login)',
                )
            )
    return out


def check_deployment(path: Path | None, *, environ: Mapping[str, str] | None = None) -> list[Finding]:
    """Every finding for one deployment file (the embedded default when ``path`` is None), as the services see it."""
    import tomllib

    from teleassist.errors import PluginError
    from teleassist.runtime.config import default_config_path, load_deployment, service_config
    from teleassist.runtime.service import service_classes

    deployment = load_deployment(path, environ=environ)
    raw = tomllib.loads((path or default_config_path()).read_text(encoding="utf-8"))
    out = check_bus(deployment.bus, raw=raw.get("bus", {}))
    try:
        classes = service_classes()
    except PluginError as exc:
        return [*out, Finding("warning", "services", f"services not checked: {exc}")]
    for instance, table in deployment.services.items():
        if not table.get("enabled", True):
            continue
        kind = deployment.kind_of(instance)
        if kind not in classes:
            out.append(
                Finding("warning", f"services.{instance}", f"service kind {kind!r} is not installed here; its listeners were not checked")
            )
            continue
        out.extend(check_service(instance, service_config(deployment, instance, classes[kind].Config, environ=environ)))
    return out


# --- a router (zenohd's JSON5 configuration) ----------------------------------------------------
def _get(conf: Any, path: str) -> Any:
    return json.loads(conf.get_json(path) or "null")


def check_router(conf: Any, *, where: str = "router") -> list[Finding]:
    """Findings for a router's zenoh.Config (from ``teleassist.runtime.router.router_config``)."""
    out: list[Finding] = []
    if _get(conf, "scouting/multicast/enabled") is not False:  # unset means Zenoh's default: on
        out.append(
            Finding(
                "exposed",
                f"{where} scouting.multicast.enabled",
                "the router announces itself by UDP multicast on every interface",
                "scouting: { multicast: { enabled: false } }",
            )
        )
    tls = _get(conf, "transport/link/tls") or {}
    usrpwd = _get(conf, "transport/auth/usrpwd") or {}
    acl = _get(conf, "access_control") or {}
    authenticates = bool(usrpwd.get("dictionary_file")) or bool(tls.get("enable_mtls"))
    remote = False
    for ep in _get(conf, "listen/endpoints") or []:
        if endpoint_is_local(ep):
            out.append(Finding("ok", f"{where} listen", f"listens on {ep} (this machine only)"))
            continue
        remote = True
        proto = split_endpoint(ep)[0]
        if proto not in _ENCRYPTED:
            out.append(
                Finding(
                    "exposed",
                    f"{where} listen",
                    f"listens on {ep} in clear text",
                    "listen on tls/… with transport.link.tls.listen_certificate and listen_private_key",
                )
            )
        elif not (tls.get("listen_certificate") and tls.get("listen_private_key")):
            out.append(
                Finding("exposed", f"{where} transport.link.tls", f"listens on {ep} but has no listen_certificate/listen_private_key")
            )
        if not authenticates:
            out.append(
                Finding(
                    "exposed",
                    f"{where} transport.auth",
                    f"anyone who reaches {ep} can join: no usrpwd dictionary_file and no mutual TLS",
                    "transport.auth.usrpwd.dictionary_file, or transport.link.tls.enable_mtls",
                )
            )
        elif proto in _ENCRYPTED:
            out.append(Finding("ok", f"{where} listen", f"listens on {ep} over TLS, clients authenticated"))
    if remote and not acl.get("enabled"):
        out.append(
            Finding(
                "warning",
                f"{where} access_control",
                "no access control: every authenticated client may publish commands",
                "access_control.enabled = true (see deploy/zenoh/onboard-router.json5)",
            )
        )
    if tls.get("listen_private_key"):
        out.extend(_key_file(tls["listen_private_key"], f"{where} transport.link.tls.listen_private_key"))
    admin = _get(conf, "adminspace") or {}
    if admin.get("enabled") and (admin.get("permissions") or {}).get("write"):
        out.append(
            Finding(
                "exposed",
                f"{where} adminspace",
                "the admin space is writable: a client can reconfigure the router",
                "adminspace.permissions.write = false",
            )
        )
    rest = (_get(conf, "plugins") or {}).get("rest")
    if rest is not None:
        port = str(rest.get("http_port", ""))
        host = port.rsplit(":", 1)[0] if ":" in port else "0.0.0.0"
        if not is_loopback(host):
            out.append(
                Finding(
                    "exposed",
                    f"{where} plugins.rest",
                    f"the REST plugin serves the bus over plain HTTP on {port}",
                    'remove the plugin, or http_port: "127.0.0.1:8000"',
                )
            )
    return out


# --- participant data ---------------------------------------------------------------------------
PERSONAL_COLUMNS = frozenset(
    {
        "name",
        "first_name",
        "last_name",
        "full_name",
        "given_name",
        "family_name",
        "surname",
        "participant_name",
        "email",
        "phone",
        "address",
        "birth_date",
        "date_of_birth",
        "dob",
        "ssn",
    }
)
"""Column names that would hold a person's identity; no lake schema may have one."""


def check_lake(lake: Path) -> list[Finding]:
    """Participant ids in a lake that are not pseudonyms, and columns that would hold identities."""
    import duckdb

    from teleassist.lake import layout
    from teleassist.model.user_model import PARTICIPANT_PATTERN
    from teleassist.schemas import Stream

    out: list[Finding] = []
    con = duckdb.connect()
    for stream in Stream:
        if not any(layout.parts(lake, stream)):
            continue
        glob = layout.glob(lake, stream)
        columns = [r[0] for r in con.execute("SELECT name FROM parquet_schema(?)", [glob]).fetchall()]
        for col in sorted(PERSONAL_COLUMNS.intersection(columns)):
            out.append(
                Finding(
                    "exposed",
                    f"lake {stream.value}.{col}",
                    f"column {col!r} holds personal identity",
                    "store pseudonymous participant ids only",
                )
            )
        if "participant" in columns:
            bad = con.execute(
                "SELECT DISTINCT participant FROM read_parquet(?, hive_partitioning = true, union_by_name = true) "
                "WHERE participant <> '' AND NOT regexp_full_match(participant, ?) LIMIT 5",
                [glob, PARTICIPANT_PATTERN.strip("^$")],
            ).fetchall()
            for (value,) in bad:
                out.append(
                    Finding(
                        "exposed",
                        f"lake {stream.value}.participant",
                        f"participant id {value!r} is not a pseudonym ({PARTICIPANT_PATTERN})",
                        "re-key the data with pseudonymous ids",
                    )
                )
    return out


def exposed(findings: Iterable[Finding]) -> bool:
    return any(f.level == "exposed" for f in findings)
