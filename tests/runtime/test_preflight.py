"""`up`, `demo` and `run` check every configuration before anything starts: a bad value is one line naming file, table and field, exit 2."""

from __future__ import annotations

from pathlib import Path

import pytest

from teleassist.cli import main

FULL = """
[services.logger]
[services.inference]
[services.policy]
[services.simulator]
[services.adapter]
"""


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text(f'lake = "{tmp_path / "lake"}"\n{text}')
    return path


def error_of(capsys: pytest.CaptureFixture[str], argv: list[str]) -> tuple[int, str]:
    code = main(argv)
    err = capsys.readouterr().err.strip().splitlines()
    return code, err[-1] if err else ""


@pytest.mark.parametrize(
    ("text", "line"),
    [
        ("[services.policy]\nepsilon = 7\n", "[services.policy] epsilon: Expected `float` <= 1.0, got 7"),
        (
            FULL.replace("[services.adapter]", '[services.adapter]\ninterface = "joystik"'),
            "[services.adapter] interface: no interface plugin 'joystik' (did you mean 'joystick'?)",
        ),
        (
            FULL.replace("[services.policy]", '[services.policy]\npolicy = "corective"'),
            "[services.policy] policy: no assistance policy 'corective' (did you mean 'corrective'?)",
        ),
        (
            FULL.replace("[services.adapter]", "[services.adapter]\nconfig = { inner = 2.0 }\n"),
            "[services.adapter] config: interface 'sip_and_puff' configuration: Object contains unknown field `inner`",
        ),
        (
            FULL.replace("[services.simulator]", '[services.simulator]\nschedule = { trials = "no-such-set" }'),
            "[services.simulator.schedule] trials: no trial set 'no-such-set'",
        ),
        (
            FULL.replace("[services.simulator]", '[services.simulator]\nschedule = { conditions = ["none", "fliter"] }'),
            "[services.simulator.schedule] conditions: no assistance policy 'fliter'",
        ),
        (
            FULL.replace("[services.adapter]", '[services.adapter]\nsource = "replay"\nreplay = { source = "tape" }'),
            "[services.adapter.replay] source: no replay source 'tape'",
        ),
        (
            FULL.replace("[services.adapter]", "[services.adapter]\nsynthetic = { etaum = 0.3 }"),
            "[services.adapter.synthetic] etaum: unknown field",
        ),
    ],
)
def test_up_refuses_a_bad_value_before_starting_anything(tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, line: str) -> None:
    path = write(tmp_path, text)
    code, err = error_of(capsys, ["up", "--config", str(path), "--duration", "1"])
    assert code == 2 and err.startswith(f"teleassist: error: {path}: ") and line in err, err
    assert not (tmp_path / "lake").exists() and not (tmp_path / ".teleassist").exists()  # nothing started


def test_demo_and_run_check_the_same_way(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, "[services.policy]\nepsilon = 7\n")
    code, err = error_of(capsys, ["demo", "--config", str(path), "--duration", "1"])
    assert code == 2 and err.endswith("[services.policy] epsilon: Expected `float` <= 1.0, got 7")
    code, err = error_of(capsys, ["run", "policy", "--config", str(path)])
    assert code == 2 and err.endswith("[services.policy] epsilon: Expected `float` <= 1.0, got 7")
    code, err = error_of(capsys, ["run", "policy", "--set", "epsilon=2"])
    assert code == 2 and err.endswith("[services.policy] epsilon: Expected `float` <= 1.0, got 2 (from --set epsilon)")


def test_a_stage_whose_interface_no_adapter_serves_is_an_error_naming_both(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = write(tmp_path, FULL.replace("[services.adapter]", '[services.adapter]\ninterface = "joystick"'))
    code, err = error_of(capsys, ["up", "--config", str(path), "--duration", "1"])
    assert code == 2
    assert err == (
        f"teleassist: error: {path}: [services.inference] interface: 'sip_and_puff' (instance sip_and_puff) is served by no adapter "
        "of the session: [services.adapter] serves 'joystick' (instance joystick); name the session's interface once "
        '(interface = "joystick" at the top of the file, or --interface joystick)'
    )
    code, err = error_of(capsys, ["run", "policy", "--config", str(path)])  # one stage alone is checked against the file's adapters
    assert code == 2 and "[services.policy] interface: 'sip_and_puff' (instance sip_and_puff) is served by no adapter" in err


def test_one_choice_of_interface_makes_every_stage_agree(tmp_path: Path) -> None:
    from teleassist.runtime.config import load_deployment
    from teleassist.runtime.preflight import check_deployment

    path = write(tmp_path, FULL)
    deployment = load_deployment(path, environ={}, overrides={"interface": "head_array"})
    configs = check_deployment(deployment, list(deployment.services), environ={})
    assert {name: getattr(cfg, "interface", None) for name, cfg in configs.items()} == {
        "logger": None,
        "inference": "head_array",
        "policy": "head_array",
        "simulator": "head_array",
        "adapter": "head_array",
    }


def test_two_interfaces_in_one_session_each_served(tmp_path: Path) -> None:
    """A head array for motion plus a sip-and-puff for mode switching: every stage instance names its own, each has its adapter."""
    from teleassist.errors import ConfigError
    from teleassist.runtime.config import load_deployment
    from teleassist.runtime.preflight import check_deployment

    two = (
        FULL
        + '[services.adapter-snp]\nservice = "adapter"\ninterface = "sip_and_puff"\n'
        + '[services.policy-snp]\nservice = "policy"\ninterface = "sip_and_puff"\n'
    )
    path = write(tmp_path, 'interface = "head_array"\n' + two)
    deployment = load_deployment(path, environ={})
    assert check_deployment(deployment, list(deployment.services), environ={})["policy-snp"].interface == "sip_and_puff"  # type: ignore[attr-defined]
    path = write(
        tmp_path,
        'interface = "head_array"\n'
        + two.replace(
            '[services.policy-snp]\nservice = "policy"\ninterface = "sip_and_puff"',
            '[services.policy-snp]\nservice = "policy"\ninterface = "joystick"',
        ),
    )
    with pytest.raises(ConfigError, match=r"\[services.policy-snp\] interface: 'joystick' \(instance joystick\) is served by no adapter"):
        check_deployment(load_deployment(path, environ={}), ["policy-snp"], environ={})


def test_an_adapter_no_stage_serves_is_an_error_too(capsys: pytest.CaptureFixture[str]) -> None:
    """The README's old recipe: only the adapter changed its interface, and the robot would never get a command."""
    code, err = error_of(capsys, ["run", "adapter", "--set", "interface=joystick", "--set", "source=device"])
    assert code == 2
    assert err.startswith(
        "teleassist: error: the embedded default configuration: [services.adapter] interface: 'joystick' (instance joystick) is served "
        "by no stage of the session: [services.inference] serves 'sip_and_puff' (instance sip_and_puff); "
    ) and err.endswith('(interface = "joystick" at the top of the file, or --interface joystick)')
