"""The pipeline in one process: the four cores composed exactly as the live services compose them over the bus, minus Zenoh.

For every lock-step frame the simulator's state goes to the inference and
policy cores and to the synthetic user; the user's raw samples go through
the adapter core and to the inference (its interface form reads them); every
measured action goes to the inference and the policy, every inference result
to the policy, every decision back to the inference (online adaptation's
evidence; an adapted model is stored and announced as the live service does),
and the commands back into the simulator's frame. The messages are the same Structs the services
publish, with the sequence numbers a publisher would give them. Given the
seed, a live lock-step session produces the same trial outcomes: the e2e
tests compare the two.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from teleassist.errors import ConfigError
from teleassist.model.store import ModelStore, store_beside
from teleassist.runtime.config import DeploymentConfig, service_config
from teleassist.schemas import AssistanceControl, AssistanceDecision, Header, RobotCommand, RobotState, SessionEvent, TrialEvent
from teleassist.services.adapter.config import AdapterConfig
from teleassist.services.adapter.factory import build_adapter, build_synthetic_user
from teleassist.services.inference.config import InferenceConfig
from teleassist.services.inference.factory import build_inference
from teleassist.services.interfaces import session_robot
from teleassist.services.policy.config import PolicyConfig
from teleassist.services.policy.factory import build_policy
from teleassist.services.simulator.config import SimulatorConfig
from teleassist.services.simulator.factory import build_simulator

OUTCOME_FIELDS = ("trial_id", "kind", "condition", "block", "trial", "time_s", "final_distance", "success", "mode_switches", "steps")
"""The TrialEvent fields a live session and its in-process twin must agree on (everything but the header: times, sources, seqs)."""


def outcome_rows(events: list[TrialEvent]) -> list[tuple[object, ...]]:
    """The compared fields of every trial marker, in order."""
    return [tuple(getattr(e, f) for f in OUTCOME_FIELDS) for e in events]


@dataclass
class SessionRun:
    """What an in-process session produced."""

    trial_events: list[TrialEvent] = field(default_factory=list)
    frames: int = 0
    measured: int = 0
    commands: list[RobotCommand] = field(default_factory=list)
    decisions: list[AssistanceDecision] = field(default_factory=list)
    finished: bool = False


def instances_of(deployment: DeploymentConfig, kind: str) -> list[str]:
    return [name for name, table in deployment.services.items() if deployment.kind_of(name) == kind and table.get("enabled", True)]


def _one(deployment: DeploymentConfig, kind: str) -> str:
    found = instances_of(deployment, kind)
    if len(found) != 1:
        raise ConfigError(
            f"the in-process session needs exactly one enabled {kind} service; the configuration has {len(found)}: {', '.join(found) or 'none'}"
        )
    return found[0]


def run_in_process(deployment: DeploymentConfig, *, max_frames: int = 10_000_000, epoch_ns: int = 1_700_000_000_000_000_000) -> SessionRun:
    """Run the deployment's adapter (synthetic source), inference, policy and lock-step simulator until the schedule is done."""
    env: dict[str, str] = {}
    acfg = service_config(deployment, _one(deployment, "adapter"), AdapterConfig, environ=env)
    icfg = service_config(deployment, _one(deployment, "inference"), InferenceConfig, environ=env)
    pcfg = service_config(deployment, _one(deployment, "policy"), PolicyConfig, environ=env)
    scfg = service_config(deployment, _one(deployment, "simulator"), SimulatorConfig, environ=env)
    if acfg.source != "synthetic" or scfg.clock != "lockstep":
        raise ConfigError(
            "the in-process session replays a synthetic user against the lock-step simulator (adapter source = 'synthetic', simulator clock = 'lockstep')"
        )
    lake = Path(deployment.lake)
    robot = session_robot(deployment, acfg.name or acfg.interface)
    interface, adapter = build_adapter(acfg, robot=robot)
    user, _, announcement = build_synthetic_user(acfg, interface, lake)
    _, inference = build_inference(icfg, lake, robot=session_robot(deployment, icfg.name or icfg.interface))
    inference.on_announcement(announcement)
    _, policy = build_policy(pcfg, robot=session_robot(deployment, pcfg.name or pcfg.interface))
    store = ModelStore(store_beside(lake, icfg.store))
    sim = build_simulator(scfg, deployment, epoch_ns=epoch_ns)
    run = SessionRun()
    boot, seq = 1, 0

    def route(messages: list[Header]) -> None:
        for msg in messages:
            if isinstance(msg, AssistanceControl):
                policy.on_control(msg, now_ns=0)
            elif isinstance(msg, TrialEvent):
                run.trial_events.append(msg)
            elif isinstance(msg, SessionEvent) and msg.kind == "end":
                run.finished = True

    def answer(state: RobotState) -> list[RobotCommand]:
        """What the pipeline makes of one frame: the user's samples, their measured actions, inferences, decisions and commands."""
        nonlocal seq
        run.frames += 1
        inference.on_state(state)
        outs = policy.on_state(state, now_ns=0)
        samples = user.respond(state)
        for sample in samples:
            for r in inference.on_raw(sample):
                outs += policy.on_inference(r, now_ns=0)
        for m in adapter.feed(samples, until_ns=state.sim_ns, frame=state.frame):
            m.seq, seq = seq, seq + 1
            run.measured += 1
            results = inference.on_measured(m, m.seq)
            outs += policy.on_measured(m, seq=m.seq, boot_ns=boot, now_ns=0)
            for r in results:
                outs += policy.on_inference(r, now_ns=0)
        commands = [c for _, c in outs]
        run.commands += commands
        decisions = [d for d, _ in outs if d is not None]
        run.decisions += decisions
        for d in decisions:
            adapted = inference.on_decision(d)
            if adapted is not None:
                stored, _ = store.save(adapted)
                inference.on_announcement(stored.announcement())
        return commands

    route(sim.start())
    while not sim.done and run.frames < max_frames:
        route(sim.run_frame(answer(sim.begin_frame())))
    if sim.done:
        answer(sim.begin_frame())  # the final state: answered like any frame, never integrated
    return run
