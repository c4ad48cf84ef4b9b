"""The logger's landing in a process of its own: Parquet never competes with ingest for one interpreter.

Landing (decode, sequence checks, Arrow, Parquet, compaction) costs several
times what receiving does per message. In the logger's process it shared
the GIL with the ingest threads, so under a steady stream the two together
got about one core and landing, the slower, set the sustained rate. Here it
gets an interpreter of its own (``benchmarks/lake.py``, sustained run; the
figures are in ``benchmarks/notes.md``).

Nothing about durability changes: :class:`~teleassist.lake.ingest.SegmentLander`
is the same exactly-once, redo-safe code, and it only reads sealed
segments. The logger keeps the WAL, the backlog and the metrics; it sends
one :class:`LandRequest` per sealed segment over the child's stdin and
reads one :class:`LandReply` from its stdout (msgspec JSON lines, so the
protocol is the Structs below and nothing is unpickled).

If the child dies, the request fails with :class:`LakeError`, the next one
starts a new child, which reloads the landing state from disk and redoes
the segment, as a restarted logger would. The child never outlives the
thread that started it (``PR_SET_PDEATHSIG`` on Linux; elsewhere it ends at
EOF on stdin), so a SIGKILLed logger leaves no lander writing behind its
successor's back.

    python -m teleassist.lake.lander --lake DIR --writer NAME   (started by the logger)
"""

from __future__ import annotations

import argparse
import contextlib
import os
import select
import signal
import subprocess
import sys
import traceback
from pathlib import Path
from typing import IO, TYPE_CHECKING

import msgspec

from teleassist.errors import LakeError

if TYPE_CHECKING:
    from teleassist.lake.compact import CompactPolicy

REAP_WAIT_S = 5.0
"""How long a killed landing process is waited for before it is left to be reaped later."""


class LandRequest(msgspec.Struct, frozen=True):
    """Land sealed segment ``segment`` at ``path`` (``recovering``: it was found at start-up)."""

    segment: int
    path: str
    recovering: bool = False


class LandReply(msgspec.Struct, frozen=True):
    """What one segment turned into, or why it did not land (``error``: it stays in the WAL, retry)."""

    segment: int
    error: str = ""
    rows: dict[str, int] = {}
    rejected: dict[str, int] = {}
    damaged_bytes: int = 0
    duplicates: int = 0
    """Messages already landed (recovered history that overlapped the WAL), not landed again."""
    compactions: int = 0
    compaction_errors: list[str] = []
    """A failed compaction leaves the parts as they were; the text says which partition and why."""
    done_through: int = -1
    """The last segment landed so far, from the child's landing state."""


class LanderProcess:
    """The parent's end: one child process, started on first use and again after it died."""

    def __init__(self, lake: Path, writer: str, *, compression: str = "zstd", compact: CompactPolicy | None = None) -> None:
        self.lake = Path(lake)
        self.writer = writer
        self.compression = compression
        self.compact = compact
        self._proc: subprocess.Popen[bytes] | None = None
        self._decoder = msgspec.json.Decoder(LandReply)
        self.deaths = 0
        """Children that died (found dead, or died during a request); the logger reports each."""
        self.exit_code: int | None = None
        """How the last dead child ended (negative: killed by that signal)."""
        self._hung: list[subprocess.Popen[bytes]] = []

    def start(self) -> None:
        """Start the child now (imports take about a second) rather than at the first segment; replace a dead one."""
        if self._proc is not None:
            if self._proc.poll() is None:
                return
            self._reap()
        argv = [sys.executable, "-m", "teleassist.lake.lander", "--lake", str(self.lake), "--writer", self.writer]
        argv += ["--compression", self.compression, "--parent", str(os.getpid())]
        if self.compact is not None:
            p = self.compact
            argv += ["--compact", f"{p.min_files},{p.small_bytes},{p.target_bytes}"]
        try:
            self._proc = subprocess.Popen(argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE)
        except OSError as exc:  # no memory or processes left: the segments wait in the WAL, and landing retries
            raise LakeError(f"cannot start the landing process of writer {self.writer}: {exc}") from None

    def land(self, n: int, path: Path, *, recovering: bool = False, timeout_s: float | None = None) -> LandReply:
        """Land one segment in the child; :class:`LakeError` if it cannot start, died on the way or answered
        garbage, :class:`TimeoutError` if it has not answered within ``timeout_s`` (a hung disk): the child is
        killed and a new one takes the next request."""
        self.start()
        proc = self._proc
        assert proc is not None and proc.stdin is not None and proc.stdout is not None
        try:
            proc.stdin.write(msgspec.json.encode(LandRequest(n, str(path), recovering)) + b"\n")
            proc.stdin.flush()
            if timeout_s is not None and not select.select([proc.stdout], [], [], timeout_s)[0]:
                self._reap()
                raise TimeoutError(f"the landing process of writer {self.writer} did not land segment {n} within {timeout_s:g} s")
            line = proc.stdout.readline()
        except OSError:
            line = b""
        if not line:
            self._reap()
            raise LakeError(f"the landing process of writer {self.writer} died (exit code {self.exit_code}); segment {n} stays in the WAL")
        try:
            return self._decoder.decode(line)
        except msgspec.DecodeError as exc:
            self._reap()
            raise LakeError(
                f"the landing process of writer {self.writer} answered {line[:80]!r}: {exc}; segment {n} stays in the WAL"
            ) from None

    def _reap(self) -> None:
        """Collect a dead (or dying) child and count it."""
        self.exit_code = self._collect()
        self.deaths += 1

    def close(self, timeout_s: float = 30.0) -> None:
        """EOF on the child's stdin ends it after the segment in hand; killed after ``timeout_s``."""
        proc = self._proc
        if proc is None:
            return
        try:
            proc.stdin.close()  # type: ignore[union-attr]
            proc.wait(timeout_s)
        except (OSError, subprocess.TimeoutExpired):
            pass
        self._collect()

    def _collect(self) -> int | None:
        """Kill the child if it still runs, wait for it, close its pipes; its exit code.

        A child blocked on a stalled disk dies only once the disk answers: it is not waited for (after
        ``REAP_WAIT_S``) but kept, and reaped on a later call.
        """
        proc, self._proc = self._proc, None
        self._hung = [p for p in self._hung if p.poll() is None]
        if proc is None:
            return None
        proc.kill()
        for pipe in (proc.stdin, proc.stdout):
            with contextlib.suppress(OSError):
                pipe.close()  # type: ignore[union-attr]
        try:
            return proc.wait(REAP_WAIT_S)
        except subprocess.TimeoutExpired:
            self._hung.append(proc)
            return None


# --- the child ----------------------------------------------------------------------------------
def _die_with_parent(parent: int) -> None:
    """SIGKILL this process when the thread that started it ends (Linux); exit now if it already has."""
    if sys.platform.startswith("linux"):
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    if os.getppid() != parent:
        raise SystemExit(0)


def serve(lake: Path, writer: str, compression: str, policy: CompactPolicy | None, requests: IO[bytes], replies: IO[bytes]) -> None:
    """Land every request read from ``requests`` until EOF, one reply line each."""
    import pyarrow as pa

    from teleassist.lake.compact import compact_partition
    from teleassist.lake.ingest import SegmentLander

    lander = SegmentLander(lake, writer, compression=compression)
    pool = pa.default_memory_pool()
    decode = msgspec.json.Decoder(LandRequest).decode
    for line in requests:
        req = decode(line)
        try:
            landed = lander.land(req.segment, Path(req.path), recovering=req.recovering)
        except Exception as exc:
            lander.load_state()  # redo from the state before this segment
            reply = LandReply(req.segment, error=f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}", done_through=lander.done_through)
        else:
            compactions, errors = 0, []
            for part_dir in sorted(landed.partitions) if policy is not None else []:
                try:
                    compactions += compact_partition(lake, part_dir, policy) is not None
                except Exception as exc:
                    errors.append(f"{part_dir}: {type(exc).__name__}: {exc}")
            reply = LandReply(
                req.segment,
                rows=dict(landed.rows),
                rejected=dict(landed.rejected),
                damaged_bytes=landed.damaged_bytes,
                duplicates=landed.duplicates,
                compactions=compactions,
                compaction_errors=errors,
                done_through=lander.done_through,
            )
        replies.write(msgspec.json.encode(reply) + b"\n")
        replies.flush()
        pool.release_unused()  # Arrow's allocator keeps what a compaction freed: resident memory rose with each larger merge


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m teleassist.lake.lander", description="The logger's landing process (started by the logger)."
    )
    ap.add_argument("--lake", type=Path, required=True)
    ap.add_argument("--writer", required=True)
    ap.add_argument("--compression", default="zstd")
    ap.add_argument("--parent", type=int, required=True, help="pid of the logger: exit if it is gone")
    ap.add_argument("--compact", help="MIN_FILES,SMALL_BYTES,TARGET_BYTES; absent: no compaction")
    args = ap.parse_args(argv)
    _die_with_parent(args.parent)  # before the landing code's imports (PyArrow, DuckDB: seconds on a busy host)
    from teleassist.lake.compact import CompactPolicy

    for sig in (signal.SIGINT, signal.SIGTERM):  # Ctrl-C reaches the whole group: the logger decides when landing ends
        signal.signal(sig, signal.SIG_IGN)
    replies = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)  # a stray print must not corrupt the reply stream
    policy = None
    if args.compact:
        min_files, small, target = (int(v) for v in args.compact.split(","))
        policy = CompactPolicy(min_files, small, target, args.compression)
    serve(args.lake, args.writer, args.compression, policy, sys.stdin.buffer, replies)
    return 0


if __name__ == "__main__":
    sys.exit(main())
