"""The interface plugin contract: what a plugin declares and the objects it hands the host.

The host (adapter, simulator, calibration runner, contract kit) never probes a
plugin with ``getattr``: it loads it through :func:`teleassist.plugins.load_interface`,
which validates the required members and fills every optional capability
with the default of :class:`InterfacePlugin`. Capabilities are sized like
rosbag2's storage plugins: an interface with no device backend, no keyboard
emulation or no calibration recipe is still a valid interface.

Growth rule: the contract grows only by adding optional methods with a
default here, or keyword arguments that a method may ignore. Every method
is keyword-only, and the host passes an implementation only the keyword
arguments it declares (pluggy's rule), so a plugin written against an older
contract keeps working.
"""

from __future__ import annotations

import functools
import inspect
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import msgspec
import numpy as np

from teleassist.model.vocabulary import POINT_ROBOT, ControlMapping, InterfaceSpec, TaskSpec
from teleassist.schemas import GenericSample, MeasuredAction, RawSample, RobotCommand

if TYPE_CHECKING:  # only for annotations: the modules import this one
    from teleassist.plugins._calibration import CalibrationRecipe
    from teleassist.plugins._keyboard import KeyboardEmulation
    from teleassist.plugins._paradigms import MotionParadigm
    from teleassist.plugins.devices import DeviceBackend, DeviceState

CONTRACT_VERSION = 2
"""Bumped when an optional capability is added (2: ``generative``); a plugin may state the version it was written for."""


@runtime_checkable
class Discretiser(Protocol):
    """Raw samples in, measured actions (φm) out: the adapter's per-sample core.

    ``step`` is called once per raw sample, in arrival order, and returns the
    measured actions that sample causes (usually exactly one, labelled with
    the band it fell in; an extra one with ``end=True`` when it closes a blow
    or press). ``tick`` is called between samples so time-based rules (ramp
    windows, auto-toggle timers) can fire while an event-driven device is
    silent; :meth:`deadline` says when the next one may. ``reset`` ends any
    open event, e.g. when the device went away. No method may raise on bad
    input: a sample the discretiser cannot trust yields ``action=""``; after
    it, or a reset, in the middle of a blow or press, nothing carries a
    command until the interface has been back at neutral (rule C12).
    """

    rejected: int
    """Samples refused as out of range or of the wrong type (the adapter exports it as a counter)."""

    def step(self, sample: RawSample) -> list[MeasuredAction]: ...

    def tick(self, *, t_ns: int) -> list[MeasuredAction]: ...

    def deadline(self) -> int | None: ...

    def reset(self, *, t_ns: int) -> list[MeasuredAction]: ...


@runtime_checkable
class GenerativeModel(Protocol):
    """A person at the interface: the raw samples one attempt at an intended action produces.

    The interface's input distortion p(φm | φi) made physical: the attempt is
    what the person's body does when meaning ``intended`` (with the
    impairment the model was built with), and the interface's own discretiser
    decides what was measured. The synthetic participant drives an interface
    through it, and the simulation study derives the interface's p(φm | φi)
    from it by Monte Carlo (:func:`teleassist.synthetic.distortion.interface_distortion`).

    ``attempt`` returns the samples in time order, stamped from ``t0_ns`` on
    (``origin_ns`` and ``t_ns``), ending at neutral (released, centred, zero
    band), so nothing is left in force. ``hold_s`` is how long a motion
    command should be held once it starts (None: the model's own short
    hold). Every random draw comes from ``rng``, so a seed repeats it. The
    model may keep state between attempts (a head array's auto-toggle
    window), as a person remembers what they just did.
    """

    def attempt(self, intended: str, *, t0_ns: int, hold_s: float | None, rng: np.random.Generator) -> list[RawSample]: ...


@dataclass(frozen=True)
class InterfaceTraits:
    """Physical facts about Φ beyond its names.

    ``polarity[φ]`` names the physical side of φ (sip or puff; a stick
    direction; a pad). It is *derived* from ``InterfaceSpec.channels``, the one
    place an interface declares its sides (the assistance safety option "never
    correct across polarity" reads the spec): build traits with
    :meth:`from_spec`, or leave ``polarity`` empty and the host fills it in;
    a polarity that disagrees with the spec is rejected at load.
    ``switches`` are the φ that the default mapping uses as mode switches
    (one per blow or press). ``proportional`` are the φ whose magnitude is meaningful.
    """

    polarity: Mapping[str, str] = field(default_factory=dict)
    switches: frozenset[str] = frozenset()
    proportional: frozenset[str] = frozenset()

    @staticmethod
    def polarity_of(spec: InterfaceSpec) -> dict[str, str]:
        """Each φ's side from the spec's channels; without channels, every φ is its own side."""
        return {a: (spec.channel(a) if spec.channels else a) for a in spec.actions}

    @classmethod
    def from_spec(
        cls, spec: InterfaceSpec, *, switches: frozenset[str] = frozenset(), proportional: frozenset[str] = frozenset()
    ) -> InterfaceTraits:
        return cls(polarity=cls.polarity_of(spec), switches=frozenset(switches), proportional=frozenset(proportional))


@dataclass(frozen=True)
class Example:
    """A named raw stream with the actions it must produce: the plugin's own conformance cases.

    ``actions`` is the expected sequence of non-empty measured actions with
    consecutive repeats collapsed (``["Soft Puff", "Hard Puff"]``).
    ``ticks_ns`` are extra clock ticks to deliver after the samples, for
    rules that fire on time.
    """

    name: str
    samples: Sequence[RawSample]
    actions: Sequence[str]
    config: msgspec.Struct | None = None
    ticks_ns: Sequence[int] = field(default=())


class Interface(Protocol):
    """What every interface plugin must provide (the rest has defaults in :class:`InterfacePlugin`)."""

    name: str
    """The entry-point name; also the default interface instance name."""
    spec: InterfaceSpec
    """Φ in canonical order."""
    config_type: type[msgspec.Struct]
    """The configuration schema; every field has a default, so ``config_type()`` is the default config."""

    def default_mapping(self, *, task: TaskSpec, config: msgspec.Struct) -> ControlMapping: ...

    def discretiser(self, *, config: msgspec.Struct, instance: str) -> Discretiser: ...


class InterfacePlugin:
    """Base class with the default of every optional capability; subclass it, or implement :class:`Interface` directly."""

    name: ClassVar[str]
    spec: ClassVar[InterfaceSpec]
    config_type: ClassVar[type[msgspec.Struct]]
    raw_type: ClassVar[type[msgspec.Struct]] = GenericSample
    """The raw sample message the discretiser consumes."""
    tasks: ClassVar[tuple[TaskSpec, ...]] = (POINT_ROBOT,)
    """Tasks :meth:`default_mapping` knows; the contract kit checks each."""
    contract_version: ClassVar[int] = CONTRACT_VERSION

    def default_mapping(self, *, task: TaskSpec, config: msgspec.Struct) -> ControlMapping:
        raise NotImplementedError

    def discretiser(self, *, config: msgspec.Struct, instance: str) -> Discretiser:
        raise NotImplementedError

    def traits(self, *, config: msgspec.Struct) -> InterfaceTraits:
        """Default: polarity from the spec's channels, the actions the first task's default mapping switches modes with, nothing proportional."""
        mapping = call_accepting(self.default_mapping, task=self.tasks[0], config=config)
        return InterfaceTraits.from_spec(self.spec, switches=mapping_switches(mapping))

    def backends(self) -> Sequence[DeviceBackend]:
        """Device backends that can read this interface's hardware (default: none)."""
        return ()

    def from_device(self, state: DeviceState, *, instance: str, config: msgspec.Struct) -> RawSample:
        """Turn one backend reading into this interface's raw sample (default: a GenericSample)."""
        return GenericSample(
            interface=instance,
            device=state.device,
            t_ns=state.t_ns,
            origin_ns=state.t_ns,
            axes=list(state.axes) if state.connected else [],
            buttons=list(state.buttons) if state.connected else [],
        )

    def keyboard(self, *, config: msgspec.Struct, instance: str) -> KeyboardEmulation | None:
        """A pure key-events → raw-samples emulation so a newcomer can drive without hardware (default: none)."""
        return None

    def calibration(self, *, task: TaskSpec, config: msgspec.Struct) -> CalibrationRecipe | None:
        """Which prompts calibration phases 1 and 2 show (default: none)."""
        return None

    def motion(self, *, config: msgspec.Struct, mapping: ControlMapping | None = None) -> MotionParadigm:
        """The motion paradigm the simulator's teleoperation layer applies to ``mapping`` (default: momentary on the first task's default mapping)."""
        from teleassist.plugins._paradigms import Momentary

        if mapping is None:
            mapping = call_accepting(self.default_mapping, task=self.tasks[0], config=config)
        return Momentary(mapping=mapping, switches=call_accepting(self.traits, config=config).switches)

    def examples(self, *, instance: str) -> Sequence[Example]:
        """Raw streams with the actions they must produce; the contract kit runs them (default: none)."""
        return ()

    def generative(self, *, config: msgspec.Struct, instance: str, impairment: float) -> GenerativeModel | None:
        """A person's raw signal for an intended action, at ``impairment`` in [0, 1] (0: clean, 1: as impaired as the model goes).

        Without one (the default) the synthetic participant cannot drive the
        interface and the simulation study cannot derive its p(φm | φi).
        """
        return None


def mapping_switches(mapping: ControlMapping) -> frozenset[str]:
    """The interface actions ``mapping`` switches modes with, in any mode (what ``traits().switches`` must list)."""
    task = mapping.task
    return frozenset(mapping.phi(mode, a) for mode in task.modes for a in task.mode_switches)


def unknown_task(interface: str, task: TaskSpec, known: Sequence[TaskSpec]) -> Exception:
    """The error ``default_mapping`` raises for a task it has no mapping for."""
    from teleassist.errors import PluginError

    return PluginError(
        f"interface {interface!r} has no default mapping for task {task.name!r}; it knows {', '.join(t.name for t in known)}"
    )


def call_accepting(fn: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """Call ``fn`` with only the keyword arguments it declares: how the contract grows without breaking older plugins (pluggy's rule)."""
    return bind_accepting(fn, **kwargs)(*args)


def accepting(fn: Callable[..., Any], *names: str) -> Callable[..., Any]:
    """``fn``, called with any of the keywords ``names``, passed only those it declares: :func:`call_accepting`
    resolved once for a call made per command. ``fn`` itself when it declares them all (the built-ins do)."""
    accepted = _accepted(getattr(fn, "__func__", fn))
    if accepted is None or accepted.issuperset(names):
        return fn
    return lambda *args, **kwargs: fn(*args, **_declared(kwargs, accepted))


def bind_accepting(fn: Callable[..., Any], **kwargs: Any) -> Callable[..., Any]:
    """``fn`` with those of ``kwargs`` it declares bound: :func:`call_accepting` resolved once, for a per-sample call."""
    return functools.partial(fn, **_declared(kwargs, _accepted(getattr(fn, "__func__", fn))))


def _declared(kwargs: dict[str, Any], accepted: frozenset[str] | None) -> dict[str, Any]:
    return kwargs if accepted is None else {k: v for k, v in kwargs.items() if k in accepted}


@functools.lru_cache(maxsize=1024)
def _accepted(fn: Callable[..., Any]) -> frozenset[str] | None:
    """The keyword names ``fn`` declares, or None when it takes any (``**kwargs``) or cannot be inspected; cached, since hosts call per sample."""
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return None
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return None
    return frozenset(params)


def measured(
    sample: RawSample | None,
    *,
    instance: str,
    action: str = "",
    label: str = "",
    event_id: int = 0,
    magnitude: float = 0.0,
    end: bool = False,
    saturated: bool = False,
    t_ns: int = 0,
) -> MeasuredAction:
    """A measured action that descends from ``sample`` (its origin time is carried over); the bus runtime fills the rest of the header."""
    origin = (sample_time(sample) if sample is not None else 0) or t_ns
    magnitude = 0.0 if magnitude < 0.0 else 1.0 if magnitude > 1.0 else magnitude  # not min/max: two calls, for every sample
    return MeasuredAction(
        interface=instance,
        action=action,
        label=label,
        event_id=event_id,
        magnitude=magnitude,
        end=end,
        saturated=saturated,
        origin_ns=origin,
    )


def finite(value: object, lo: float = -1.0, hi: float = 1.0) -> bool:
    """True for a real number within [lo, hi]: what a discretiser checks before trusting a value handed to it directly."""
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and lo <= value <= hi


def sample_time(sample: RawSample) -> int:
    """The time a discretiser reasons with: the raw sample's origin time, else its publication time."""
    return _int_or_zero(getattr(sample, "origin_ns", 0)) or _int_or_zero(getattr(sample, "t_ns", 0))


def _int_or_zero(value: object) -> int:
    return value if isinstance(value, int) and value > 0 else 0


def attempt_action(actions: Sequence[MeasuredAction]) -> str:
    """What one attempt measured: the command of its strongest measured sample, ties to the command held longest, then the first.

    One attempt at an intended action (a :class:`GenerativeModel` attempt, a
    calibration prompt's blow) is one step of the discrete task; the transient
    commands on its way (a hard blow passes the soft band, a head array's toggle
    tap precedes the reverse push) are not what it did. "" when nothing in
    ``actions`` carries a command.
    """
    best: dict[str, tuple[float, int, int]] = {}  # command -> (strongest magnitude, ns held, first position)
    for k, a in enumerate(actions):
        if not a.action:
            continue
        held = max(0, actions[k + 1].origin_ns - a.origin_ns) if k + 1 < len(actions) else 0
        magnitude, total, first = best.get(a.action, (-1.0, 0, k))
        best[a.action] = (max(magnitude, a.magnitude), total + held, first)
    if not best:
        return ""
    return max(best, key=lambda c: (round(best[c][0], 9), best[c][1], -best[c][2]))


def command_of(action: MeasuredAction, *, outcome: str = "passed") -> RobotCommand:
    """The robot command a measured action becomes when assistance passes it unchanged."""
    return RobotCommand(
        interface=action.interface,
        event_id=action.event_id,
        action=action.action,
        magnitude=action.magnitude if action.action else 0.0,
        end=action.end,
        outcome=outcome,
        origin_ns=action.origin_ns,  # type: ignore[arg-type]
    )
