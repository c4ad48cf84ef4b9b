"""Deployment and service configuration: precedence, validation errors that say what and where."""

from __future__ import annotations

from pathlib import Path

import pytest

from teleassist.errors import ConfigError
from teleassist.runtime.config import ServiceConfig, load_deployment, parse_value, service_config


class PolicyLike(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    policy: str = "none"
    epsilon: float = 0.9


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "t.toml"
    p.write_text(text)
    return p


def test_precedence_defaults_file_environment_flags(tmp_path: Path) -> None:
    path = write(tmp_path, 'session = "s1"\n[services.policy]\npolicy = "filter"\nepsilon = 0.5\n')
    dep = load_deployment(path, environ={})
    assert service_config(dep, "policy", PolicyLike, environ={}).epsilon == 0.5
    env = {"TELEASSIST__POLICY__EPSILON": "0.7"}
    assert service_config(dep, "policy", PolicyLike, environ=env).epsilon == 0.7
    cfg = service_config(dep, "policy", PolicyLike, environ=env, settings=["epsilon=0.8", "policy=corrective"])
    assert (cfg.epsilon, cfg.policy) == (0.8, "corrective")


def test_environment_overrides_session_and_bus(tmp_path: Path) -> None:
    dep = load_deployment(
        write(tmp_path, 'session = "a"\n'),
        environ={
            "TELEASSIST_SESSION": "b",
            "TELEASSIST_BUS_MODE": "client",
            "TELEASSIST_BUS_CONNECT": "tcp/10.0.0.2:7447, tcp/10.0.0.3:7447",
        },
    )
    assert dep.session == "b" and dep.bus.mode == "client" and dep.bus.connect == ["tcp/10.0.0.2:7447", "tcp/10.0.0.3:7447"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('session = "a/b"\n', "invalid session id 'a/b'"),
        ('[bus]\nmode = "mesh"\n', "Invalid enum value 'mesh' - at `$.bus.mode`"),
        ('[bus]\nrendezvous = "127.0.0.1:7447"\n', "at `$.bus.rendezvous`"),
        ("[bus]\nlisten_on = []\n", "unknown field `listen_on`"),
        ("session = [\n", "not valid TOML"),
    ],
)
def test_bad_deployment_files_give_one_clear_error(tmp_path: Path, text: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("$", r"\$").replace("[", r"\[").replace("(", r"\(")):
        load_deployment(write(tmp_path, text), environ={})


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        (
            "heartbeat_interval_s=0",
            "[services.policy] heartbeat_interval_s: Expected `float` > 0.0, got 0 (from --set heartbeat_interval_s)",
        ),
        ("heartbeat_interval_s=nan", "[services.policy] heartbeat_interval_s: "),
        ("metrics_port=70000", "[services.policy] metrics_port: Expected `int` <= 65535, got 70000 (from --set metrics_port)"),
        ("epsilon=high", "[services.policy] epsilon: Expected `float`, got `str` (from --set epsilon)"),
        ("epsilon", "--set expects FIELD=VALUE"),
        ("colour=red", "[services.policy] colour: unknown field"),
    ],
)
def test_bad_service_settings_name_the_file_the_table_and_the_field(tmp_path: Path, setting: str, message: str) -> None:
    path = write(tmp_path, "")
    dep = load_deployment(path, environ={})
    with pytest.raises(ConfigError) as err:
        service_config(dep, "policy", PolicyLike, environ={}, settings=[setting])
    assert message in str(err.value) and (setting == "epsilon" or str(err.value).startswith(f"{path}: "))


def test_a_bad_value_in_a_nested_table_names_that_table(tmp_path: Path) -> None:
    from teleassist.services.adapter.config import AdapterConfig

    path = write(tmp_path, "[services.adapter.synthetic]\neta_um = 3\n")
    with pytest.raises(ConfigError) as err:
        service_config(load_deployment(path, environ={}), "adapter", AdapterConfig, environ={})
    assert str(err.value) == f"{path}: [services.adapter.synthetic] eta_um: Expected `float` <= 1.0, got 3"
    env = {"TELEASSIST__ADAPTER__SYNTHETIC__ETA_UM": "2"}
    with pytest.raises(ConfigError) as err:
        service_config(load_deployment(path, environ={}), "adapter", AdapterConfig, environ=env)
    assert str(err.value).endswith("eta_um: Expected `float` <= 1.0, got 2 (from TELEASSIST__ADAPTER__SYNTHETIC__ETA_UM)")


class Stage(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    interface: str = "sip_and_puff"
    name: str = ""


def test_the_session_names_its_interface_once_and_a_stage_may_name_its_own(tmp_path: Path) -> None:
    path = write(tmp_path, 'interface = "joystick"\n[services.policy]\n[services.left]\nservice = "policy"\ninterface = "head_array"\n')
    dep = load_deployment(path, environ={})
    assert service_config(dep, "policy", Stage, environ={}).interface == "joystick"
    assert service_config(dep, "left", Stage, environ={}).interface == "head_array"  # a set-up with two interfaces
    assert service_config(dep, "policy", Stage, environ={}, settings=["interface=sip_and_puff"]).interface == "sip_and_puff"
    assert service_config(dep, "policy", PolicyLike, environ={}) == PolicyLike()  # a service without the field is untouched
    assert load_deployment(path, environ={"TELEASSIST_INTERFACE": "head_array"}).interface == "head_array"
    assert load_deployment(path, environ={}, overrides={"interface": "sip_and_puff"}).interface == "sip_and_puff"  # --interface
    assert load_deployment(None, environ={}).interface == "sip_and_puff"


def test_values_parse_as_toml_when_they_can() -> None:
    assert parse_value("0.8") == 0.8 and parse_value("true") is True and parse_value('["a", "b"]') == ["a", "b"]
    assert parse_value("corrective") == "corrective" and parse_value("tcp/127.0.0.1:7447") == "tcp/127.0.0.1:7447"


def test_missing_file_is_a_config_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        load_deployment(tmp_path / "nope.toml", environ={})
