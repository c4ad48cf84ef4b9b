"""plugins/README.md is tested: the worked example runs and conforms; every contract member, rule, config field and verb is documented."""

from __future__ import annotations

import re
from pathlib import Path

import msgspec
import pytest

from teleassist.plugins import CONTRACT_METHODS, load_interface
from teleassist.plugins.testing import RULES, check_interface

README = (Path(__file__).resolve().parents[2] / "plugins" / "README.md").read_text()


def _worked_example() -> str:
    section = README.split("## Worked example", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)  # type: ignore[union-attr]


def test_the_worked_example_runs_and_passes_the_contract_kit() -> None:
    namespace: dict = {}
    exec(compile(_worked_example(), "plugins/README.md", "exec"), namespace)
    assert [r for r in check_interface(namespace["INTERFACE"]) if not r.ok] == []


@pytest.mark.parametrize("method", sorted(CONTRACT_METHODS))
def test_every_contract_method_is_documented(method: str) -> None:
    assert f"`{method}(" in README


@pytest.mark.parametrize(("rule", "title"), [(r, t) for r, t, _ in RULES])
def test_every_rule_is_documented(rule: str, title: str) -> None:
    assert f"| {rule} {title} |" in README


@pytest.mark.parametrize("name", ["sip_and_puff", "joystick", "head_array"])
def test_every_config_field_of_the_builtins_is_documented(name: str) -> None:
    section = README.split(f"### {name}", 1)[1].split("\n### ", 1)[0]
    for field in msgspec.structs.fields(load_interface(name).config_type):
        assert f"`{field.name}`" in section, f"{name}: config field {field.name} is not in plugins/README.md"


@pytest.mark.parametrize("verb", ["list", "new", "check", "play"])
def test_every_plugins_verb_is_documented(verb: str) -> None:
    assert f"teleassist plugins {verb}" in README
