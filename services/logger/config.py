"""``[services.logger]``: what to record, how hard to try to keep it, and how the lake's files are laid out."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from teleassist.runtime.config import ServiceConfig
from teleassist.schemas import Stream


class LoggerConfig(ServiceConfig, kw_only=True, forbid_unknown_fields=True):
    """``[services.logger]``: what to record and how hard to try to keep it."""

    all_sessions: bool = False
    """Record every session on the bus, not only the deployment's ``session``."""
    streams: list[str] = []
    """Streams to record (names as in ``teleassist schemas``); empty: all of them."""
    lake: str = ""
    """Lake folder; empty: the deployment's ``lake``."""
    rotate_s: float = 5.0
    """Seal the WAL segment (and so land a Parquet part per stream and session) after this many seconds, s."""
    rotate_bytes: int = 64 << 20
    """... or once it holds this many bytes. Also bounds the lander's memory: it holds a segment's rows until it writes their parts."""
    wal_fsync: Literal["never", "interval", "always"] = "interval"
    """fdatasync the WAL: never (survives a process crash only), every ``wal_fsync_interval_s``, or after every batch (survives power loss)."""
    wal_fsync_interval_s: float = 1.0
    """Period of ``wal_fsync = "interval"``, s."""
    batch_max: int = 4096
    """Most messages per WAL write."""
    write_interval_s: float = 0.02
    """The WAL writer takes what arrived at most this often: one wake per interval, not one per message, so the
    recorder leaves the cores to the control path (what arrives meanwhile waits in memory; a crash loses none
    of it that the publishers' history still holds), s."""
    max_buffer_bytes: int = 64 << 20
    """Received payload bytes held in memory while the WAL cannot take them (a slow or stalled disk); beyond this,
    messages are dropped and counted per stream (never a wait: the logger never slows a publisher), bytes."""
    link_wait_s: float = 5.0
    """At start, wait at most this long for the deployment's other services to be seen before recording (it
    records as soon as all are), so that the history query reaches every publisher (nothing is lost
    meanwhile: it is in their history; a service that is not running only delays the start), s."""
    land_timeout_s: float = 120.0
    """A landing (one WAL segment into Parquet) that has not answered after this long is abandoned and retried
    by a new landing process, s."""
    compression: Literal["zstd", "snappy", "lz4", "gzip", "none"] = "zstd"
    """Parquet compression."""
    compact: bool = True
    """Merge small parts while running."""
    compact_min_files: int = 16
    """Compact a partition once it holds this many small parts."""
    compact_small_bytes: int = 16 << 20
    """Parts below this size are small, bytes."""
    compact_target_bytes: int = 128 << 20
    """Size merged parts grow to, bytes."""
    nice: Annotated[int, msgspec.Meta(ge=-20, le=19)] = 10
    """Added to the process's niceness at start: recording and landing take the cores only when the control path
    leaves them (what arrives meanwhile waits in memory, bounded by ``max_buffer_bytes``)."""

    def __post_init__(self) -> None:
        for name in self.streams:
            if name not in set(Stream):
                raise msgspec.ValidationError(f"unknown stream {name!r} in streams; one of {', '.join(s.value for s in Stream)}")
        if min(self.rotate_s, self.rotate_bytes, self.batch_max, self.max_buffer_bytes, self.land_timeout_s) <= 0:
            raise msgspec.ValidationError("rotate_s, rotate_bytes, batch_max, max_buffer_bytes and land_timeout_s must be positive")
        if not 0 <= self.write_interval_s < self.rotate_s:
            raise msgspec.ValidationError("write_interval_s must be at least 0 and below rotate_s")
