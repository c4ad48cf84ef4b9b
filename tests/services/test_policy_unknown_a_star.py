"""A robot that cannot say where it is on the task (a real robot without a state input): assistance that needs a* gives no command."""

from __future__ import annotations

import pytest

from teleassist.model.vocabulary import SNP_POINT_ROBOT
from teleassist.schemas import InferenceResult, MeasuredAction, RobotState
from teleassist.services.policy.config import PolicyConfig
from teleassist.services.policy.core import PolicyCore


def state(known: bool) -> RobotState:
    return RobotState(x=0.0, y=0.0, theta=0.0, mode="x", optimal_known=known)


def full_result(m: MeasuredAction) -> InferenceResult:
    """What the full form infers with no action costs (a uniform prior): a confident correction it must not act on."""
    labels = list(SNP_POINT_ROBOT.interface.actions)
    posterior = [0.0] * len(labels)
    posterior[labels.index("Soft Sip")] = 1.0
    return InferenceResult(
        interface=m.interface,
        event_id=m.event_id,
        measured=m.action,
        inferred="Soft Sip",
        labels=labels,
        posterior=posterior,
        entropy=0.0,
        mode="x",
        optimal_action="",
        form="full",
        measured_seq=1,
        origin_ns=m.origin_ns,
    )


@pytest.mark.parametrize("policy", ["filter", "corrective"])
def test_without_a_star_the_policies_that_need_it_give_no_command_and_say_why(policy: str) -> None:
    core = PolicyCore(PolicyConfig(policy=policy, form="full"), mapping=SNP_POINT_ROBOT)
    core.on_state(state(False), now_ns=0)
    m = MeasuredAction(interface="sip_and_puff", action="Soft Puff", event_id=1, origin_ns=5)
    [(decision, command)] = core.on_measured(m, seq=1, boot_ns=1, now_ns=0)  # no inference waited for: it could not be used
    assert command.action == "" and decision.output == "" and "a* is unknown" in decision.reason
    assert core.on_inference(full_result(m), now_ns=0) == []
    assert core.blocked == {"no_optimal_action": 1}


def test_none_still_passes_and_a_known_a_star_is_decided_as_ever() -> None:
    none = PolicyCore(PolicyConfig(policy="none"), mapping=SNP_POINT_ROBOT)
    none.on_state(state(False), now_ns=0)
    m = MeasuredAction(interface="sip_and_puff", action="Soft Puff", event_id=1, origin_ns=5)
    [(_, command)] = none.on_measured(m, seq=1, boot_ns=1, now_ns=0)
    assert command.action == "Soft Puff"
    corrective = PolicyCore(PolicyConfig(policy="corrective", form="full"), mapping=SNP_POINT_ROBOT)
    corrective.on_state(state(True), now_ns=0)
    corrective.on_measured(m, seq=1, boot_ns=1, now_ns=0)
    [(decision, command)] = corrective.on_inference(full_result(m), now_ns=0)
    assert (decision.outcome, command.action) == ("corrected", "Soft Sip")
