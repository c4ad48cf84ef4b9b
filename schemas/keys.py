"""Every Zenoh key expression teleassist uses, in one place.

Layout: ``teleassist/<session>/<stream>[/<name>]``, where ``<name>`` is the
interface instance for the per-interface streams and the service for
heartbeats. Liveliness tokens live under ``teleassist/<session>/alive/``.
"""

from __future__ import annotations

import enum
import re

ROOT = "teleassist"

_SEGMENT = re.compile(r"^[A-Za-z0-9_.\-]{1,64}$")


class Stream(enum.StrEnum):
    """A topic family; its messages are listed in :data:`teleassist.schemas.STREAM_TYPES`."""

    RAW = "raw"
    MEASURED = "measured"
    INFERENCE = "inference"
    DECISION = "decision"
    COMMAND = "command"
    STATE = "state"
    TRIAL = "trial"
    CONTROL = "control"
    CALIBRATION = "calibration"
    SESSION = "session"
    QUESTIONNAIRE = "questionnaire"
    MODEL = "model"
    HEARTBEAT = "heartbeat"
    PROBE = "probe"
    SYNC = "sync"


ALIVE = "alive"
"""Second-level segment of liveliness tokens (not a data stream)."""
QUERY = "query"
"""Second-level segment of queryables (not a data stream)."""


def check_segment(value: str, what: str = "segment") -> str:
    """Return ``value`` if it is a safe single key-expression segment, else raise ValueError."""
    if not _SEGMENT.match(value):
        raise ValueError(f"invalid {what} {value!r}: use 1-64 characters from A-Z a-z 0-9 _ . -")
    return value


def key(session: str, stream: Stream | str, name: str | None = None) -> str:
    """The key expression of one publisher, e.g. ``teleassist/s1/measured/sip_and_puff``."""
    parts = [ROOT, check_segment(session, "session id"), Stream(stream).value]
    if name is not None:
        parts.append(check_segment(name, "name"))
    return "/".join(parts)


def pattern(session: str | None = None, stream: Stream | str | None = None) -> str:
    """A subscription pattern: one stream (any name) of one session, or everything with ``None``."""
    sess = "*" if session is None else check_segment(session, "session id")
    if stream is None:
        return f"{ROOT}/{sess}/**"
    return f"{ROOT}/{sess}/{Stream(stream).value}/**"


def alive_key(session: str, service: str, instance: str) -> str:
    """The liveliness token of one service instance."""
    return "/".join(
        [ROOT, check_segment(session, "session id"), ALIVE, check_segment(service, "service"), check_segment(instance, "instance")]
    )


def query_key(session: str, name: str) -> str:
    """The key of a queryable, e.g. ``teleassist/s1/query/optimal_action`` (the simulator answers it)."""
    return "/".join([ROOT, check_segment(session, "session id"), QUERY, check_segment(name, "query name")])


def alive_pattern(session: str | None = None) -> str:
    sess = "*" if session is None else check_segment(session, "session id")
    return f"{ROOT}/{sess}/{ALIVE}/**"


def parse(key_expr: str) -> tuple[str, Stream, str | None]:
    """Split a concrete key into (session, stream, name); ValueError when it is not a teleassist key."""
    parts = str(key_expr).split("/")
    if len(parts) not in (3, 4) or parts[0] != ROOT:
        raise ValueError(f"not a teleassist data key: {key_expr!r}")
    try:
        stream = Stream(parts[2])
    except ValueError:
        raise ValueError(f"unknown stream {parts[2]!r} in key {key_expr!r}") from None
    return parts[1], stream, parts[3] if len(parts) == 4 else None


def metric_label(key_expr: str) -> str:
    """The key expression with the session replaced by ``*``: a bounded Prometheus label."""
    parts = str(key_expr).split("/")
    if len(parts) >= 2 and parts[0] == ROOT:
        parts[1] = "*"
    return "/".join(parts[:4])
