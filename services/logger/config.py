"""``[services.logger]``: what to record, how hard to try to keep it, and how the lake's files are laid out."""

from __future__ import annotations

from typing import Literal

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
    """... or once it holds this many bytes. Also bounds the lander's memory (about 2x this)."""
    wal_fsync: Literal["never", "interval", "always"] = "interval"
    """fdatasync the WAL: never (survives a process crash only), every ``wal_fsync_interval_s``, or after every batch (survives power loss)."""
    wal_fsync_interval_s: float = 1.0
    """Period of ``wal_fsync = "interval"``, s."""
    batch_max: int = 4096
    """Most messages per WAL write."""
    channel_capacity: int = 16384
    """Samples the Zenoh channel of each subscription holds before it pushes back on publishers. Each keeps its
    network buffer alive until read (about 1 kB batched, 8 kB for an express publisher's), so this bounds memory."""
    max_backlog_bytes: int = 512 << 20
    """Sealed WAL bytes not landed yet beyond which ingest waits (backpressure), bytes."""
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

    def __post_init__(self) -> None:
        for name in self.streams:
            if name not in set(Stream):
                raise msgspec.ValidationError(f"unknown stream {name!r} in streams; one of {', '.join(s.value for s in Stream)}")
        if self.rotate_s <= 0 or self.rotate_bytes <= 0 or self.batch_max <= 0:
            raise msgspec.ValidationError("rotate_s, rotate_bytes and batch_max must be positive")
