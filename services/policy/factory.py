"""Building the policy core from ``[services.policy]``."""

from __future__ import annotations

from teleassist.services.interfaces import Served, SessionRobot, served
from teleassist.services.policy.config import PolicyConfig
from teleassist.services.policy.core import PolicyCore


def build_policy(cfg: PolicyConfig, *, robot: SessionRobot | None = None) -> tuple[Served, PolicyCore]:
    """``robot``: the session's robot, whose task the assistance decides on (None: the point robot)."""
    interface = served(cfg.interface, cfg.name, robot=robot)
    return interface, PolicyCore(cfg, mapping=interface.mapping)
