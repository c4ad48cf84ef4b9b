"""One interface instance's raw samples of a logged session, in the order its adapter published them (the ``lake`` replay source).

The adapter publishes every raw sample on ``raw/<instance>`` with the
sample's own time as ``origin_ns`` (simulated time in a lock-step session, the
device's clock otherwise), so a recording read back here replays through a
fresh adapter at the recorded timing, and its discretiser measures exactly
what the live one did.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from teleassist.errors import ConfigError
from teleassist.lake import layout, reader
from teleassist.schemas import RawSample, Stream, keys


def recorded_instances(lake: Path, session: str) -> list[str]:
    """The interface instances whose raw samples ``session`` holds."""
    found = set()
    for key in reader.keys(lake, session, Stream.RAW, 0, 2**63 - 1):
        _, _, name = keys.parse(key)
        found.add(name)
    return sorted(n for n in found if n)


@dataclass(frozen=True)
class LakeRecording:
    """The raw samples of interface instance ``recorded`` in ``session``, re-addressed to ``instance``."""

    lake: Path
    session: str
    recorded: str
    instance: str

    @property
    def name(self) -> str:
        return f"lake {self.lake} session {self.session} raw/{self.recorded}"

    @classmethod
    def open(cls, lake: Path, session: str, recorded: str, *, instance: str) -> LakeRecording:
        """Check that the lake holds raw samples of ``recorded`` in ``session``; ConfigError says what it holds instead."""
        if not lake.is_dir():
            raise ConfigError(f"replay source 'lake': no lake folder {lake}")
        sessions = layout.sessions(lake)
        if session not in sessions:
            raise ConfigError(f"replay source 'lake': no session {session!r} in {lake}; sessions: {', '.join(sessions) or 'none'}")
        instances = recorded_instances(lake, session)
        if recorded not in instances:
            raise ConfigError(
                f"replay source 'lake': session {session!r} in {lake} has no raw samples of instance {recorded!r}; "
                f"it has raw samples of: {', '.join(instances) or 'none'}"
            )
        return cls(lake, session, recorded, instance)

    def samples(self) -> Iterator[RawSample]:
        """In publication order (per adapter boot, by sequence number), each sample re-addressed to the replaying instance."""
        key = keys.key(self.session, Stream.RAW, self.recorded)
        logged = [msg for _, k, msg in reader.read_stream(self.lake, self.session, Stream.RAW) if k == key]
        logged.sort(key=lambda m: (m.boot_ns, m.seq))
        for msg in logged:
            msg.interface = self.instance  # type: ignore[attr-defined]
            yield msg  # type: ignore[misc]
