"""The policy service: an assistance plugin with ε, switchable per trial; one decision and one command per measured action.

It listens to the measured actions and inference results of its interface
instance, the robot state (for the frame → trial map in lock-step) and the
control stream (``AssistanceControl`` from the simulator or a study
runner). Decisions go out on ``decision/<name>`` (for measured commands),
commands on ``command/<name>`` (for every measured action, no command
included). See :mod:`teleassist.services.policy.core` for the rules, including
how stale input is shed when the service falls behind
(``teleassist_policy_shed_total``, ``teleassist_policy_blocked_total{reason="stale"}``).
"""

from __future__ import annotations

import time

from prometheus_client import Counter

from teleassist.bus import Event, Received, Tick
from teleassist.runtime.service import CountMirror, Service
from teleassist.schemas import AssistanceControl, InferenceResult, MeasuredAction, RobotState, Stream
from teleassist.services.freshness import limit_for
from teleassist.services.interfaces import session_robot
from teleassist.services.policy.config import PolicyConfig
from teleassist.services.policy.core import Output
from teleassist.services.policy.factory import build_policy


class Policy(Service[PolicyConfig]):
    kind = "policy"
    Config = PolicyConfig
    tick_s = 0.005
    """Inference timeouts are noticed within 5 ms."""

    def setup(self) -> None:
        cfg = self.config = limit_for(self.config, self.context.deployment)
        interface, self.core = build_policy(cfg, robot=session_robot(self.context.deployment, cfg.name or cfg.interface))
        self.name = interface.instance
        registry = self.node.metrics.registry
        self.outcomes = Counter(
            "teleassist_policy_decisions_total",
            "Decisions on measured commands, by policy and outcome.",
            ["policy", "outcome"],
            registry=registry,
        )
        blocked = Counter(
            "teleassist_policy_blocked_total",
            "Measured commands that became no command for a reason outside the policy, by reason.",
            ["reason"],
            registry=registry,
        )
        self.blocked = CountMirror(blocked, self.core.blocked)
        self.switches = Counter("teleassist_policy_switches_total", "AssistanceControl messages taken into use.", registry=registry)
        self.shed = Counter(
            "teleassist_policy_shed_total",
            "Stale wall-clock measured actions dropped without a command (overload; the first of each run stopped the robot).",
            registry=registry,
        )
        self._shed = 0
        self.decisions = self.node.publisher(Stream.DECISION, self.name)
        self.commands = self.node.publisher(Stream.COMMAND, self.name)
        for stream in (Stream.MEASURED, Stream.INFERENCE):
            self.node.subscribe(stream, name=self.name)
        self.node.subscribe(Stream.STATE)
        self.node.subscribe(Stream.CONTROL)
        self.log.info("policy", extra={"fields": {"policy": cfg.policy, "epsilon": cfg.epsilon, "form": cfg.form}})

    def handle(self, event: Event) -> None:
        now = time.time_ns()
        if isinstance(event, Tick):
            out = self.core.drain(now)
        elif isinstance(event, Received):
            msg = event.msg
            if isinstance(msg, MeasuredAction):
                out = self.core.on_measured(msg, seq=msg.seq, boot_ns=msg.boot_ns, now_ns=now)
            elif isinstance(msg, InferenceResult):
                out = self.core.on_inference(msg, now_ns=now)
            elif isinstance(msg, RobotState):
                out = self.core.on_state(msg, now_ns=now)
            elif isinstance(msg, AssistanceControl):
                if (msg.policy, msg.epsilon, msg.trial_id) != (
                    self.core.control.policy,
                    self.core.control.epsilon,
                    self.core.control.trial_id,
                ):
                    self.switches.inc()
                    self.log.info("assistance set", extra={"fields": {"policy": msg.policy, "epsilon": msg.epsilon, "trial": msg.trial_id}})
                out = self.core.on_control(msg, now_ns=now)
            else:
                return  # another control message (e.g. a trial control for the simulator)
        else:
            return
        self._publish(out)

    def _publish(self, out: list[Output]) -> None:
        for o in out:
            self.commands.publish(o.command)  # the command first: it is on the way to the robot (its decision is built after)
            decision = o.decision
            if decision is not None:
                self.decisions.publish(decision)
                self.outcomes.labels(decision.policy, decision.outcome).inc()
        self.blocked.sync()
        if self.core.shed != self._shed:
            self.shed.inc(self.core.shed - self._shed)
            self._shed = self.core.shed
