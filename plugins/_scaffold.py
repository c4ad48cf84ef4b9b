"""``teleassist plugins new``: a separate, installable package for a new interface, ready to run.

The scaffold is a working four-button switch interface (a common adapted
switch box), written only against the public door :mod:`teleassist.plugins`,
with its own entry point and a first test that asserts it shows up in
``teleassist plugins list`` and passes the contract kit. A plugin author
edits it from there.
"""

from __future__ import annotations

import keyword
import re
from pathlib import Path
from string import Template

from teleassist.errors import UsageError
from teleassist.plugins._registry import installed

_NAME = re.compile(r"^[a-z][a-z0-9_]{0,39}$")

PYPROJECT = Template("""\
[build-system]
requires = ["setuptools>=68"]
build-backend = "setuptools.build_meta"

[project]
name = "$dist"
version = "0.1.0"
description = "The $name interface for teleassist."
requires-python = ">=3.11"
dependencies = ["teleassist>=0.1"]

[project.optional-dependencies]
test = ["pytest>=8"]

# The entry point is the whole registration: teleassist finds the interface by this name.
[project.entry-points."teleassist.interfaces"]
$name = "$module:INTERFACE"

[tool.setuptools]
package-dir = { "" = "src" }
packages = ["$module"]
""")

MODULE = Template('''\
"""The $name interface: four switches (an adapted switch box), one command per press.

Everything here comes from the public door, ``teleassist.plugins``.
"""

from __future__ import annotations

from collections.abc import Sequence

import msgspec
import numpy as np

from teleassist.plugins import (
    POINT_ROBOT,
    CalibrationRecipe,
    ControlMapping,
    DeviceState,
    Example,
    GenericSample,
    InterfacePlugin,
    InterfaceSpec,
    InterfaceTraits,
    KeyEvent,
    MeasuredAction,
    RawSample,
    TaskSpec,
    finite,
    measured,
    standard_recipe,
)

SPEC = InterfaceSpec("$name", ("Button 1", "Button 2", "Button 3", "Button 4"), channels=("button 1", "button 2", "button 3", "button 4"))
"""Φ, and the physical channel of each action (the assistance option "never correct across channels" reads it)."""


class ${cls}Config(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    device_buttons: tuple[int, int, int, int] = (0, 1, 2, 3)
    """Device button indices of Button 1-4."""


class ${cls}Discretiser:
    """A press is an event: only its first sample carries the command; the release ends it.

    Bad data or a reset ends a press and nothing counts until every button has
    been seen released (also at start), so a press never acts twice.
    """

    def __init__(self, *, instance: str) -> None:
        self.instance = instance
        self.rejected = 0
        self.event_id = 0
        self._held: int | None = None
        self._need_release = True

    def step(self, sample: RawSample) -> list[MeasuredAction]:
        buttons = getattr(sample, "buttons", None)
        if not isinstance(sample, GenericSample) or not isinstance(buttons, list) or not all(finite(b, 0, 1) for b in buttons):
            self.rejected += 1
            return self.reset(t_ns=0) or [measured(None, instance=self.instance, label="invalid", event_id=self.event_id)]
        pressed = [i for i, b in enumerate(buttons[:4]) if b]
        if self._need_release:
            if pressed:
                return [measured(sample, instance=self.instance, label="waiting for release", event_id=self.event_id)]
            self._need_release = False
        if self._held is not None:
            if self._held in pressed:
                return [measured(sample, instance=self.instance, label="held", event_id=self.event_id)]
            self._held = None
            return [measured(sample, instance=self.instance, label="released", event_id=self.event_id, end=True)]
        if not pressed:
            return [measured(sample, instance=self.instance, label="idle", event_id=self.event_id)]
        self._held = pressed[0]
        self.event_id += 1
        phi = SPEC.actions[pressed[0]]
        return [measured(sample, instance=self.instance, action=phi, label=phi, event_id=self.event_id, magnitude=1.0)]

    def tick(self, *, t_ns: int) -> list[MeasuredAction]:
        return []

    def deadline(self) -> int | None:
        return None

    def reset(self, *, t_ns: int) -> list[MeasuredAction]:
        self._need_release = True
        if self._held is None:
            return []
        self._held = None
        return [measured(None, instance=self.instance, label="reset", event_id=self.event_id, end=True, t_ns=t_ns)]


class ${cls}Keyboard:
    bindings = {"1": "Button 1", "2": "Button 2", "3": "Button 3", "4": "Button 4"}
    rate_hz = 100.0

    def __init__(self, *, instance: str) -> None:
        self.instance = instance
        self.held: set[str] = set()

    def handle(self, event: KeyEvent) -> list[GenericSample]:
        if event.key not in self.bindings:
            return []
        (self.held.add if event.down else self.held.discard)(event.key)
        buttons = [int(k in self.held) for k in self.bindings]
        return [GenericSample(interface=self.instance, device="keyboard", buttons=buttons, t_ns=event.t_ns, origin_ns=event.t_ns)]

    def tick(self, *, t_ns: int) -> list[GenericSample]:
        return []


class ${cls}Person:
    """A person pressing the switches: what the synthetic participant and the simulation study drive the interface with.

    An attempt presses the intended switch for ``hold_s`` (else 0.1-0.3 s) and releases it; like the
    switch box, it sends a sample only when something changes. The impairment η scales the errors:
    the neighbouring switch instead with probability 0.3 η, a press too light to close the switch
    with probability 0.1 η.
    """

    def __init__(self, *, instance: str, impairment: float) -> None:
        self.instance, self.eta = instance, impairment

    def attempt(self, intended: str, *, t0_ns: int, hold_s: float | None, rng: np.random.Generator) -> list[GenericSample]:
        switch = SPEC.index(intended)
        if rng.random() < 0.3 * self.eta:
            switch = min(3, max(0, switch + (1 if rng.random() < 0.5 else -1)))
        closes = rng.random() >= 0.1 * self.eta
        hold = float(rng.uniform(0.1, 0.3)) if hold_s is None else hold_s
        pressed = [int(closes and i == switch) for i in range(4)]
        times = (t0_ns, t0_ns + 10_000_000, t0_ns + 10_000_000 + round(hold * 1e9))
        return [
            GenericSample(interface=self.instance, device="synthetic", buttons=b, t_ns=t, origin_ns=t)
            for t, b in zip(times, ([0, 0, 0, 0], pressed, [0, 0, 0, 0]))
        ]


class $cls(InterfacePlugin):
    name = "$name"
    spec = SPEC
    config_type = ${cls}Config
    raw_type = GenericSample
    tasks = (POINT_ROBOT,)

    def default_mapping(self, *, task: TaskSpec) -> ControlMapping:
        row = {"move_p": "Button 1", "move_n": "Button 2", "mode_r": "Button 3", "mode_l": "Button 4"}
        return ControlMapping(SPEC, task, {mode: row for mode in task.modes})

    def discretiser(self, *, instance: str) -> ${cls}Discretiser:
        return ${cls}Discretiser(instance=instance)

    def traits(self) -> InterfaceTraits:
        return InterfaceTraits.from_spec(SPEC, switches=frozenset({"Button 3", "Button 4"}))

    def from_device(self, state: DeviceState, *, instance: str, config: ${cls}Config) -> GenericSample:
        def button(i: int) -> int:
            return 1 if state.connected and i < len(state.buttons) and state.buttons[i] else 0

        return GenericSample(interface=instance, device=state.device, buttons=[button(i) for i in config.device_buttons], t_ns=state.t_ns, origin_ns=state.t_ns)

    def keyboard(self, *, instance: str) -> ${cls}Keyboard:
        return ${cls}Keyboard(instance=instance)

    def calibration(self, *, task: TaskSpec) -> CalibrationRecipe:
        return standard_recipe(self.default_mapping(task=task))

    def generative(self, *, instance: str, impairment: float) -> ${cls}Person:
        return ${cls}Person(instance=instance, impairment=impairment)

    def examples(self, *, instance: str) -> Sequence[Example]:
        def s(ms: int, *buttons: int) -> GenericSample:
            return GenericSample(interface=instance, buttons=list(buttons), origin_ns=ms * 1_000_000)

        return [
            Example("one command per press", [s(0, 0, 0, 0, 0), s(10, 1, 0, 0, 0), s(20, 1, 0, 0, 0), s(30, 0, 0, 0, 0)], ["Button 1"]),
            Example("presses in turn", [s(0, 0, 0, 0, 0), s(5, 0, 0, 1, 0), s(10, 0, 0, 0, 0), s(20, 0, 0, 0, 1), s(30, 0, 0, 0, 0)], ["Button 3", "Button 4"]),
            Example("a button held at start counts only after a release", [s(0, 1, 0, 0, 0), s(10, 0, 0, 0, 0), s(20, 1, 0, 0, 0), s(30, 0, 0, 0, 0)], ["Button 1"]),
        ]


INTERFACE = $cls()
''')

TEST = Template('''\
"""The first tests of the $name interface: it is installed, found, and conforms."""

from teleassist.cli import main
from teleassist.plugins.testing import InterfaceContract


def test_shows_up_in_plugins_list(capsys) -> None:
    assert main(["plugins", "list"]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines()]
    assert ["interface", "$name", "$dist", "0.1.0", "ok"] in [row[:5] for row in rows]


class TestContract(InterfaceContract):
    plugin = "$name"
''')

README = Template("""\
# $dist

The `$name` interface for [teleassist](https://pypi.org/project/teleassist/), scaffolded by
`teleassist plugins new $name`.

```
pip install -e '.[test]'
teleassist plugins list            # shows $name
teleassist plugins check $name     # runs the contract kit
pytest
```

Edit `src/$module/__init__.py`: Φ (`SPEC`), the default mapping, the discretiser, the
keyboard emulation and the generative model of a person pressing the switches (what
`teleassist up --interface $name` drives it with). The contract is documented in
teleassist's `plugins/README.md`.
""")


def scaffold(name: str, directory: Path, *, force: bool = False) -> list[Path]:
    """Write the package ``teleassist-<name>`` into ``directory``; returns the files written."""
    return write_package("interface", name, directory, (PYPROJECT, MODULE, TEST, README), force=force)


def write_package(kind: str, name: str, directory: Path, templates: tuple[Template, ...], *, force: bool = False) -> list[Path]:
    """Write a plugin package of ``kind`` from its (pyproject, module, test, README) templates; returns the files written.

    The name is checked once for every kind of scaffold: a valid module name, and no installed plugin of that kind
    already has it (two plugins cannot share a name).
    """
    if not _NAME.match(name) or keyword.iskeyword(name):
        raise UsageError(f"invalid {kind} name {name!r}: use 1-40 characters a-z, 0-9 and _, starting with a letter")
    taken = [p for p in installed(kind) if p.name == name]
    if taken:
        raise UsageError(
            f"{'an' if kind[0] in 'aeiou' else 'a'} {kind} plugin {name!r} is already installed ({taken[0].package} {taken[0].version}, {taken[0].value}); "
            "two plugins cannot share a name: choose another"
        )
    root = directory / f"teleassist-{name.replace('_', '-')}"
    if root.exists() and any(root.iterdir()) and not force:
        raise UsageError(f"{root} already exists and is not empty; pass --force to overwrite")
    module = f"teleassist_{name}"
    values = {
        "name": name,
        "dist": f"teleassist-{name.replace('_', '-')}",
        "module": module,
        "cls": "".join(p.capitalize() for p in name.split("_")),
    }
    paths = (root / "pyproject.toml", root / "src" / module / "__init__.py", root / "tests" / f"test_{name}.py", root / "README.md")
    for path, template in zip(paths, templates, strict=True):
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(template.substitute(values))
    return list(paths)
