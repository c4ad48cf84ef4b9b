"""The one freshness rule: a held motion stops once its raw sample is older than the deployment's limit, on every path.

The rule is :func:`teleassist.services.freshness.too_old`, judged from the
raw sample's ``origin_ns`` by the inference, the policy and the simulator,
with one limit per deployment (:func:`~teleassist.services.freshness.limit_for`):
the default for a device, the terminal's keyboard and a replay, the
browser's own for the study page's keys. The bus judges no age.
"""

from __future__ import annotations

import msgspec
import pytest

from teleassist.runtime.config import DeploymentConfig
from teleassist.schemas import MeasuredAction, RobotCommand
from teleassist.services.freshness import BROWSER_MAX_INPUT_AGE_S, MAX_INPUT_AGE_S, limit_for, max_age_ns, too_old
from teleassist.services.inference.config import InferenceConfig
from teleassist.services.inference.core import InferenceCore
from teleassist.services.interfaces import served
from teleassist.services.policy.config import PolicyConfig
from teleassist.services.policy.core import PolicyCore
from teleassist.services.simulator.config import SimulatorConfig

MS = 1_000_000
T0 = 1_700_000_000_000_000_000
PATHS = {"device": MAX_INPUT_AGE_S, "keyboard": MAX_INPUT_AGE_S, "replay": MAX_INPUT_AGE_S, "bus": BROWSER_MAX_INPUT_AGE_S}
"""Adapter source -> the limit its deployment gets (``bus``: the study page's keys, the browser path)."""


def deployment(source: str) -> DeploymentConfig:
    return msgspec.convert({"services": {"adapter": {"source": source}, "policy": {}, "inference": {}, "simulator": {}}}, DeploymentConfig)


def held(k: int) -> MeasuredAction:
    """The k-th measured action of a held puff, its raw sample read at T0 + 10 ms * k."""
    return MeasuredAction(
        interface="sip_and_puff", action="Soft Puff", label="Soft Puff", event_id=1, magnitude=0.2, origin_ns=T0 + 10 * MS * k, seq=k
    )


@pytest.mark.parametrize("source", sorted(PATHS))
def test_a_held_motion_stops_at_the_limit_from_its_raw_samples_age(source: str) -> None:
    d = deployment(source)
    limit_s = PATHS[source]
    policy_cfg, inference_cfg, simulator_cfg = (
        limit_for(c, d) for c in (PolicyConfig(policy="none"), InferenceConfig(), SimulatorConfig())
    )
    assert policy_cfg.max_input_age_s == inference_cfg.max_input_age_s == simulator_cfg.max_input_age_s == limit_s
    policy = PolicyCore(policy_cfg, mapping=served("sip_and_puff").mapping)
    limit_ns = max_age_ns(limit_s)
    # the held puff moves the robot while each sample reaches the policy younger than the limit ...
    for k in range(5):
        now = held(k).origin_ns + limit_ns - MS
        [(_, command)] = policy.on_measured(held(k), seq=k, boot_ns=1, now_ns=now)
        assert command.action == "Soft Puff", (source, k)
        assert not too_old(command.origin_ns, command.frame, now, max_age_ns(simulator_cfg.max_input_age_s))
    # ... and stops as soon as one is older: no command, whatever its publication time (the bus judges none)
    late = held(5)
    now = late.origin_ns + limit_ns + MS
    [(decision, command)] = policy.on_measured(late, seq=5, boot_ns=1, now_ns=now)
    assert command.action == "" and decision is not None and "limit" in decision.reason
    # the simulator applies the same rule to a command that comes late, the inference to a measured action
    stale_command = RobotCommand(interface="sip_and_puff", action="Soft Puff", origin_ns=late.origin_ns, t_ns=now)
    assert too_old(stale_command.origin_ns, stale_command.frame, now, max_age_ns(simulator_cfg.max_input_age_s))
    inference = InferenceCore(inference_cfg)
    assert inference.on_measured(late, 5, now_ns=now) == [] and inference.dropped == {"stale": 1}


def test_a_deployment_sets_its_own_limit_for_every_stage() -> None:
    d = deployment("bus")
    own = limit_for(PolicyConfig(max_input_age_s=0.4), d)
    assert own.max_input_age_s == 0.4  # set away from the default: kept, also with browser input
    assert limit_for(SimulatorConfig(), deployment("device")).max_input_age_s == MAX_INPUT_AGE_S
