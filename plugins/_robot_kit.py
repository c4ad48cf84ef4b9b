"""The robot contract kit: rules R1-R8 any robot plugin runs against itself (re-exported by :mod:`teleassist.plugins.testing`).

R1 load      The robot loads by name through the ``teleassist.robots`` entry points and passes validation: its name, a config
             schema whose defaults build, a trial Struct, keyword-only methods without stray arguments, tasks as TaskSpecs.
R2 config    The default configuration round-trips through JSON, has a JSON Schema, and an unknown field is rejected.
R3 mapping   At least one installed interface drives it; each mapping it gives is that interface's f onto one of its tasks.
R4 trials    (if it draws any) two draws with one seed are equal, and every trial round-trips through its JSON.
R5 state     Before and after ``begin``, idle steps leave it still; every state is a valid RobotState whose mode is one of
             the task's, whose a* is a task action or "", and whose action costs are empty or one per task action.
R6 drive     (a robot that knows its task and has no subscriptions: a simulated one) following a* through f, one event per
             mode switch, reaches the goal within the trial's limit, with a successful outcome; the optimal-action query of a
             state gives that state's a* and costs.
R7 stop      ``stop`` in the middle of a motion, and a step without input, leave it not moving.
R8 garbage   (if it subscribes to anything) empty, short and random payloads on every subscription, and a sample on a key it did
             not ask for, never raise, never move it, and are counted in ``rejected``.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from typing import Any, ClassVar

import msgspec

from teleassist.errors import ConfigError, PluginError
from teleassist.plugins._registry import available, load_interface, load_robot, validate_robot
from teleassist.plugins._robot import LoadedRobot
from teleassist.schemas import RobotState, Stream, decoder, encode
from teleassist.task.dynamics import NO_INPUT, RobotInput

ZID = "0" * 31 + "1"
_DT = 0.01
_NS = 1_000_000_000
_GARBAGE = (b"", b"\x00", b"\x00\x01\x00\x00", b"\xff" * 64, bytes(range(256)))


class RobotContractViolation(AssertionError):
    """A robot broke a rule of the contract; the message names the rule and what happened."""


def _loaded(robot: str | LoadedRobot) -> LoadedRobot:
    return robot if isinstance(robot, LoadedRobot) else load_robot(robot)


def _drivers(robot: LoadedRobot) -> Iterator[tuple[str, Any]]:
    """(interface name, its mapping onto this robot) for every installed interface that drives it."""
    for name in available("interface"):
        try:
            interface = load_interface(name)
            yield name, robot.mapping(interface=interface)
        except PluginError:
            continue


def _session(robot: LoadedRobot) -> tuple[Any, Any]:
    """A robot opened for the first interface that drives it, and one of its trials (None when it draws none)."""
    _, mapping = next(_drivers(robot), (None, None))
    if mapping is None:
        raise RobotContractViolation("no installed interface drives this robot (every mapping() raised PluginError)")
    try:
        trial = robot.trials(n=1, seed=1, time_limit_s=600.0)[0]
    except PluginError:
        trial = None
    return robot.open(mapping=mapping, dt=_DT), trial


def _valid_state(robot: Any, msg: Any, where: str) -> RobotState:
    if not isinstance(msg, RobotState):
        raise RobotContractViolation(f"{where}: message() returned {type(msg).__name__}, not a RobotState")
    try:
        decoder(Stream.STATE).decode(encode(msg))
    except msgspec.ValidationError as exc:
        raise RobotContractViolation(f"{where}: the state is not a valid wire message: {exc}") from None
    task = robot.mapping.task
    if msg.mode not in task.modes:
        raise RobotContractViolation(f"{where}: mode {msg.mode!r} is not one of {', '.join(task.modes)}")
    if msg.optimal_action not in (*task.actions, ""):
        raise RobotContractViolation(f"{where}: a* {msg.optimal_action!r} is not a task action")
    if msg.action_costs and len(msg.action_costs) != len(task.actions):
        raise RobotContractViolation(f"{where}: {len(msg.action_costs)} action costs for {len(task.actions)} task actions")
    return msg


def rule_load(robot: LoadedRobot) -> None:
    validate_robot(robot.plugin, info=robot.info)


def rule_config(robot: LoadedRobot) -> None:
    cfg = robot.config()
    if msgspec.to_builtins(robot.config(msgspec.json.encode(cfg))) != msgspec.to_builtins(cfg):
        raise RobotContractViolation("the default configuration does not survive a JSON round trip")
    msgspec.json.schema(robot.config_type)
    try:
        robot.config({"no_such_setting_xyz": 1})
    except ConfigError:
        return
    raise RobotContractViolation("an unknown configuration field was accepted; declare the config Struct with forbid_unknown_fields=True")


def rule_mapping(robot: LoadedRobot) -> None:
    drivers = list(_drivers(robot))
    if not drivers:
        raise RobotContractViolation("no installed interface drives this robot (every mapping() raised PluginError)")
    tasks = robot.tasks()
    for name, mapping in drivers:
        if mapping.task not in tasks or mapping.interface != load_interface(name).spec:
            raise RobotContractViolation(f"mapping() for {name} maps {mapping.interface.name}->{mapping.task.name}")


def rule_trials(robot: LoadedRobot) -> None:
    try:
        first = robot.trials(n=3, seed=7, time_limit_s=60.0)
    except PluginError:
        return  # a robot that draws no trials of its own runs trial sets and the study's
    second = robot.trials(n=3, seed=7, time_limit_s=60.0)
    if [msgspec.json.encode(t) for t in first] != [msgspec.json.encode(t) for t in second]:
        raise RobotContractViolation("two draws of trials with the same seed differ")
    for t in first:
        if robot.decode_trial(msgspec.json.encode(t)) != t:
            raise RobotContractViolation(f"trial {t!r} does not survive its JSON round trip")


def rule_state(robot: LoadedRobot) -> None:
    r, trial = _session(robot)
    _valid_state(r, r.message(), "before any trial")
    if trial is None:
        return
    r.begin(trial)
    for k in range(10):
        r.step(RobotInput(phi=NO_INPUT), dt=_DT, t_ns=k * 10_000_000)
        msg = _valid_state(r, r.message("contract"), f"idle step {k}")
        if msg.moving:
            raise RobotContractViolation(f"idle step {k}: the robot moves without input")


def _follow_optimal(r: Any, trial: Any, *, stop_when_moving: bool = False) -> bool:
    """Drive by a*: a switch is one event (pressed, then ended); a motion is held while a* stays. True at the goal."""
    mapping, labels = r.mapping, r.mapping.interface.actions
    event, held = 0, ""
    t = 0
    for _ in range(int(trial.time_limit_s / _DT)):
        t += round(_DT * _NS)
        msg = r.message("contract")
        if r.at_goal():
            return True
        a = msg.optimal_action
        if not a:
            return False
        if stop_when_moving and msg.moving:
            r.stop(t_ns=t)
            r.step(RobotInput(phi=NO_INPUT, event_id=event, end=True), dt=_DT, t_ns=t)
            return False
        if a in mapping.task.mode_switches or a != held:
            if held:
                r.step(RobotInput(phi=NO_INPUT, event_id=event, end=True), dt=_DT, t_ns=t)
                held = ""
                continue
            event += 1
            r.step(RobotInput(phi=labels.index(mapping.phi(msg.mode, a)), event_id=event), dt=_DT, t_ns=t)
            if a in mapping.task.mode_switches:
                r.step(RobotInput(phi=NO_INPUT, event_id=event, end=True), dt=_DT, t_ns=t)
            else:
                held = a
            continue
        r.step(RobotInput(phi=labels.index(mapping.phi(msg.mode, a)), event_id=event), dt=_DT, t_ns=t)
    return r.at_goal()


def _simulated(robot: LoadedRobot, r: Any) -> bool:
    return robot.knows_task() and not r.wiring(zid=ZID).subscriptions


def rule_drive(robot: LoadedRobot) -> None:
    r, trial = _session(robot)
    if trial is None or not _simulated(robot, r):
        return
    r.begin(trial)
    if not _follow_optimal(r, trial):
        raise RobotContractViolation(f"following a* did not reach the goal of {trial!r} within its limit")
    if not r.outcome().success:
        raise RobotContractViolation(f"at the goal, the outcome is not a success: {r.outcome()}")
    r.begin(trial)
    msg = r.message("contract")
    probed = r.probe(msg)
    if probed is None or (probed.optimal_action, probed.action_costs) != (msg.optimal_action, msg.action_costs):
        raise RobotContractViolation("the optimal-action query of the start state disagrees with the state's own a* and costs")


def rule_stop(robot: LoadedRobot) -> None:
    r, trial = _session(robot)
    if trial is None or not _simulated(robot, r):
        return
    r.begin(trial)
    _follow_optimal(r, trial, stop_when_moving=True)
    r.step(RobotInput(phi=NO_INPUT), dt=_DT, t_ns=10**12)
    if r.message("contract").moving:
        raise RobotContractViolation("after stop() and a step without input, the robot still moves")


def rule_garbage(robot: LoadedRobot) -> None:
    r, trial = _session(robot)
    keys = r.wiring(zid=ZID).subscriptions
    if not keys:
        return
    if trial is not None:
        r.begin(trial)
    before = r.rejected
    n = 0
    for key in (*keys, "not/a/key/it/asked/for"):
        for payload in _GARBAGE:
            try:
                r.receive(key, payload, t_ns=n)
            except Exception as exc:
                raise RobotContractViolation(f"receive({key!r}, {len(payload)} bytes) raised {type(exc).__name__}: {exc}") from None
            n += 1
    r.step(RobotInput(phi=NO_INPUT), dt=_DT, t_ns=n)
    if r.rejected - before != n:
        raise RobotContractViolation(f"{n} garbage samples, {r.rejected - before} counted in rejected")
    if r.message("contract").moving:
        raise RobotContractViolation("garbage moved the robot")


ROBOT_RULES: list[tuple[str, str, Callable[[LoadedRobot], None]]] = [
    ("R1", "load", rule_load),
    ("R2", "config", rule_config),
    ("R3", "mapping", rule_mapping),
    ("R4", "trials", rule_trials),
    ("R5", "state", rule_state),
    ("R6", "drive", rule_drive),
    ("R7", "stop", rule_stop),
    ("R8", "garbage", rule_garbage),
]


def check_robot(robot: str | LoadedRobot) -> list[Any]:
    """Run every rule; a robot that does not even load fails R1 and skips the rest."""
    from teleassist.plugins.testing import RuleResult

    try:
        loaded = _loaded(robot)
    except PluginError as exc:
        return [RuleResult("R1", "load", False, str(exc))]
    results = []
    for rule, title, fn in ROBOT_RULES:
        try:
            fn(loaded)
            results.append(RuleResult(rule, title, True))
        except (RobotContractViolation, PluginError, ConfigError) as exc:
            results.append(RuleResult(rule, title, False, str(exc)))
        except Exception as exc:  # the robot's own code crashed: a failure of the rule, with its name
            results.append(RuleResult(rule, title, False, f"{type(exc).__name__}: {exc}"))
    return results


def assert_robot_conforms(robot: str | LoadedRobot) -> None:
    failed = [r for r in check_robot(robot) if not r.ok]
    if failed:
        raise RobotContractViolation("; ".join(f"{r.rule} {r.title}: {r.detail}" for r in failed))


class RobotContract:
    """Subclass in a robot package's tests with ``plugin = "<entry-point name>"``: one test per rule."""

    plugin: ClassVar[str]

    def _rule(self, rule: str) -> None:
        next(f for r, _, f in ROBOT_RULES if r == rule)(_loaded(self.plugin))


def _rule_test(rule: str, title: str) -> Callable[[RobotContract], None]:
    def test(self: RobotContract) -> None:
        self._rule(rule)

    test.__name__ = f"test_{rule.lower()}_{title}"
    test.__doc__ = f"{rule} {title}: see teleassist.plugins.testing."
    return test


for _rule, _title, _fn in ROBOT_RULES:
    setattr(RobotContract, f"test_{_rule.lower()}_{_title}", _rule_test(_rule, _title))
