"""Building the policy core from ``[services.policy]``."""

from __future__ import annotations

from teleassist.services.interfaces import Served, served
from teleassist.services.policy.config import PolicyConfig
from teleassist.services.policy.core import PolicyCore


def build_policy(cfg: PolicyConfig) -> tuple[Served, PolicyCore]:
    interface = served(cfg.interface, cfg.name)
    return interface, PolicyCore(cfg, mapping=interface.mapping)
