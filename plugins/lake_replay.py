"""Replay source ``lake``: a logged session's raw samples of one interface instance, from this deployment's lake or another.

Registered under ``teleassist.replay_sources`` like any study's source, so
``[services.adapter] source = "replay"`` with ``replay = { source = "lake",
config = { session = "s1" } }`` and ``teleassist plugins play joystick
--source lake --set session=s1`` replay a lab's own participants, for any
interface: the samples go through the adapter's discretiser at the recorded
timing (``replay.speed = 1``) or as fast as possible (``0``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import msgspec

from teleassist.errors import ConfigError

Segment = Annotated[str, msgspec.Meta(pattern=r"^[A-Za-z0-9_.\-]{0,64}$")]


class LakeReplayConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Which logged raw stream to replay."""

    session: Segment = ""
    """The logged session (required)."""
    instance: Segment = ""
    """The interface instance whose raw samples to replay; "" = the replaying adapter's own instance name."""
    lake: str = ""
    """The lake folder; "" = the deployment's."""


class LakeReplay:
    name = "lake"
    config_type = LakeReplayConfig

    def open(self, *, config: LakeReplayConfig, instance: str, lake: Path) -> object:
        from teleassist.lake.recording import LakeRecording

        if not config.session:
            raise ConfigError("replay source 'lake': name the logged session (session = ...)")
        return LakeRecording.open(
            Path(config.lake) if config.lake else lake, config.session, config.instance or instance, instance=instance
        )


LAKE = LakeReplay()
