"""The header every bus message starts with.

``origin_ns`` is the wall-clock time of the raw device sample that caused the
message. Every service copies it from its input to its outputs, so the
end-to-end latency of any logged message is ``t_ns - origin_ns``.
"""

from __future__ import annotations

import msgspec

from teleassist.schemas.types import Count, Name

SCHEMA_VERSION = 3
"""Bumped when a field is appended; a reader accepts every version <= its own."""


class Header(msgspec.Struct, kw_only=True, tag_field="type", gc=False):
    """Common header. Fields are filled by the bus runtime when a message is published.

    ``gc=False`` (inherited by every message): a message holds only data and
    never takes part in a reference cycle, so the cyclic collector need not
    track it. That makes each decode, header stamp and release cheaper on
    every hop, and keeps a busy service's messages from driving collections.
    It does not touch the wire format.
    """

    schema_version: Count = SCHEMA_VERSION
    """Schema version of the publisher."""
    session: Name = ""
    """Session id; also the second segment of the key expression."""
    source: Name = ""
    """The publishing service instance, e.g. ``policy`` or ``adapter.snp``."""
    boot_ns: Count = 0
    """Start time of the publishing process; (source, boot_ns) names one incarnation, so a restart is not a gap."""
    seq: Count = 0
    """Per-publisher sequence number (one counter per incarnation and key expression), from 0."""
    t_ns: Count = 0
    """Wall-clock time of publication, ns since the UNIX epoch."""
    origin_ns: Count = 0
    """Wall-clock time of the raw sample this message descends from (0 when none)."""
