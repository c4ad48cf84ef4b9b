"""`teleassist plugins list / new / check / play`, in process."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from teleassist.cli import main


def test_list_shows_every_builtin_with_package_version_and_status(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plugins", "list"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()]
    assert rows[0] == ["KIND", "NAME", "PACKAGE", "VERSION", "STATUS", "ENTRY-POINT"]
    names = {r[1]: r for r in rows[1:] if r[0] == "interface"}
    assert names["sip_and_puff"][2:5] == ["teleassist", names["sip_and_puff"][3], "ok"]
    assert {"sip_and_puff", "joystick", "head_array"} <= set(names)


def test_list_as_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plugins", "list", "--kind", "interface", "--json"]) == 0
    rows = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    joystick = next(r for r in rows if r["name"] == "joystick")
    assert joystick == {
        "kind": "interface",
        "name": "joystick",
        "package": "teleassist",
        "version": joystick["version"],
        "entry_point": "teleassist.plugins.joystick:INTERFACE",
        "status": "ok",
        "detail": "",
    }


def test_check_runs_every_rule(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plugins", "check", "head_array"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[-1] == "head_array: 14 of 14 rules passed"
    assert out[0].startswith("PASS  C1")


def test_check_of_an_unknown_interface_fails(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plugins", "check", "joystik"]) == 1
    assert "did you mean 'joystick'?" in capsys.readouterr().out


def test_new_scaffolds_a_package_and_refuses_to_overwrite(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plugins", "new", "chin_switch", "--dir", str(tmp_path)]) == 0
    root = tmp_path / "teleassist-chin-switch"
    assert sorted(str(p.relative_to(root)) for p in root.rglob("*") if p.is_file()) == [
        "README.md",
        "pyproject.toml",
        "src/teleassist_chin_switch/__init__.py",
        "tests/test_chin_switch.py",
    ]
    assert 'chin_switch = "teleassist_chin_switch:INTERFACE"' in (root / "pyproject.toml").read_text()
    capsys.readouterr()
    assert main(["plugins", "new", "chin_switch", "--dir", str(tmp_path)]) == 2
    assert "already exists and is not empty; pass --force" in capsys.readouterr().err
    assert main(["plugins", "new", "Chin-Switch", "--dir", str(tmp_path)]) == 2
    assert "invalid interface name 'Chin-Switch'" in capsys.readouterr().err
    assert main(["plugins", "new", "joystick", "--dir", str(tmp_path)]) == 2
    assert capsys.readouterr().err.startswith(
        "teleassist: error: an interface plugin 'joystick' is already installed (teleassist 0.1.0, teleassist.plugins.joystick:INTERFACE); "
        "two plugins cannot share a name: choose another"
    )
    assert not (tmp_path / "teleassist-joystick").exists()
    assert main(["plugins", "new", "--kind", "robot", "arm6", "--dir", str(tmp_path)]) == 2  # robots likewise
    assert "a robot plugin 'arm6' is already installed" in capsys.readouterr().err
    assert not (tmp_path / "teleassist-arm6").exists()


def test_the_scaffold_passes_the_contract_kit_before_it_is_installed(tmp_path: Path) -> None:
    import importlib.util

    from teleassist.plugins.testing import check_interface

    main(["plugins", "new", "sw4", "--dir", str(tmp_path)])
    spec = importlib.util.spec_from_file_location("teleassist_sw4", tmp_path / "teleassist-sw4" / "src" / "teleassist_sw4" / "__init__.py")
    module = importlib.util.module_from_spec(spec)  # type: ignore[arg-type]
    spec.loader.exec_module(module)  # type: ignore[union-attr]
    assert [r for r in check_interface(module.INTERFACE) if not r.ok] == []


def test_play_prints_measured_actions_as_json_lines(capsys: pytest.CaptureFixture[str]) -> None:
    from teleassist.studies.argallab2020 import fixture_pack

    if fixture_pack() is None:
        pytest.skip("argallab-2020 fixture pack absent")
    assert main(["plugins", "play", "sip_and_puff", "--source", "argallab-2020", "--set", "subject=002", "--limit", "2"]) == 0
    lines = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    assert [(r["type"], r["label"], r["event_id"]) for r in lines] == [("measured_action", "Zero Band", 1)] * 2


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--source", "argallab-2020", "--set", "subject=S99"], "argallab-2020: no raw calibration recording for subject 'S99'"),
        (
            ["--source", "argallab-2020", "--set", "subjekt=002"],
            "replay source 'argallab-2020' configuration: Object contains unknown field `subjekt`",
        ),
        (["--source", "argallab-2020", "--config", "/nonexistent.toml"], "cannot read the configuration /nonexistent.toml"),
    ],
)
def test_play_errors_are_one_line(argv: list[str], message: str, capsys: pytest.CaptureFixture[str]) -> None:
    from teleassist.studies.argallab2020 import fixture_pack

    if fixture_pack() is None:
        pytest.skip("argallab-2020 fixture pack absent")
    assert main(["plugins", "play", "sip_and_puff", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err
