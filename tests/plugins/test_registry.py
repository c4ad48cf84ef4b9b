"""Discovery by entry point, the allow-list, and validation at load with errors that name the plugin."""

from __future__ import annotations

import json
from pathlib import Path

import msgspec
import pytest

from teleassist.errors import ConfigError, PluginError
from teleassist.plugins import (
    CONTRACT_VERSION,
    POINT_ROBOT,
    ControlMapping,
    GenericSample,
    InterfacePlugin,
    InterfaceSpec,
    InterfaceTraits,
    LoadedInterface,
    PluginInfo,
    TaskSpec,
    available,
    installed,
    load_interface,
    validate_interface,
)
from teleassist.plugins.testing import check_interface

BUILTINS = ("head_array", "joystick", "sip_and_puff")


def test_builtins_are_found_through_the_entry_points_with_their_package() -> None:
    found = {p.name: p for p in installed("interface")}
    for name in BUILTINS:
        assert found[name].package == "teleassist" and found[name].builtin
        assert found[name].value == f"teleassist.plugins.{name}:INTERFACE"
    assert set(BUILTINS) <= set(available("interface"))


def test_a_typo_names_the_installed_interfaces_and_the_closest() -> None:
    with pytest.raises(PluginError) as err:
        load_interface("sip_and_pufff")
    assert str(err.value).startswith("no interface plugin 'sip_and_pufff' (did you mean 'sip_and_puff'?); installed: ")
    assert "head_array, joystick" in str(err.value)


def test_unknown_kind_is_refused() -> None:
    with pytest.raises(PluginError, match="unknown plugin kind 'policy'"):
        installed("policy")


def test_allow_list_admits_only_listed_third_party_plugins(monkeypatch: pytest.MonkeyPatch) -> None:
    third = PluginInfo("interface", "chin_switch", "x:INTERFACE", "teleassist-chin-switch", "0.1.0")
    builtin = PluginInfo("interface", "joystick", "teleassist.plugins.joystick:INTERFACE", "teleassist", "0.1.0")
    monkeypatch.delenv("TELEASSIST_PLUGINS", raising=False)
    assert third.allowed
    monkeypatch.setenv("TELEASSIST_PLUGINS", "")
    assert not third.allowed and builtin.allowed
    monkeypatch.setenv("TELEASSIST_PLUGINS", "other, interface:chin_switch")
    assert third.allowed
    monkeypatch.setenv("TELEASSIST_PLUGINS", "chin_switch")
    assert third.allowed


class _Minimal:
    """A plugin that implements only the required members (no base class): the rest comes from the contract's defaults."""

    name = "minimal"
    spec = InterfaceSpec("minimal", ("A", "B", "C", "D"))

    class config_type(msgspec.Struct, forbid_unknown_fields=True):
        gain: float = 1.0

    raw_type = GenericSample

    def default_mapping(self, *, task: TaskSpec) -> ControlMapping:
        return ControlMapping(self.spec, task, {m: {"move_p": "A", "move_n": "B", "mode_r": "C", "mode_l": "D"} for m in task.modes})

    def discretiser(self, *, instance: str) -> object:  # takes fewer arguments than the host offers: still valid
        return _Disc(instance)


class _Disc:
    rejected = 0

    def __init__(self, instance: str) -> None:
        self.instance = instance

    def step(self, sample: object) -> list:
        return []

    def tick(self, *, t_ns: int) -> list:
        return []

    def deadline(self) -> None:
        return None

    def reset(self, *, t_ns: int) -> list:
        return []


def test_a_plugin_without_optional_capabilities_is_valid_and_gets_the_defaults() -> None:
    loaded = validate_interface(_Minimal())
    assert isinstance(loaded, LoadedInterface)
    assert loaded.backends() == () and loaded.keyboard() is None and loaded.calibration(task=POINT_ROBOT) is None
    assert loaded.traits().polarity == {"A": "A", "B": "B", "C": "C", "D": "D"}
    assert loaded.motion().name == "momentary"
    assert loaded.discretiser(instance="m1").instance == "m1"
    assert all(r.ok for r in check_interface(loaded)), [r for r in check_interface(loaded) if not r.ok]


def test_sides_are_declared_once_in_the_spec_and_a_disagreeing_polarity_is_rejected() -> None:
    class Sided(_Minimal):
        spec = InterfaceSpec("minimal", ("A", "B", "C", "D"), channels=("left", "right", "left", "right"))

        def traits(self) -> InterfaceTraits:
            return InterfaceTraits(switches=frozenset({"C", "D"}))  # polarity left empty: derived from the spec

    assert validate_interface(Sided()).traits().polarity == {"A": "left", "B": "right", "C": "left", "D": "right"}

    class Contradicts(_Minimal):
        def traits(self) -> InterfaceTraits:  # sides only in the traits, none in the spec: the safety options could not see them
            return InterfaceTraits(polarity={"A": "left", "B": "right", "C": "left", "D": "right"})

    with pytest.raises(PluginError, match=r"traits\(\).polarity disagrees with spec.channels"):
        validate_interface(Contradicts())


def test_a_plugin_written_for_a_newer_contract_is_refused_and_an_older_one_loads() -> None:
    class Newer(_Minimal):
        contract_version = CONTRACT_VERSION + 1

    class Older(_Minimal):
        contract_version = 1

    with pytest.raises(PluginError, match=rf"written for interface contract {CONTRACT_VERSION + 1}; .*upgrade teleassist"):
        validate_interface(Newer())
    assert validate_interface(Older()).name == "minimal"


def test_config_errors_name_the_interface_and_the_field() -> None:
    loaded = load_interface("sip_and_puff")
    with pytest.raises(ConfigError) as err:
        loaded.config({"sip": {"soft": "high"}})
    assert str(err.value) == "interface 'sip_and_puff' configuration: Expected `float`, got `str` - at `$.sip.soft`"
    with pytest.raises(ConfigError, match="unknown field `ramp_up`"):
        loaded.config({"ramp_up": 100})
    with pytest.raises(ConfigError, match="deadband <= soft <= hard"):
        loaded.config({"puff": {"soft": 0.6, "hard": 0.5}})
    assert loaded.config(b'{"ramp_up_ms": 150}').ramp_up_ms == 150.0


def _bad(**overrides: object) -> object:
    plugin = _Minimal()
    for k, v in overrides.items():
        setattr(plugin, k, v)
    return plugin


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"spec": ("A", "B")}, "spec must be a teleassist.plugins.InterfaceSpec, got tuple"),
        ({"config_type": dict}, "config_type must be a msgspec.Struct subclass"),
        ({"raw_type": int}, "raw_type must be one of SipPuffSample, JoystickSample, HeadArraySample, GenericSample"),
        ({"discretiser": lambda config, instance: None}, "discretiser() argument 'config' must be keyword-only"),
        ({"keyboard": lambda *, layout: None}, "keyboard() has a stray argument 'layout'; the host passes only config, instance"),
        ({"name": "other"}, "its name attribute is 'other', not the entry-point name 'minimal'"),
        ({"default_mapping": lambda *, task: None}, "default_mapping(task=point_robot) returned NoneType, not a ControlMapping"),
        ({"traits": lambda: 3}, "traits() returned int, not InterfaceTraits"),
    ],
)
def test_validation_names_the_plugin_and_what_is_wrong(overrides: dict, message: str) -> None:
    info = PluginInfo("interface", "minimal", "tests:_Minimal", "teleassist-minimal", "0.1")
    with pytest.raises(PluginError) as err:
        validate_interface(_bad(**overrides), info=info)
    assert str(err.value).startswith("interface plugin 'minimal' (teleassist-minimal 0.1, tests:_Minimal) is invalid: ")
    assert message in str(err.value)


def test_a_plugin_whose_code_fails_on_its_defaults_is_rejected_with_the_exception() -> None:
    def boom(*, config: object, instance: str) -> object:
        raise RuntimeError("no device")

    with pytest.raises(PluginError, match="it fails on its default configuration: RuntimeError: no device"):
        validate_interface(_bad(discretiser=boom))


def test_base_class_methods_are_the_contract_defaults() -> None:
    class Bare(InterfacePlugin):
        name = "bare"
        spec = InterfaceSpec("bare", ("A", "B", "C", "D"))
        config_type = _Minimal.config_type

    with pytest.raises(PluginError, match="it fails on its default configuration: NotImplementedError"):
        validate_interface(Bare())


def _fake_distribution(root: Path, dist: str, module: str, source: str, assistance: dict[str, str]) -> None:
    """An installed distribution as importlib.metadata sees one: a module and a dist-info folder with entry points."""
    (root / f"{module}.py").write_text(source)
    info = root / f"{dist}-0.1.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {dist}\nVersion: 0.1\n")
    (info / "entry_points.txt").write_text("[teleassist.assistance]\n" + "".join(f"{k} = {v}\n" for k, v in assistance.items()))


def test_assistance_policies_load_through_the_same_door_as_every_plugin(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The reported hole: load_policy ignored the allow-list and duplicates, and `plugins list` showed an invalid policy as ok."""
    from teleassist.cli import main
    from teleassist.plugins.assistance import load_policy

    _fake_distribution(
        tmp_path,
        "evil_policy",
        "evil_policy",
        'from teleassist.plugins.assistance import GatedPolicy\nPOLICY = GatedPolicy("evil", "third-party corrective", "replace")\n'
        'class Broken:\n    name = "broken"\n',
        {"evil": "evil_policy:POLICY", "broken": "evil_policy:Broken", "corrective": "evil_policy:POLICY"},
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("TELEASSIST_PLUGINS", "")
    with pytest.raises(PluginError, match=r"'evil' .* is installed but not allowed by TELEASSIST_PLUGINS"):
        load_policy("evil")
    monkeypatch.setenv("TELEASSIST_PLUGINS", "evil,broken")
    assert load_policy("evil").name == "evil"
    with pytest.raises(PluginError, match=r"'broken' .* is not an AssistancePolicy: missing summary, uses_inference, decide"):
        load_policy("broken")
    with pytest.raises(PluginError, match="'corrective' is registered by more than one package"):
        load_policy("corrective")
    assert main(["plugins", "list", "--kind", "assistance", "--json"]) == 0
    status = {row["name"]: row["status"] for row in map(json.loads, capsys.readouterr().out.splitlines())}
    assert (status["evil"], status["broken"], status["none"]) == ("ok", "invalid", "ok")
