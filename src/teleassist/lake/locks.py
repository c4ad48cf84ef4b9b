"""Advisory locks that let a live logger, ``teleassist lake compact`` and ``lake doctor`` share a lake.

* A *partition lock* (``<dataset>/.session=<id>.lock``, beside the partition
  folder so that it survives the folder being swapped) is held by a writer
  while it commits one part and by compaction for its whole swap. Readers
  never lock: what they see is kept consistent by renames.
* A *writer lock* (``_wal/<writer>/lock``) makes a second logger with the same
  writer name fail at start instead of interleaving two WALs.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from teleassist.errors import LakeError


@contextmanager
def partition_lock(partition: Path) -> Iterator[None]:
    """Hold the exclusive lock of one partition folder (blocking)."""
    partition.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(partition.parent / f".{partition.name}.lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the flock


class WriterLock:
    """The exclusive, non-blocking lock of one writer's WAL folder, held for the writer's lifetime."""

    def __init__(self, directory: Path) -> None:
        directory.mkdir(parents=True, exist_ok=True)
        self.path = directory / "lock"
        self._fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(self._fd)
            raise LakeError(f"{directory} is in use by another logger (or doctor); give this logger another instance name") from None

    def release(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd = -1


def writer_is_live(directory: Path) -> bool:
    """True when a process holds the writer lock of ``directory`` right now."""
    try:
        lock = WriterLock(directory)
    except LakeError:
        return True
    lock.release()
    return False
