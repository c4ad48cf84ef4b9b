"""Finding plugins by entry point, the TELEASSIST_PLUGINS allow-list, and validation at load.

Every plugin kind is one entry-point group (:data:`PLUGIN_GROUPS`); the
listing below is generic over the groups, so ``teleassist plugins list``
shows assistance plugins without this module knowing their contract. An
interface is loaded by name with :func:`load_interface`, which validates it
and returns a :class:`LoadedInterface`: the one object the host calls, with
every optional capability already resolved to the plugin's own method or
the contract's default.
"""

from __future__ import annotations

import dataclasses
import difflib
import inspect
import math
import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from importlib.metadata import EntryPoint, entry_points
from typing import Any

import msgspec

from teleassist.errors import PluginError
from teleassist.model.vocabulary import ControlMapping, InterfaceSpec, TaskSpec
from teleassist.plugins._contract import (
    CONTRACT_VERSION,
    Discretiser,
    Example,
    InterfacePlugin,
    InterfaceTraits,
    bind_accepting,
    call_accepting,
)
from teleassist.plugins._robot import ROBOT_GROUP, LoadedRobot, validate_robot
from teleassist.plugins._studies import Importer, ModelFormat, ReplaySource, TrialSet, validated_config
from teleassist.schemas import STREAM_TYPES, RawSample, Stream

INTERFACE_GROUP = "teleassist.interfaces"
ASSISTANCE_GROUP = "teleassist.assistance"
PLUGIN_GROUPS: Mapping[str, str] = {
    "interface": INTERFACE_GROUP,
    "assistance": ASSISTANCE_GROUP,
    "replay": "teleassist.replay_sources",
    "trial_set": "teleassist.trial_sets",
    "model_format": "teleassist.model_formats",
    "importer": "teleassist.importers",
    "robot": ROBOT_GROUP,
}
"""Plugin kind → entry-point group. A new kind of plugin is one more line here (and its contract's line in :data:`_CONTRACTS`)."""

ALLOW_ENV = "TELEASSIST_PLUGINS"
"""Comma-separated names (``name`` or ``kind:name``) of the third-party plugins allowed to load; unset = all."""

BUILTIN_DISTRIBUTION = "teleassist"

# Method name -> keyword arguments the host may pass. An implementation must
# take them keyword-only and may omit any of them; a name outside the set is
# a stray argument (pluggy's PluginValidationError).
CONTRACT_METHODS: Mapping[str, frozenset[str]] = {
    "default_mapping": frozenset({"task", "config"}),
    "discretiser": frozenset({"config", "instance"}),
    "traits": frozenset({"config"}),
    "backends": frozenset(),
    "from_device": frozenset({"instance", "config"}),
    "keyboard": frozenset({"config", "instance"}),
    "calibration": frozenset({"task", "config"}),
    "motion": frozenset({"config", "mapping"}),
    "examples": frozenset({"instance"}),
    "generative": frozenset({"config", "instance", "impairment"}),
}
_NOUN = {
    "interface": "interface plugin",
    "assistance": "assistance policy",
    "replay": "replay source",
    "trial_set": "trial set",
    "model_format": "model format",
    "importer": "importer",
    "robot": "robot plugin",
}
"""What an error calls a plugin of each kind ("no assistance policy 'oracle'")."""
_POSITIONAL = {"from_device": 1}  # from_device(state, *, ...): the reading is positional, like step(sample)
_REQUIRED = ("default_mapping", "discretiser")


@dataclass(frozen=True)
class PluginInfo:
    """One installed plugin as its entry point describes it (nothing imported)."""

    kind: str
    name: str
    value: str
    package: str
    version: str

    @property
    def builtin(self) -> bool:
        return self.package == BUILTIN_DISTRIBUTION

    @property
    def allowed(self) -> bool:
        return self.builtin or _allowed(self.kind, self.name)


def _allowed(kind: str, name: str) -> bool:
    raw = os.environ.get(ALLOW_ENV)
    if raw is None:
        return True
    names = {n.strip() for n in raw.replace(" ", ",").split(",") if n.strip()}
    return name in names or f"{kind}:{name}" in names


def _info(kind: str, ep: EntryPoint) -> PluginInfo:
    dist = getattr(ep, "dist", None)
    return PluginInfo(kind=kind, name=ep.name, value=ep.value, package=dist.name if dist else "?", version=dist.version if dist else "?")


def installed(kind: str | None = None) -> list[PluginInfo]:
    """Every installed plugin of one kind (or of all kinds), sorted by kind and name, allowed or not."""
    kinds = [kind] if kind is not None else list(PLUGIN_GROUPS)
    out: list[PluginInfo] = []
    for k in kinds:
        if k not in PLUGIN_GROUPS:
            raise PluginError(f"unknown plugin kind {k!r}; expected one of {', '.join(PLUGIN_GROUPS)}")
        out.extend(_info(k, ep) for ep in entry_points(group=PLUGIN_GROUPS[k]))
    return sorted(out, key=lambda p: (list(PLUGIN_GROUPS).index(p.kind), p.name, p.package))


def available(kind: str) -> list[str]:
    """Names of the plugins of ``kind`` that may load (the allow-list applied): valid ``--interface`` / ``--policy`` choices."""
    return sorted({p.name for p in installed(kind) if p.allowed})


def load_plugin_object(kind: str, name: str) -> tuple[PluginInfo, Any]:
    """Import the object behind a plugin's entry point; a class is instantiated. Errors name the plugin."""
    group = PLUGIN_GROUPS.get(kind)
    if group is None:
        raise PluginError(f"unknown plugin kind {kind!r}; expected one of {', '.join(PLUGIN_GROUPS)}")
    eps = [ep for ep in entry_points(group=group) if ep.name == name]
    if not eps:
        names = sorted({ep.name for ep in entry_points(group=group)})
        hint = difflib.get_close_matches(name, names, n=1)
        did_you_mean = f" (did you mean {hint[0]!r}?)" if hint else ""
        raise PluginError(f"no {_NOUN.get(kind, f'{kind} plugin')} {name!r}{did_you_mean}; installed: {', '.join(names) or 'none'}")
    if len({(ep.value, _info(kind, ep).package) for ep in eps}) > 1:
        found = ", ".join(f"{_info(kind, ep).package} ({ep.value})" for ep in eps)
        raise PluginError(f"{kind} plugin {name!r} is registered by more than one package: {found}; uninstall one")
    ep = eps[0]
    info = _info(kind, ep)
    if not info.allowed:
        raise PluginError(
            f"{kind} plugin {name!r} ({info.package} {info.version}) is installed but not allowed by {ALLOW_ENV}={os.environ.get(ALLOW_ENV, '')!r}"
        )
    try:
        obj = ep.load()
    except Exception as exc:  # a broken third-party plugin must fail with its name on it, not as a traceback
        raise PluginError(
            f"{kind} plugin {name!r} ({info.package} {info.version}, {ep.value}) failed to import: {type(exc).__name__}: {exc}"
        ) from exc
    if inspect.isclass(obj):
        try:
            obj = obj()
        except Exception as exc:
            raise PluginError(
                f"{kind} plugin {name!r} ({info.package} {info.version}, {ep.value}): the class could not be created without arguments: {exc}"
            ) from exc
    return info, obj


def load_plugin(kind: str, name: str) -> Any:
    """Load *and validate* a plugin of any kind, the way the host does (what ``teleassist plugins list`` reports on)."""
    if kind == "interface":
        return load_interface(name)
    if kind == "assistance":
        from teleassist.plugins.assistance import load_policy  # imported here: it builds on the model core

        return load_policy(name)
    if kind == "robot":
        return load_robot(name)
    return load_study_plugin(kind, name)


_CONTRACTS: Mapping[str, tuple[type, tuple[str, ...]]] = {
    "replay": (ReplaySource, ("name", "config_type", "open")),
    "trial_set": (TrialSet, ("name", "trials")),
    "model_format": (ModelFormat, ("name", "recognises", "read_model", "read_calibration")),
    "importer": (Importer, ("name", "run")),
}
"""The protocol of each study-side plugin kind and the members it must have (checked at load, every missing one named)."""


def load_study_plugin(kind: str, name: str) -> Any:
    """Load a replay source, trial set, model format or importer by name and check it against its contract."""
    info, obj = load_plugin_object(kind, name)
    _, members = _CONTRACTS[kind]
    missing = [m for m in members if not hasattr(obj, m)]
    problems = [f"missing {', '.join(missing)}"] if missing else []
    if getattr(obj, "name", name) != name:
        problems.append(f"its name attribute is {obj.name!r}, not the entry-point name {name!r}")
    config_type = getattr(obj, "config_type", None)
    if kind == "replay" and not (inspect.isclass(config_type) and issubclass(config_type, msgspec.Struct)):
        problems.append(f"config_type must be a msgspec.Struct subclass, got {config_type!r}")
    if problems:
        raise PluginError(f"{_NOUN[kind]} {name!r} ({info.package} {info.version}, {info.value}) is invalid: {'; '.join(problems)}")
    return obj


def load_replay_source(name: str) -> ReplaySource:
    return load_study_plugin("replay", name)  # type: ignore[no-any-return]


def load_trial_set(name: str) -> TrialSet:
    return load_study_plugin("trial_set", name)  # type: ignore[no-any-return]


def load_model_format(name: str) -> ModelFormat:
    return load_study_plugin("model_format", name)  # type: ignore[no-any-return]


def load_importer(name: str) -> Importer:
    return load_study_plugin("importer", name)  # type: ignore[no-any-return]


def load_robot(name: str) -> LoadedRobot:
    """Load and validate the robot plugin ``name``; :class:`PluginError` names it and says what is wrong."""
    info, obj = load_plugin_object("robot", name)
    return validate_robot(obj, info=info)


def interface_mappings() -> dict[tuple[str, str], ControlMapping]:
    """The default mapping of every interface plugin that loads, for every task it declares, keyed (interface, task) as model files
    name them: what a host passes when it reads models of any installed interface (a plugin that fails to load is left out)."""
    out: dict[tuple[str, str], ControlMapping] = {}
    for name in available("interface"):
        try:
            plugin = load_interface(name)
            for task in plugin.tasks:
                mapping = plugin.default_mapping(task=task)
                out[(mapping.interface.name, mapping.task.name)] = mapping
        except PluginError:
            continue
    return out


def load_interface(name: str) -> LoadedInterface:
    """Load and validate the interface plugin ``name``; :class:`PluginError` names it and says what is wrong."""
    info, obj = load_plugin_object("interface", name)
    return validate_interface(obj, info=info)


def validate_interface(obj: Any, *, info: PluginInfo | None = None) -> LoadedInterface:
    """Check an interface object against the contract (every problem at once) and wrap it."""
    name = getattr(obj, "name", None)
    info = info or PluginInfo("interface", str(name), f"{type(obj).__module__}:{type(obj).__qualname__}", "?", "?")
    who = f"interface plugin {info.name!r} ({info.package} {info.version}, {info.value})"
    problems: list[str] = []
    if name != info.name:
        problems.append(f"its name attribute is {name!r}, not the entry-point name {info.name!r}")
    spec = getattr(obj, "spec", None)
    if not isinstance(spec, InterfaceSpec):
        problems.append(f"spec must be a teleassist.plugins.InterfaceSpec, got {type(spec).__name__}")
    config_type = getattr(obj, "config_type", None)
    default_config: msgspec.Struct | None = None
    if not (inspect.isclass(config_type) and issubclass(config_type, msgspec.Struct)):
        problems.append(f"config_type must be a msgspec.Struct subclass, got {config_type!r}")
    else:
        try:
            default_config = msgspec.convert(msgspec.to_builtins(config_type()), config_type)
            msgspec.json.schema(config_type)
        except Exception as exc:
            problems.append(f"config_type() must build a valid default configuration with a JSON Schema: {exc}")
    raw_type = getattr(obj, "raw_type", InterfacePlugin.raw_type)
    if raw_type not in STREAM_TYPES[Stream.RAW]:
        problems.append(f"raw_type must be one of {', '.join(t.__name__ for t in STREAM_TYPES[Stream.RAW])}, got {raw_type!r}")
    version = getattr(obj, "contract_version", CONTRACT_VERSION)
    if not isinstance(version, int) or not 1 <= version <= CONTRACT_VERSION:
        problems.append(
            f"it was written for interface contract {version!r}; this teleassist implements 1 to {CONTRACT_VERSION} (upgrade teleassist)"
        )
    tasks = getattr(obj, "tasks", InterfacePlugin.tasks)
    if not isinstance(tasks, tuple) or not all(isinstance(t, TaskSpec) for t in tasks):
        problems.append("tasks must be a tuple of TaskSpec")
        tasks = ()
    for method in _REQUIRED:
        if not callable(getattr(obj, method, None)):
            problems.append(f"it has no {method}() method")
    for method, allowed in CONTRACT_METHODS.items():
        fn = getattr(obj, method, None)
        if callable(fn):
            problems.extend(signature_problems(method, fn, allowed))
    if problems or default_config is None or not isinstance(spec, InterfaceSpec):
        raise PluginError(f"{who} is invalid: {'; '.join(problems)}")
    loaded = LoadedInterface(info=info, plugin=obj, spec=spec, config_type=config_type, raw_type=raw_type, tasks=tasks)  # type: ignore[arg-type]
    problems.extend(_behaviour_problems(loaded, default_config))
    if problems:
        raise PluginError(f"{who} is invalid: {'; '.join(problems)}")
    return loaded


def signature_problems(method: str, fn: Callable[..., Any], allowed: frozenset[str]) -> list[str]:
    """What is wrong with the signature of a plugin's ``method`` (keyword-only, no stray arguments), for every plugin kind."""
    try:
        params = list(inspect.signature(fn).parameters.values())
    except (TypeError, ValueError):
        return []
    positional = _POSITIONAL.get(method, 0)
    out = []
    for i, p in enumerate(params):
        if p.kind in (p.VAR_KEYWORD, p.VAR_POSITIONAL):
            continue
        if i < positional:
            if p.kind not in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD):
                out.append(f"{method}() must take the device reading as its first positional argument")
            continue
        if p.kind is not p.KEYWORD_ONLY:
            out.append(f"{method}() argument {p.name!r} must be keyword-only (write {method}(self, *, {p.name}, ...))")
        elif p.name not in allowed:
            out.append(f"{method}() has a stray argument {p.name!r}; the host passes only {', '.join(sorted(allowed)) or 'nothing'}")
    return out


def _behaviour_problems(loaded: LoadedInterface, config: msgspec.Struct) -> list[str]:
    out: list[str] = []
    try:
        for task in loaded.tasks:
            mapping = loaded.default_mapping(task=task, config=config)
            if not isinstance(mapping, ControlMapping):
                out.append(f"default_mapping(task={task.name}) returned {type(mapping).__name__}, not a ControlMapping")
            elif mapping.interface != loaded.spec or mapping.task != task:
                out.append(
                    f"default_mapping(task={task.name}) maps {mapping.interface.name}->{mapping.task.name}, not {loaded.spec.name}->{task.name}"
                )
        disc = loaded.discretiser(config=config)
        missing = [m for m in ("step", "tick", "deadline", "reset") if not callable(getattr(disc, m, None))]
        if missing or not isinstance(getattr(disc, "rejected", None), int):
            out.append(f"discretiser() returned an object without {', '.join(missing) or 'an int rejected counter'}")
        traits = loaded.traits(config=config)
        if not isinstance(traits, InterfaceTraits):
            out.append(f"traits() returned {type(traits).__name__}, not InterfaceTraits")
        else:
            stray = (set(traits.polarity) | traits.switches | traits.proportional) - set(loaded.spec.actions)
            if stray:
                out.append(f"traits() names actions outside Φ: {', '.join(sorted(stray))}")
            elif dict(traits.polarity) != InterfaceTraits.polarity_of(loaded.spec):
                out.append(
                    "traits().polarity disagrees with spec.channels (the one place the sides of Φ are declared, and what the assistance "
                    "safety options read): declare them as InterfaceSpec(..., channels=(...)) and build traits with InterfaceTraits.from_spec(spec)"
                )
    except Exception as exc:  # the plugin's own code failed on its default configuration
        out.append(f"it fails on its default configuration: {type(exc).__name__}: {exc}")
    return out


@dataclass(frozen=True)
class LoadedInterface:
    """A validated interface plugin: the host calls these methods, never the plugin object directly."""

    info: PluginInfo
    plugin: Any
    spec: InterfaceSpec
    config_type: type[msgspec.Struct]
    raw_type: type[msgspec.Struct]
    tasks: tuple[TaskSpec, ...]

    @property
    def name(self) -> str:
        return self.info.name

    def _call(self, method: str, *args: Any, **kwargs: Any) -> Any:
        return self._bound(method, **kwargs)(*args)

    def _bound(self, method: str, **kwargs: Any) -> Callable[..., Any]:
        """The plugin's ``method`` (else the contract's default) with those of ``kwargs`` it declares."""
        fn = getattr(self.plugin, method, None)
        if not callable(fn):
            fn = getattr(InterfacePlugin, method).__get__(self._shim)
        return bind_accepting(fn, **kwargs)

    @property
    def _shim(self) -> InterfacePlugin:
        """The contract's defaults, bound to this plugin's declarations (used where the plugin omits a method)."""
        shim = _Shim()
        shim.spec = self.spec  # type: ignore[misc]
        shim.tasks = self.tasks  # type: ignore[misc]
        shim.traits = self.traits  # type: ignore[method-assign]
        shim.default_mapping = self.default_mapping  # type: ignore[method-assign]
        return shim

    def config(self, data: Any = None) -> msgspec.Struct:
        """The validated configuration: defaults for None; a Struct, a mapping (from TOML/JSON) or JSON bytes otherwise."""
        return validated_config(self.config_type, data, f"interface {self.name!r}")  # type: ignore[no-any-return]

    def _cfg(self, config: msgspec.Struct | None) -> msgspec.Struct:
        return self.config_type() if config is None else config

    def default_mapping(self, *, task: TaskSpec, config: msgspec.Struct | None = None) -> ControlMapping:
        return self._call("default_mapping", task=task, config=self._cfg(config))

    def discretiser(self, *, config: msgspec.Struct | None = None, instance: str | None = None) -> Discretiser:
        return self._call("discretiser", config=self._cfg(config), instance=instance or self.name)

    def traits(self, *, config: msgspec.Struct | None = None) -> InterfaceTraits:
        """The plugin's traits, with the polarity derived from the spec when the plugin leaves it empty."""
        fn = getattr(self.plugin, "traits", None)
        if not callable(fn):
            fn = InterfacePlugin.traits.__get__(self._shim)
        traits = call_accepting(fn, config=self._cfg(config))
        if isinstance(traits, InterfaceTraits) and not traits.polarity:
            return dataclasses.replace(traits, polarity=InterfaceTraits.polarity_of(self.spec))
        return traits

    def backends(self) -> Sequence[Any]:
        return tuple(self._call("backends"))

    def from_device(self, state: Any, *, instance: str | None = None, config: msgspec.Struct | None = None) -> RawSample:
        return self.device_reader(instance=instance, config=config)(state)

    def device_reader(self, *, instance: str | None = None, config: msgspec.Struct | None = None) -> Callable[[Any], RawSample]:
        """``from_device`` bound once to an instance and a configuration: what a device thread calls per reading
        (resolving the plugin's method and its keywords per reading cost several µs of each sample's latency)."""
        return self._bound("from_device", instance=instance or self.name, config=self._cfg(config))

    def keyboard(self, *, config: msgspec.Struct | None = None, instance: str | None = None) -> Any:
        return self._call("keyboard", config=self._cfg(config), instance=instance or self.name)

    def calibration(self, *, task: TaskSpec, config: msgspec.Struct | None = None) -> Any:
        return self._call("calibration", task=task, config=self._cfg(config))

    def motion(self, *, config: msgspec.Struct | None = None, mapping: ControlMapping | None = None, task: TaskSpec | None = None) -> Any:
        """The motion paradigm for ``mapping`` (default: the default mapping of ``task``, else the plugin's own default)."""
        if mapping is None and task is not None:
            mapping = self.default_mapping(task=task, config=config)
        return self._call("motion", config=self._cfg(config), mapping=mapping)

    def examples(self, *, instance: str | None = None) -> Sequence[Example]:
        return tuple(self._call("examples", instance=instance or self.name))

    def generative(self, *, config: msgspec.Struct | None = None, instance: str | None = None, impairment: float = 0.0) -> Any:
        """The plugin's generative model of a person at ``impairment`` in [0, 1], or None when it has none."""
        if not (math.isfinite(impairment) and 0.0 <= impairment <= 1.0):
            raise ValueError(f"impairment must be in [0, 1] (got {impairment!r})")
        return self._call("generative", config=self._cfg(config), instance=instance or self.name, impairment=float(impairment))

    @property
    def drivable(self) -> bool:
        """Whether the plugin has a generative model, so the synthetic participant can drive it."""
        return self.generative() is not None


class _Shim(InterfacePlugin):
    name = "shim"
