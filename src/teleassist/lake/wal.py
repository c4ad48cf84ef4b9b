"""The logger's write-ahead log: the raw bytes of every message, appended before anything else happens.

Why raw bytes and not Arrow IPC: the WAL has one job, to make a message
durable as soon as it arrives, so it must cost no more than a copy and a
``write(2)``. Decoding, sequence checks and columnar conversion happen later,
off the receive path, when a sealed segment becomes Parquet. Keeping the
payload exactly as it came off the bus also means a payload that does not
decode is kept byte for byte (the ``_rejected`` table), and nothing a
publisher sent depends on this logger's schema version to survive.

Layout: ``<lake>/_wal/<writer>/seg-<n>.wal``, ``n`` increasing. A segment is
a file header followed by blocks; one block is one ``write(2)`` of a batch
of records::

    file header  b"TELEASSIST-WAL\\x00\\x01"                    (16 bytes)
    block        magic b"TAWB" | n u32 | body_len u32 | crc32(body) u32
    body         n_keys u16 | n_keys × ( key_len u16 | key )          the block's distinct keys
                 n × ( recv_ns i64 | key_index u16 | payload_len u32 | payload )

All integers little-endian. The CRC makes a block that a crash or the disk
tore detectable; the reader skips it, resynchronises on the next magic, and
reports the skipped byte ranges so the caller can quarantine them.

Durability ("received"): a message is *received* when the ``write(2)`` of
its block has returned. From then on it survives the death of the logger
process (SIGKILL, OOM, segfault): the bytes are in the kernel. With
``fsync="always"`` every block is also ``fdatasync``-ed before the next
batch, so it survives a power cut too; ``"interval"`` (the default) bounds
what a power cut can take to the last ``fsync_interval_s``; ``"never"``
leaves it to the kernel's writeback (typically up to 30 s). Sealed segments
are always fsynced.
"""

from __future__ import annotations

import os
import re
import struct
import time
import zlib
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from teleassist.bus import RawRecord
from teleassist.lake import layout

FILE_HEADER = b"TELEASSIST-WAL\x00\x01"
BLOCK_MAGIC = b"TAWB"
_BLOCK = struct.Struct("<4sIII")
_REC = struct.Struct("<qHI")
_U16 = struct.Struct("<H")
_SEGMENT = re.compile(r"^seg-(\d{12})\.wal$")

FsyncPolicy = Literal["never", "interval", "always"]


def segment_name(n: int) -> str:
    return f"seg-{n:012d}.wal"


def segments(directory: Path) -> list[tuple[int, Path]]:
    """The segments in ``directory``, oldest first."""
    if not directory.is_dir():
        return []
    found = [(int(m.group(1)), p) for p in directory.iterdir() if (m := _SEGMENT.match(p.name))]
    return sorted(found)


def encode_block(records: Sequence[RawRecord], key_cache: dict[str, bytes] | None = None) -> bytes:
    """One block holding ``records``; ``key_cache`` saves re-encoding the same keys."""
    cache = {} if key_cache is None else key_cache
    index: dict[str, int] = {}
    parts: list[bytes] = []
    pack = _REC.pack
    for key, payload, recv_ns in records:
        i = index.get(key)
        if i is None:
            i = index[key] = len(index)
        parts.append(pack(recv_ns, i, len(payload)))
        parts.append(payload)
    table = [_U16.pack(len(index))]
    for key in index:
        kb = cache.get(key)
        if kb is None:
            kb = cache[key] = key.encode()
        table.append(_U16.pack(len(kb)) + kb)
    body = b"".join(table + parts)
    return _BLOCK.pack(BLOCK_MAGIC, len(records), len(body), zlib.crc32(body)) + body


@dataclass
class SegmentRead:
    """What :func:`read_segment` found besides the records."""

    damaged: list[tuple[int, int]] = field(default_factory=list)
    """``(offset, length)`` of byte ranges that are not valid blocks (torn tail, corruption)."""
    records: int = 0


def _decode_body(body: memoryview, n: int) -> list[RawRecord]:
    raw = bytes(body)  # one copy per block; slicing bytes then yields each payload directly
    (n_keys,) = _U16.unpack_from(raw, 0)
    off = _U16.size
    keys = []
    for _ in range(n_keys):
        (klen,) = _U16.unpack_from(raw, off)
        off += _U16.size
        keys.append(raw[off : off + klen].decode())
        off += klen
    out: list[RawRecord] = []
    unpack = _REC.unpack_from
    size = _REC.size
    for _ in range(n):
        recv_ns, ki, plen = unpack(raw, off)
        off += size
        out.append((keys[ki], raw[off : off + plen], recv_ns))
        off += plen
    if off != len(raw):
        raise ValueError("block body length does not match its records")
    return out


def read_segment(path: Path, report: SegmentRead | None = None) -> Iterator[list[RawRecord]]:
    """The records of a segment, block by block; damaged ranges are skipped and noted in ``report``."""
    data = memoryview(path.read_bytes())
    report = report if report is not None else SegmentRead()
    off = len(FILE_HEADER) if bytes(data[: len(FILE_HEADER)]) == FILE_HEADER else 0
    bad_from: int | None = None
    end = len(data)
    while off < end:
        block = _valid_block(data, off)
        if block is None:
            if bad_from is None:
                bad_from = off
            nxt = bytes(data[off + 1 :]).find(BLOCK_MAGIC)
            off = end if nxt < 0 else off + 1 + nxt
            continue
        if bad_from is not None:
            report.damaged.append((bad_from, off - bad_from))
            bad_from = None
        records, off = block
        report.records += len(records)
        yield records
    if bad_from is not None:
        report.damaged.append((bad_from, end - bad_from))


def _valid_block(data: memoryview, off: int) -> tuple[list[RawRecord], int] | None:
    if off + _BLOCK.size > len(data):
        return None
    magic, n, body_len, crc = _BLOCK.unpack_from(data, off)
    start = off + _BLOCK.size
    if magic != BLOCK_MAGIC or start + body_len > len(data):
        return None
    body = data[start : start + body_len]
    if zlib.crc32(body) != crc:
        return None
    try:
        return _decode_body(body, n), start + body_len
    except (ValueError, UnicodeDecodeError, IndexError, struct.error):
        return None


class WalWriter:
    """Appends blocks to the active segment; :meth:`seal` closes it and opens the next.

    Not thread-safe: the owner serialises ``append`` and ``seal``.
    """

    def __init__(self, directory: Path, first_segment: int, *, fsync: FsyncPolicy = "interval", fsync_interval_s: float = 1.0) -> None:
        self.directory = directory
        self.fsync = fsync
        self.fsync_interval_s = fsync_interval_s
        directory.mkdir(parents=True, exist_ok=True)
        self._keys: dict[str, bytes] = {}
        self._fd = -1
        self._open(first_segment)

    def _open(self, n: int) -> None:
        self.segment = n
        self.path = self.directory / segment_name(n)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC | os.O_APPEND, 0o644)
        self._write(FILE_HEADER)
        layout.fsync_path(self.directory)  # the segment's name survives a power cut along with its blocks
        self.bytes = len(FILE_HEADER)
        self.records = 0
        self.opened = time.monotonic()
        self._synced = time.monotonic()

    def _write(self, data: bytes) -> None:
        view = memoryview(data)
        while view:
            view = view[os.write(self._fd, view) :]

    def append(self, records: Sequence[RawRecord]) -> int:
        """Write one block; when this returns the records are *received* (see the module docstring). Returns its size."""
        block = encode_block(records, self._keys)
        self._write(block)
        self.bytes += len(block)
        self.records += len(records)
        if self.fsync == "always" or (self.fsync == "interval" and time.monotonic() - self._synced >= self.fsync_interval_s):
            os.fdatasync(self._fd)
            self._synced = time.monotonic()
        return len(block)

    @property
    def age_s(self) -> float:
        return time.monotonic() - self.opened

    def seal(self) -> tuple[int, Path, int]:
        """Fsync and close the active segment, open the next; returns the sealed ``(n, path, bytes)``."""
        os.fdatasync(self._fd)
        os.close(self._fd)
        sealed = (self.segment, self.path, self.bytes)
        self._open(self.segment + 1)
        return sealed

    def close(self) -> tuple[int, Path, int]:
        """Fsync and close the active segment without opening another."""
        os.fdatasync(self._fd)
        os.close(self._fd)
        self._fd = -1
        return self.segment, self.path, self.bytes
