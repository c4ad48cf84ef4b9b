"""Configuration: one TOML file for a whole deployment, overridden by environment and flags.

Layout of the file (see ``teleassist/runtime/default.toml``)::

    session = "demo"            # session id (key-expression safe)
    lake = "lake"               # where the logger writes
    interface = "sip_and_puff"  # the session's interface plugin: every stage follows it
    [bus]                       # teleassist.bus.BusConfig
    mode = "peer"
    [services.policy]           # one table per service instance; the key is the instance name
    service = "policy"          # the service kind (defaults to the instance name)
    policy = "corrective"       # the kind's own fields, validated by its Config Struct

Precedence, lowest first: the Struct defaults, the file, environment variables,
command-line flags. The top-level ``interface`` is chosen once for the whole
session: every service whose configuration has an ``interface`` field (adapter,
inference, policy, simulator, study) takes it unless its own table, environment
or flags name another (a set-up with several interface instances).
Environment: ``TELEASSIST_SESSION``, ``TELEASSIST_LAKE``, ``TELEASSIST_INTERFACE``,
``TELEASSIST_BUS_<FIELD>`` (lists comma-separated) and
``TELEASSIST__<INSTANCE>__<FIELD>`` for one service instance (``__<FIELD>``
again for a field of a nested table, as ``--set TABLE.FIELD=VALUE`` does). A value from the
environment or a ``--set FIELD=VALUE`` flag is read as a TOML value when it
parses as one (``0.8``, ``true``, ``["a", "b"]``) and as a string otherwise.
"""

from __future__ import annotations

import copy
import os
import tomllib
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, TypeVar

import msgspec

from teleassist.bus.config import BusConfig
from teleassist.errors import ConfigError
from teleassist.schemas import keys

S = TypeVar("S", bound=msgspec.Struct)

ENV_PREFIX = "TELEASSIST_"

Seconds = Annotated[float, msgspec.Meta(ge=0.0, le=3600.0, description="A duration in seconds.")]
Range = Annotated[tuple[float, float], msgspec.Meta(description="A (low, high) range, drawn uniformly.")]
Probability = Annotated[float, msgspec.Meta(ge=0.0, le=1.0)]
InputAge = Annotated[
    float,
    msgspec.Meta(gt=0.0, le=10.0, description="Wall clock: how old (since its raw sample) input may be when it is acted on, seconds."),
]
"""Field types the services' configurations share."""


class ServiceConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Fields every service has; a service kind's Config subclasses this."""

    service: str = ""
    """The service kind (defaults to the instance name)."""
    enabled: bool = True
    """``teleassist up`` skips disabled instances."""
    metrics_host: str = "127.0.0.1"
    """Address of the Prometheus /metrics endpoint. Loopback unless you mean to expose it."""
    metrics_port: Annotated[int, msgspec.Meta(ge=-1, le=65535)] = 0
    """Port of /metrics; 0 picks a free one (logged at start), -1 disables the endpoint."""
    heartbeat_interval_s: Annotated[float, msgspec.Meta(gt=0.0, le=10.0)] = 0.05
    """Heartbeat period, seconds; the simulator's watchdog trips after 200 ms without input."""
    log_level: Literal["debug", "info", "warning", "error"] = "info"
    """Log level of this service."""
    nice: Annotated[int, msgspec.Meta(ge=-20, le=19)] = 0
    """Added to the niceness the service's process starts with (a co-located group takes its stages' lowest):
    above 0 it leaves the cores to the others when they are short (the logger's default, 10: the lake yields to
    the control path); below 0 needs CAP_SYS_NICE, and without it the service says so and runs as it is."""


DEFAULT_INTERFACE = "sip_and_puff"
"""The session's interface when the file names none."""
INTERFACE_FIELD = "interface"
"""The field of a service configuration that names its interface plugin; the deployment's ``interface`` fills it."""


class DeploymentConfig(msgspec.Struct, kw_only=True, forbid_unknown_fields=True, dict=True):
    """The whole file."""

    session: str = "default"
    lake: str = "lake"
    interface: str = DEFAULT_INTERFACE
    """The session's interface plugin, chosen once: every stage whose own table does not name one follows it."""
    bus: BusConfig = msgspec.field(default_factory=BusConfig)
    services: dict[str, dict[str, Any]] = {}

    def __post_init__(self) -> None:
        try:
            keys.check_segment(self.session, "session id")
            for name in self.services:
                keys.check_segment(name, "service instance name")
        except ValueError as exc:
            raise msgspec.ValidationError(str(exc)) from None

    def kind_of(self, instance: str) -> str:
        return str(self.services.get(instance, {}).get("service") or instance)

    @property
    def origin(self) -> str:
        """Where the deployment was read from, for error messages: its file, or the embedded default."""
        return str(self.__dict__.get("_origin", "the deployment configuration"))


def default_config_path() -> Path:
    """The embedded default: all services on loopback Zenoh, lake in ./lake."""
    return Path(str(resources.files("teleassist.runtime").joinpath("default.toml")))


def parse_value(text: str) -> Any:
    """A flag or environment value: TOML if it parses as a TOML value, else the plain string."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def _env_bus(environ: Mapping[str, str]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for field in msgspec.structs.fields(BusConfig):
        raw = environ.get(f"{ENV_PREFIX}BUS_{field.name.upper()}")
        if raw is None:
            continue
        out[field.name] = [v.strip() for v in raw.split(",") if v.strip()] if field.name in ("listen", "connect") else parse_value(raw)
    return out


def load_deployment(
    path: Path | None, *, environ: Mapping[str, str] | None = None, overrides: Mapping[str, Any] | None = None
) -> DeploymentConfig:
    """Read and validate a deployment file (the embedded default when ``path`` is None)."""
    environ = os.environ if environ is None else environ
    path = path or default_config_path()
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"configuration file {path} does not exist") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    for key in ("session", "lake", "interface"):
        if f"{ENV_PREFIX}{key.upper()}" in environ:
            data[key] = environ[f"{ENV_PREFIX}{key.upper()}"]
    bus = dict(data.get("bus", {}))
    bus.update(_env_bus(environ))
    for key, value in (overrides or {}).items():
        if key.startswith("bus."):
            bus[key[4:]] = value
        else:
            data[key] = value
    data["bus"] = bus
    try:
        deployment = msgspec.convert(data, DeploymentConfig, strict=False)
    except msgspec.ValidationError as exc:
        raise ConfigError(f"{path}: {exc}") from None
    deployment.__dict__["_origin"] = str(path) if path != default_config_path() else "the embedded default configuration"
    return deployment


def service_config(
    deployment: DeploymentConfig,
    instance: str,
    config_type: type[S],
    *,
    environ: Mapping[str, str] | None = None,
    settings: Sequence[str] = (),
) -> S:
    """The validated config of one service instance: the deployment's ``interface`` < file table < environment < ``--set`` flags.

    A bad value is a :class:`ConfigError` naming the file, the table and the field
    (and the environment variable or flag when the value came from one).
    """
    environ = os.environ if environ is None else environ
    data = copy.deepcopy(dict(deployment.services.get(instance, {})))
    given: dict[str, str] = {}  # top-level field -> where a value other than the file's came from
    prefix = f"{ENV_PREFIX}_{instance.upper().replace('-', '_').replace('.', '_')}__"
    for name, raw in environ.items():
        if name.startswith(prefix):
            path = name[len(prefix) :].lower().split("__")
            _set_path(data, path, parse_value(raw))
            given[path[0]] = name
    for setting in settings:
        field, sep, raw = setting.partition("=")
        if not sep or not field.strip():
            raise ConfigError(f"--set expects FIELD=VALUE, got {setting!r}")
        path = field.strip().split(".")
        _set_path(data, path, parse_value(raw.strip()))
        given[path[0]] = f"--set {field.strip()}"
    if INTERFACE_FIELD in config_type.__struct_fields__ and INTERFACE_FIELD not in data:
        data[INTERFACE_FIELD] = deployment.interface
        given[INTERFACE_FIELD] = "the session's interface"
    try:
        return msgspec.convert(data, config_type, strict=False)
    except msgspec.ValidationError as exc:
        raise ConfigError(invalid_field(deployment.origin, instance, str(exc), given, data)) from None


def invalid_field(
    origin: str, instance: str, message: str, given: Mapping[str, str] | None = None, data: Mapping[str, Any] | None = None
) -> str:
    """One line for a value msgspec refused: ``lab.toml: [services.policy] epsilon: Expected `float` <= 1.0, got 7``."""
    text, _, where = message.partition(" - at `$")
    path = [p for p in where.rstrip("`").split(".") if p] if where else []
    unknown = text.startswith("Object contains unknown field ")
    if unknown:
        path.append(text.removeprefix("Object contains unknown field ").strip("`"))
        text = "unknown field"
    elif path and data is not None and ", got" not in text:
        value: Any = data
        for part in path:
            value = value.get(part) if isinstance(value, Mapping) else None
        if value is not None:
            text += f", got {value!r}"
    table = ".".join(["services", instance, *path[:-1]])
    field = path[-1] if path else ""
    source = (given or {}).get(path[0], "") if path else ""
    via = f" (from {source})" if source and not unknown else ""
    return f"{origin}: [{table}] {field}: {text}{via}" if field else f"{origin}: [{table}] {text}"


def _set_path(data: dict[str, Any], path: list[str], value: Any) -> None:
    """Set a field of a nested table: ``replay.subject`` (flag) or ``REPLAY__SUBJECT`` (environment) is the ``subject`` of the ``replay`` table."""
    for part in path[:-1]:
        inner = data.get(part)
        if not isinstance(inner, dict):
            inner = data[part] = {}
        data = inner
    data[path[-1]] = value
