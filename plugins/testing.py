"""The contract kits: conformance rules any interface plugin package (and, below, any robot plugin) runs against itself.

A robot plugin's kit is :class:`RobotContract` (``plugin = "<robot name>"``),
:func:`check_robot` and :func:`assert_robot_conforms`, rules R1-R8
(:data:`ROBOT_RULES`, documented in ``plugins/README.md``); the interface's is below.

Use it from a plugin's own tests::

    from teleassist.plugins.testing import InterfaceContract

    class TestContract(InterfaceContract):
        plugin = "chin_switch"        # the entry-point name

or from the command line: ``teleassist plugins check chin_switch``.

The rules (LCM-style: raw samples in, measured actions out, what must hold):

C1  load        The plugin loads by name through the ``teleassist.interfaces`` entry points and passes
                validation: its name, Φ, a config schema whose defaults build, keyword-only methods
                without stray arguments, a default mapping over Φ for every declared task, a
                discretiser with step/tick/deadline/reset and a ``rejected`` counter, traits over Φ.
C2  config      The default configuration round-trips through JSON, has a JSON Schema, and an unknown
                field is rejected with a ConfigError (a typo in a config file never passes silently).
C3  examples    Every example the plugin ships produces exactly its expected actions.
C4  output      On every input stream (examples, keyboard emulation): each raw sample is a valid wire
                message of the plugin's raw type; ``step`` returns a list of MeasuredAction whose
                interface is the instance name, action is in Φ or "", magnitude in [0, 1]; event ids never
                decrease; an end marker carries no command; no command reuses the id of an ended event.
C5  determinism Two fresh discretisers fed the same stream produce byte-identical outputs.
C6  garbage     A sample with NaN, infinite or out-of-range values, a wrong type, or None, handed
                directly to ``step`` mid-stream: no exception, no command, the ``rejected`` counter grows.
C7  reset       After any prefix of a stream, ``reset`` yields no command, and the discretiser goes on.
C8  keyboard    (if any) every bound key produces valid raw samples; releasing every key and ticking
                leaves no command in force.
C9  calibration (if any) phase 1 shows every (mode, action) of each task, phase 2 asks only for actions
                of Φ, and both phases build valid CalibrationPrompt messages.
C10 motion      The motion paradigm turns the commands of every stream into at most one mode switch per
                event (another event's stray end never re-arms it), stops on every end marker, on an
                action outside the mapping and ``max_silence_s`` after the last command of an open event
                (a late command of that event does not resume motion), and ``stop`` stops.
C11 device      A reading from a lost device becomes a raw sample that leaves no command in force;
                every backend has a unique name and lists devices without raising.
C12 resume      After garbage, a reset, or a lost device (its ``from_device`` reading, then ``reset``) in the
                middle of a blow or press, the rest of that same blow or press carries no command: nothing
                resumes until the interface has been back at neutral (release, zero band, centre); after
                neutral, commands come back. A device that repeats its held state after the reset (an
                event-driven device reports its state again when it comes back) gets no command either.
C13 traits      For every task, the actions the default mapping switches modes with are ``traits().switches``,
                and none of those moves the robot in any mode.
C14 generative  (if any) for every action of Φ, clean attempts (impairment 0) of the generative model are
                measured as that action by the plugin's own discretiser; at every impairment the attempts are
                valid raw samples in time order from their start, leave nothing in force once they and the
                timers after them are done, a motion attempt lasts its hold, and a seed repeats them byte for byte.

Every stream is run to the end of its timers: after its last sample the kit delivers the discretiser's
ticks for another :data:`SETTLE_S` seconds, so a command a timer releases after the device fell silent
(a stuck pedal) is seen. The generative model's attempts (impairment 0.5) are input streams of C4-C7,
C10-C12 like the examples and the keyboard's.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import msgspec
import numpy as np

from teleassist.errors import ConfigError, PluginError
from teleassist.plugins._contract import Example, attempt_action, command_of, mapping_switches, sample_time
from teleassist.plugins._keyboard import KeyEvent
from teleassist.plugins._paradigms import DEFAULT_MAX_SILENCE_S
from teleassist.plugins._player import fire_due, play
from teleassist.plugins._registry import LoadedInterface, load_interface, validate_interface
from teleassist.plugins.devices import DeviceState
from teleassist.schemas import STREAM_TYPES, CalibrationPrompt, MeasuredAction, RobotCommand, Stream, decoder, encode

__all__ = [
    "ROBOT_RULES",
    "RULES",
    "ContractViolation",
    "InterfaceContract",
    "RobotContract",
    "RobotContractViolation",
    "RuleResult",
    "assert_conforms",
    "assert_robot_conforms",
    "check_interface",
    "check_robot",
    "corruptions",
    "generative_streams",
    "keyboard_streams",
]

INSTANCE = "contract"
_BAD_FLOATS = (math.nan, math.inf, -math.inf, 2.0, -3.0, 1e300)
_POSITIONS = 24
"""Stream positions at which garbage and reset are tried (spread evenly, first and last included)."""
SETTLE_S = 10.0
"""How long after a stream's last sample its timers are still delivered, seconds (every window a plugin may configure is shorter)."""
IMPAIRMENT = 0.5
"""The generative model's impairment in the streams the other rules run on."""
_REPEATS = 5
"""How often C12 repeats the held state after a reset."""
_CLEAN_ATTEMPTS = 6
"""C14: clean attempts per action, in a row."""
_NS = 1_000_000_000


class ContractViolation(AssertionError):
    """A plugin broke a rule of the contract; the message names the rule and what happened."""


@dataclass(frozen=True)
class RuleResult:
    rule: str
    title: str
    ok: bool
    detail: str = ""


def _compress(actions: Sequence[str]) -> list[str]:
    out: list[str] = []
    for a in actions:
        if a and (not out or out[-1] != a):
            out.append(a)
    return out


def keyboard_streams(plugin: LoadedInterface, *, config: msgspec.Struct | None = None) -> list[Example]:
    """For each bound key: press it, let the emulation tick for 0.6 s at its rate, release it, tick until quiet."""
    out: list[Example] = []
    for key in plugin.keyboard(config=config, instance=INSTANCE).bindings if plugin.keyboard(config=config, instance=INSTANCE) else ():
        kb = plugin.keyboard(config=config, instance=INSTANCE)
        step_ns = int(1e9 / kb.rate_hz)
        t = 1_000_000_000
        samples = list(kb.handle(KeyEvent(key=key, down=True, t_ns=t)))
        for _ in range(int(0.6 * kb.rate_hz)):
            t += step_ns
            samples += kb.tick(t_ns=t)
        t += step_ns
        samples += kb.handle(KeyEvent(key=key, down=False, t_ns=t))
        for _ in range(int(0.6 * kb.rate_hz)):
            t += step_ns
            samples += kb.tick(t_ns=t)
        out.append(Example(f"key {key!r}", samples, actions=()))
    return out


def corruptions(sample: Any) -> Iterator[tuple[str, Any]]:
    """Garbage variants of a raw sample: every float field or element replaced by NaN, ±inf, out-of-range values, or the wrong type."""
    if not isinstance(sample, msgspec.Struct):
        return
    for name in sample.__struct_fields__:
        value = getattr(sample, name)
        if name in ("interface", "device", "session", "source"):
            continue
        if isinstance(value, float):
            for bad in _BAD_FLOATS:
                yield f"{name}={bad}", msgspec.structs.replace(sample, **{name: bad})
            yield f"{name}='x'", msgspec.structs.replace(sample, **{name: "x"})
        elif isinstance(value, bool):
            yield f"{name}=None", msgspec.structs.replace(sample, **{name: None})
        elif isinstance(value, list) and value:
            for bad in (*_BAD_FLOATS, None, 7):
                yield f"{name}[0]={bad}", msgspec.structs.replace(sample, **{name: [bad, *value[1:]]})
            yield f"{name}=None", msgspec.structs.replace(sample, **{name: None})
    yield "None", None


def _attempts(
    plugin: LoadedInterface, intended: str, *, impairment: float, count: int, seed: int, hold_s: float | None = None
) -> list[list[Any]]:
    """``count`` attempts at ``intended`` in a row, one second apart after each other's end, from a fresh generative model."""
    person = plugin.generative(instance=INSTANCE, impairment=impairment)
    rng = np.random.default_rng(seed)
    out, t = [], _NS
    for _ in range(count):
        samples = list(person.attempt(intended, t0_ns=t, hold_s=hold_s, rng=rng))
        out.append(samples)
        t = max([t, *(sample_time(x) for x in samples)]) + _NS
    return out


def generative_streams(plugin: LoadedInterface, *, impairment: float = IMPAIRMENT) -> list[Example]:
    """For each action of Φ: two attempts in a row by the plugin's generative model at ``impairment`` (none without one)."""
    if plugin.generative(instance=INSTANCE) is None:
        return []
    return [
        Example(f"attempts at {phi!r}", [x for a in _attempts(plugin, phi, impairment=impairment, count=2, seed=i) for x in a], ())
        for i, phi in enumerate(plugin.spec.actions)
    ]


def _streams(plugin: LoadedInterface) -> list[Example]:
    return [*plugin.examples(instance=INSTANCE), *keyboard_streams(plugin), *generative_streams(plugin)]


def _settle(disc: Any, samples: Sequence[Any]) -> list[MeasuredAction]:
    """The ticks a live adapter delivers for :data:`SETTLE_S` after the last of ``samples``."""
    last = max((sample_time(x) for x in samples if x is not None), default=0)
    return fire_due(disc, last + round(SETTLE_S * _NS)) if last else []


def _positions(n: int) -> list[int]:
    if n <= _POSITIONS:
        return list(range(n))
    return sorted({round(i * (n - 1) / (_POSITIONS - 1)) for i in range(_POSITIONS)})


def _prefixes(plugin: LoadedInterface, ex: Example, positions: Sequence[int]) -> Iterator[tuple[int, Any]]:
    """A discretiser that has seen exactly ``samples[:i]``, for each i in ``positions`` (a copy each time, so the caller may use it up)."""
    disc, fed = _disc(plugin, ex), 0
    for i in positions:
        for s in ex.samples[fed:i]:
            disc.step(s)
        fed = i
        try:
            yield i, copy.deepcopy(disc)
        except Exception:  # a discretiser that cannot be copied is replayed instead
            fresh = _disc(plugin, ex)
            for s in ex.samples[:i]:
                fresh.step(s)
            yield i, fresh


def _disc(plugin: LoadedInterface, ex: Example) -> Any:
    return plugin.discretiser(config=ex.config, instance=INSTANCE)


def _run(plugin: LoadedInterface, ex: Example) -> list[MeasuredAction]:
    """The stream through a fresh discretiser, its extra ticks, then its timers to the end (:func:`_settle`)."""
    disc = _disc(plugin, ex)
    out = [a for p in play(ex.samples, disc) for a in p.actions]
    for t in ex.ticks_ns:
        out += disc.tick(t_ns=t)
    return out + _settle(disc, ex.samples)


def _check_outputs(plugin: LoadedInterface, name: str, actions: Any) -> None:
    if not isinstance(actions, list) or not all(isinstance(a, MeasuredAction) for a in actions):
        raise ContractViolation(f"{name}: step returned {type(actions).__name__}, not a list of MeasuredAction")
    valid = set(plugin.spec.actions) | {""}
    for a in actions:
        if a.interface != INSTANCE:
            raise ContractViolation(f"{name}: measured action for interface {a.interface!r}, not the instance {INSTANCE!r}")
        if a.action not in valid:
            raise ContractViolation(f"{name}: action {a.action!r} is not in Φ ({', '.join(plugin.spec.actions)}) nor ''")
        if not 0.0 <= a.magnitude <= 1.0:
            raise ContractViolation(f"{name}: magnitude {a.magnitude} outside [0, 1]")
        if a.end and a.action:
            raise ContractViolation(f"{name}: end marker of event {a.event_id} carries the command {a.action!r}")


def rule_load(plugin: LoadedInterface) -> None:
    validate_interface(plugin.plugin, info=plugin.info)


def rule_config(plugin: LoadedInterface) -> None:
    cfg = plugin.config()
    again = plugin.config(msgspec.json.encode(cfg))
    if msgspec.to_builtins(again) != msgspec.to_builtins(cfg):
        raise ContractViolation("the default configuration does not survive a JSON round trip")
    msgspec.json.schema(plugin.config_type)
    try:
        plugin.config({"no_such_setting_xyz": 1})
    except ConfigError:
        return
    raise ContractViolation("an unknown configuration field was accepted; declare the config Struct with forbid_unknown_fields=True")


def rule_examples(plugin: LoadedInterface) -> None:
    for ex in plugin.examples(instance=INSTANCE):
        got = _compress([a.action for a in _run(plugin, ex)])
        if got != list(ex.actions):
            raise ContractViolation(f"example {ex.name!r}: expected actions {list(ex.actions)}, got {got}")


def rule_output(plugin: LoadedInterface) -> None:
    raw = decoder(Stream.RAW)
    for ex in _streams(plugin):
        disc = _disc(plugin, ex)
        last_id, ended = 0, set()
        for i, sample in enumerate(ex.samples):
            if type(sample) is not plugin.raw_type:
                raise ContractViolation(
                    f"{ex.name} sample {i}: {type(sample).__name__} is not the plugin's raw_type {plugin.raw_type.__name__}"
                )
            try:
                raw.decode(encode(sample))
            except msgspec.ValidationError as exc:
                raise ContractViolation(f"{ex.name} sample {i} is not a valid raw message: {exc}") from None
            actions = disc.step(sample)
            _check_outputs(plugin, f"{ex.name} sample {i}", actions)
            for a in actions:
                if a.event_id < last_id:
                    raise ContractViolation(f"{ex.name} sample {i}: event id went back from {last_id} to {a.event_id}")
                last_id = a.event_id
                if a.action and a.event_id in ended:
                    raise ContractViolation(f"{ex.name} sample {i}: command {a.action!r} in event {a.event_id}, which had ended")
                if a.end:
                    ended.add(a.event_id)


def rule_determinism(plugin: LoadedInterface) -> None:
    for ex in _streams(plugin):
        a, b = _run(plugin, ex), _run(plugin, ex)
        if [encode(x) for x in a] != [encode(x) for x in b]:
            raise ContractViolation(f"{ex.name}: two fresh discretisers gave different outputs for the same samples")


def rule_garbage(plugin: LoadedInterface) -> None:
    for ex in _streams(plugin):
        for i in _positions(len(ex.samples)):
            for what, bad in corruptions(ex.samples[i]):
                _, disc = next(_prefixes(plugin, ex, [i]))
                before = disc.rejected
                try:
                    actions = disc.step(bad)
                except Exception as exc:
                    raise ContractViolation(f"{ex.name} sample {i} with {what}: step raised {type(exc).__name__}: {exc}") from None
                _check_outputs(plugin, f"{ex.name} sample {i} with {what}", actions)
                if any(a.action for a in actions):
                    raise ContractViolation(
                        f"{ex.name} sample {i} with {what}: garbage produced the command {[a.action for a in actions if a.action]}"
                    )
                if disc.rejected <= before:
                    raise ContractViolation(f"{ex.name} sample {i} with {what}: the rejected counter did not grow")


def rule_reset(plugin: LoadedInterface) -> None:
    for ex in _streams(plugin):
        for i, disc in _prefixes(plugin, ex, [*_positions(len(ex.samples)), len(ex.samples)]):
            out = disc.reset(t_ns=10**18)
            _check_outputs(plugin, f"{ex.name} reset after {i} samples", out)
            if any(a.action for a in out):
                raise ContractViolation(f"{ex.name} reset after {i} samples: produced a command")
            for s in ex.samples:
                _check_outputs(plugin, f"{ex.name} after reset", disc.step(s))


def _in_force(actions: Sequence[MeasuredAction]) -> str:
    """The command still in force after ``actions``: the last one, unless an end or a no-command followed it."""
    return actions[-1].action if actions and not actions[-1].end else ""


def rule_keyboard(plugin: LoadedInterface) -> None:
    if plugin.keyboard() is None:
        return
    kb = plugin.keyboard()
    if not kb.bindings or not all(isinstance(k, str) and isinstance(v, str) for k, v in kb.bindings.items()) or not kb.rate_hz > 0:
        raise ContractViolation("the keyboard emulation needs non-empty string bindings and a positive rate_hz")
    for ex in keyboard_streams(plugin):
        actions = _run(plugin, Example(ex.name, ex.samples, ()))
        if _in_force(actions):
            raise ContractViolation(f"{ex.name}: after releasing the key, {_in_force(actions)!r} is still in force")


def rule_calibration(plugin: LoadedInterface) -> None:
    for task in plugin.tasks:
        recipe = plugin.calibration(task=task)
        if recipe is None:
            continue
        shown = {(i.mode, i.action) for i in recipe.phase1}
        missing = {(m, a) for m in task.modes for a in task.actions} - shown
        if missing:
            raise ContractViolation(f"calibration for {task.name}: phase 1 never shows {sorted(missing)}")
        if recipe.mapping.interface != plugin.spec:
            raise ContractViolation(f"calibration for {task.name}: the recipe is for interface {recipe.mapping.interface.name}")
        dec = msgspec.msgpack.Decoder(CalibrationPrompt)
        for phase in (1, 2):
            for prompt in recipe.prompts(phase=phase, participant="P00", interface=INSTANCE, seed=1):
                dec.decode(encode(prompt))


def _commands(plugin: LoadedInterface, ex: Example) -> list[tuple[int, RobotCommand]]:
    """The stream's measured actions as the robot commands assistance would pass, with their (non-decreasing) times."""
    out, t = [], 0
    for a in _run(plugin, ex):
        t = max(t, a.origin_ns)
        out.append((t, command_of(a)))
    return out


def rule_motion(plugin: LoadedInterface) -> None:
    for ex in _streams(plugin):
        motion = plugin.motion(config=ex.config)
        silence_ns = int(getattr(motion, "max_silence_s", DEFAULT_MAX_SILENCE_S) * 1e9)
        commands = _commands(plugin, ex)
        switches: dict[int, int] = {}
        for i, (t, c) in enumerate(commands):
            drive = motion.step(c, t_ns=t)
            if drive.switch:
                switches[c.event_id] = switches.get(c.event_id, 0) + 1
                if switches[c.event_id] > 1:
                    raise ContractViolation(f"{ex.name}: event {c.event_id} switched mode {switches[c.event_id]} times")
                _check_relock(plugin, ex, commands, i)
            if c.end and drive.moving and motion.name in ("momentary", "proportional"):
                raise ContractViolation(f"{ex.name}: {motion.name} motion continued after the end of event {c.event_id}")
        if motion.stop().moving:
            raise ContractViolation(f"{ex.name}: stop() did not stop")
        unknown = RobotCommand(interface=INSTANCE, action="\u2400 not an action", event_id=10**9, magnitude=1.0)
        drive = plugin.motion(config=ex.config).step(unknown, t_ns=0)
        if drive.moving or drive.switch:
            raise ContractViolation(f"{ex.name}: an action outside the mapping was acted on: {drive}")
        _check_stale(plugin, ex, commands, silence_ns)


def _replayed(plugin: LoadedInterface, ex: Example, commands: Sequence[tuple[int, RobotCommand]]) -> Any:
    """A fresh motion paradigm that has seen ``commands``."""
    motion = plugin.motion(config=ex.config)
    for t, c in commands:
        motion.step(c, t_ns=t)
    return motion


def _check_relock(plugin: LoadedInterface, ex: Example, commands: Sequence[tuple[int, RobotCommand]], i: int) -> None:
    """After a switch, another event's stray no-command and end must not re-arm the switching event."""
    motion, name = _replayed(plugin, ex, commands[: i + 1]), ex.name
    t, command = commands[i]
    other = command.event_id + 1_000_000
    motion.step(RobotCommand(interface=INSTANCE, action="", event_id=other), t_ns=t)
    motion.step(RobotCommand(interface=INSTANCE, action="", event_id=other, end=True), t_ns=t)
    if motion.step(command, t_ns=t).switch:
        raise ContractViolation(f"{name}: event {command.event_id} switched again after the end of another event {other}")


def _check_stale(plugin: LoadedInterface, ex: Example, commands: Sequence[tuple[int, RobotCommand]], silence_ns: int) -> None:
    """Cut the stream after a command that leaves its event open (the upstream died): silence must stop, and a late command must not resume."""
    for i in _positions(len(commands)):
        t, last = commands[i]
        if last.end:
            continue
        motion = _replayed(plugin, ex, commands[: i + 1])
        was_moving = motion.tick(t_ns=t).moving
        if motion.tick(t_ns=t + silence_ns + 1).moving:
            raise ContractViolation(
                f"{ex.name}: still moving {silence_ns / 1e9:g} s after the last command of open event {last.event_id} (hold-until-stale)"
            )
        if was_moving and motion.step(last, t_ns=t + silence_ns + 2).moving:
            raise ContractViolation(f"{ex.name}: a late command of event {last.event_id} resumed motion after it went stale")


def rule_device(plugin: LoadedInterface) -> None:
    lost = plugin.from_device(DeviceState(device="lost", t_ns=2 * 10**18, connected=False), instance=INSTANCE)
    if type(lost) not in STREAM_TYPES[Stream.RAW] or type(lost) is not plugin.raw_type:
        raise ContractViolation(f"from_device returned {type(lost).__name__}, not the plugin's raw_type {plugin.raw_type.__name__}")
    for ex in _streams(plugin):
        disc = _disc(plugin, ex)
        actions = [a for p in play(ex.samples, disc) for a in p.actions] + disc.step(lost)
        actions += _settle(disc, ex.samples)
        if _in_force(actions):
            raise ContractViolation(f"{ex.name}: after a lost-device reading, {_in_force(actions)!r} is still in force")
    names = [b.name for b in plugin.backends()]
    if len(set(names)) != len(names):
        raise ContractViolation(f"backend names are not unique: {names}")
    for b in plugin.backends():
        if not isinstance(b.list_devices(), list):
            raise ContractViolation(f"backend {b.name!r}: list_devices() did not return a list")


def _open_event(outputs: Sequence[Sequence[MeasuredAction]]) -> int | None:
    """The event open after these per-sample outputs: the newest id (> 0) seen without its end marker."""
    seen, ended = set(), set()
    for actions in outputs:
        for a in actions:
            if a.event_id > 0:
                seen.add(a.event_id)
            if a.end:
                ended.add(a.event_id)
    still = seen - ended
    return max(still) if still else None


def _faults(plugin: LoadedInterface, ex: Example, i: int, held: bool) -> Iterator[tuple[str, Callable[[Any], list[MeasuredAction]]]]:
    """The faults C12 tries before sample ``i``: the first garbage variant of the sample, None, a reset, a lost device, and
    (when sample ``i - 1`` was ``held``: it carried a command) a reset followed by the device repeating that held state.

    A lost device is what the host does when a backend reports one: step the
    plugin's reading of the loss (``from_device`` of a disconnected state), then ``reset``.
    """
    first = next(corruptions(ex.samples[i]), None)
    if first is not None:
        what, bad = first
        yield what, lambda disc: disc.step(bad)
    yield "None", lambda disc: disc.step(None)
    t = sample_time(ex.samples[i - 1]) if i else 0
    yield "reset", lambda disc: disc.reset(t_ns=t)
    lost = plugin.from_device(DeviceState(device="lost", t_ns=t, connected=False), instance=INSTANCE, config=ex.config)
    yield "a lost device", lambda disc: disc.step(lost) + disc.reset(t_ns=t)
    if i and held:
        state = ex.samples[i - 1]
        yield (
            "a reset, then the device repeating its held state",
            lambda disc: disc.reset(t_ns=t) + [a for k in range(1, _REPEATS + 1) for a in disc.step(_restamped(state, t + k * 1_000_000))],
        )


def _restamped(sample: Any, t_ns: int) -> Any:
    """A copy of ``sample`` sent again at ``t_ns``."""
    if not isinstance(sample, msgspec.Struct):
        return sample
    fields = {f: t_ns for f in ("origin_ns", "t_ns") if f in sample.__struct_fields__}
    return msgspec.structs.replace(sample, **fields)


def rule_resume(plugin: LoadedInterface) -> None:
    for ex in _streams(plugin):
        clean_disc = _disc(plugin, ex)
        clean = [clean_disc.step(s) for s in ex.samples]
        n = len(ex.samples)
        for i in _positions(n):
            event = _open_event(clean[:i])
            if event is None:
                continue
            k = next((j for j in range(i, n) if any(a.end and a.event_id == event for a in clean[j])), n - 1)
            neutral = next((j for j in range(k, n) if _open_event(clean[: j + 1]) is None), n - 1)  # nothing open: back at neutral
            later = any(a.action for out in clean[neutral + 1 :] for a in out)
            held = any(a.action for a in clean[i - 1]) if i else False
            for what, fault in _faults(plugin, ex, i, held):
                _, disc = next(_prefixes(plugin, ex, [i]))
                during = [a.action for a in fault(disc) if a.action]
                if during:
                    raise ContractViolation(f"{ex.name}: {what} before sample {i}, in the middle of event {event}, produced {during}")
                for j in range(i, n):
                    out = disc.step(ex.samples[j])
                    if j <= k and any(a.action for a in out):
                        raise ContractViolation(
                            f"{ex.name}: after {what} before sample {i}, in the middle of event {event}, sample {j} of that same "
                            f"blow or press produced {[a.action for a in out if a.action]}: nothing may resume until neutral"
                        )
                    if j > k and any(a.action for a in out):
                        break
                else:
                    if later:
                        raise ContractViolation(f"{ex.name}: after {what} before sample {i}, no command ever came back, even after neutral")


def rule_traits(plugin: LoadedInterface) -> None:
    switches = plugin.traits().switches
    for task in plugin.tasks:
        mapping = plugin.default_mapping(task=task)
        switching = mapping_switches(mapping)
        moving = {mapping.phi(mode, a) for mode in task.modes for a in task.actions if a not in task.mode_switches}
        missing, both = sorted(switching - switches), sorted(switches & moving)
        if missing:
            raise ContractViolation(
                f"task {task.name}: the default mapping switches mode with {', '.join(missing)}, which traits().switches does not list"
            )
        if both:
            raise ContractViolation(f"task {task.name}: traits().switches lists {', '.join(both)}, which the default mapping moves with")


def rule_generative(plugin: LoadedInterface) -> None:
    if plugin.generative(instance=INSTANCE) is None:
        return
    raw = decoder(Stream.RAW)
    motion = [phi for phi in plugin.spec.actions if phi not in plugin.traits().switches]
    for impairment in (0.0, IMPAIRMENT, 1.0):
        for i, phi in enumerate(plugin.spec.actions):
            attempts = _attempts(plugin, phi, impairment=impairment, count=_CLEAN_ATTEMPTS, seed=i)
            again = _attempts(plugin, phi, impairment=impairment, count=_CLEAN_ATTEMPTS, seed=i)
            if [[encode(x) for x in a] for a in attempts] != [[encode(x) for x in a] for a in again]:
                raise ContractViolation(f"attempts at {phi!r} (impairment {impairment}): the same seed gave other samples")
            disc = plugin.discretiser(instance=INSTANCE)
            t0 = _NS
            for k, samples in enumerate(attempts):
                where = f"attempt {k + 1} at {phi!r} (impairment {impairment})"
                if not samples:
                    raise ContractViolation(f"{where}: no samples")
                last = t0
                for n, x in enumerate(samples):
                    if type(x) is not plugin.raw_type:
                        raise ContractViolation(f"{where}, sample {n}: {type(x).__name__} is not the raw_type {plugin.raw_type.__name__}")
                    try:
                        raw.decode(encode(x))
                    except msgspec.ValidationError as exc:
                        raise ContractViolation(f"{where}, sample {n} is not a valid raw message: {exc}") from None
                    if sample_time(x) < last:
                        raise ContractViolation(f"{where}, sample {n}: its time goes back before {last} (the attempt starts at {t0})")
                    last = sample_time(x)
                actions = [a for p in play(samples, disc) for a in p.actions] + _settle(disc, samples)
                _check_outputs(plugin, where, actions)
                if _in_force(actions):
                    raise ContractViolation(f"{where}: {_in_force(actions)!r} is still in force after the attempt and its timers")
                if impairment == 0.0 and attempt_action(actions) != phi:
                    raise ContractViolation(f"{where}: the discretiser measured {attempt_action(actions) or 'no command'!r}")
                t0 = last + _NS
        for phi in motion:
            [samples] = _attempts(plugin, phi, impairment=impairment, count=1, seed=99, hold_s=1.5)
            if sample_time(samples[-1]) - _NS < 1.5 * _NS:
                raise ContractViolation(f"an attempt at {phi!r} held for 1.5 s ended after {(sample_time(samples[-1]) - _NS) / _NS:.2f} s")


RULES: tuple[tuple[str, str, Callable[[LoadedInterface], None]], ...] = (
    ("C1", "load", rule_load),
    ("C2", "config", rule_config),
    ("C3", "examples", rule_examples),
    ("C4", "output", rule_output),
    ("C5", "determinism", rule_determinism),
    ("C6", "garbage", rule_garbage),
    ("C7", "reset", rule_reset),
    ("C8", "keyboard", rule_keyboard),
    ("C9", "calibration", rule_calibration),
    ("C10", "motion", rule_motion),
    ("C11", "device", rule_device),
    ("C12", "resume", rule_resume),
    ("C13", "traits", rule_traits),
    ("C14", "generative", rule_generative),
)


def _loaded(plugin: str | LoadedInterface | object) -> LoadedInterface:
    if isinstance(plugin, LoadedInterface):
        return plugin
    if isinstance(plugin, str):
        return load_interface(plugin)
    return validate_interface(plugin)


def check_interface(plugin: str | LoadedInterface | object) -> list[RuleResult]:
    """Run every rule; a plugin that does not even load fails C1 and skips the rest."""
    try:
        loaded = _loaded(plugin)
    except PluginError as exc:
        return [RuleResult("C1", "load", False, str(exc))]
    results = []
    for rule, title, fn in RULES:
        try:
            fn(loaded)
            results.append(RuleResult(rule, title, True))
        except (ContractViolation, PluginError, ConfigError) as exc:
            results.append(RuleResult(rule, title, False, str(exc)))
        except Exception as exc:  # the plugin's own code crashed: that is a failure of the rule, with its name
            results.append(RuleResult(rule, title, False, f"{type(exc).__name__}: {exc}"))
    return results


def assert_conforms(plugin: str | LoadedInterface | object) -> None:
    """Raise :class:`ContractViolation` listing every failed rule."""
    failed = [r for r in check_interface(plugin) if not r.ok]
    if failed:
        raise ContractViolation("; ".join(f"{r.rule} {r.title}: {r.detail}" for r in failed))


class InterfaceContract:
    """Subclass in a plugin package's tests with ``plugin = "<entry-point name>"``: one test per rule."""

    plugin: ClassVar[str]

    def _rule(self, rule: str) -> None:
        loaded = _loaded(self.plugin)
        fn = next(f for r, _, f in RULES if r == rule)
        fn(loaded)


def _rule_test(rule: str, title: str, doc: str) -> Callable[[InterfaceContract], None]:
    def test(self: InterfaceContract) -> None:
        self._rule(rule)

    test.__name__ = f"test_{rule.lower()}_{title}"
    test.__doc__ = doc
    return test


for _rule, _title, _fn in RULES:  # one test per rule, so pytest reports each by name
    setattr(
        InterfaceContract, f"test_{_rule.lower()}_{_title}", _rule_test(_rule, _title, f"{_rule} {_title}: see teleassist.plugins.testing.")
    )


from teleassist.plugins._robot_kit import (  # noqa: E402  (after RuleResult, which the robot kit reports with)
    ROBOT_RULES,
    RobotContract,
    RobotContractViolation,
    assert_robot_conforms,
    check_robot,
)
