"""The logger: every message of a session (or of all sessions) lands in the lake, and nothing it received is lost.

Three threads and a child process, so that the receive path never waits for Parquet:

* **ingest** (one per subscription) drains its Zenoh channel in batches and
  appends each batch to the write-ahead log as one ``write(2)``
  (:mod:`teleassist.lake.wal`). When that returns, the batch is *received*:
  SIGKILL of this process from then on loses none of it.
* **lander** hands each sealed WAL segment to the landing process
  (:mod:`teleassist.lake.lander`, ``python -m teleassist.lake.lander`` in
  ``ps``), which turns it into Parquet parts, exactly once
  (:mod:`teleassist.lake.ingest`), then compacts partitions that have
  collected many small parts (:mod:`teleassist.lake.compact`). It is a
  process because here it shared the GIL with ingest, and landing costs
  several times what receiving does per message.
* the service loop (main thread) rotates the active segment by age and
  publishes heartbeats.

The logger is a process of its own with its own Zenoh session, so disk I/O
here never blocks another service's thread. Memory stays bounded: the
channel holds ``channel_capacity`` samples, the active batch ``batch_max``,
and what is not landed yet waits on disk. If the disk falls behind by more
than ``max_backlog_bytes`` the ingest threads wait, the channel fills, and
Zenoh's blocking congestion control slows the publishers: backpressure,
never silent loss. A restart lands what the WAL holds before anything else.
"""

from __future__ import annotations

import queue
import threading
import time
from pathlib import Path

from prometheus_client import Counter, Gauge, Histogram

from teleassist.bus import Event, RawSubscription, Tick
from teleassist.errors import LakeError
from teleassist.lake.compact import CompactPolicy, clean_staging
from teleassist.lake.ingest import landed_through, pending_segments, wal_dir
from teleassist.lake.lander import LanderProcess
from teleassist.lake.locks import WriterLock
from teleassist.lake.wal import WalWriter
from teleassist.runtime.service import Service
from teleassist.schemas import keys
from teleassist.services.logger.config import LoggerConfig

STOP_RETRIES = 3
"""Attempts to land a segment once stopping, before leaving it (and the rest) in the WAL for the next start."""


class _Metrics:
    def __init__(self, registry: object) -> None:
        r = {"registry": registry}
        self.received = Counter(
            "teleassist_logger_messages_received_total", "Messages appended to the WAL (durable against a crash of the logger).", **r
        )
        self.wal_bytes = Counter("teleassist_logger_wal_bytes_total", "Bytes appended to the WAL.", **r)
        self.rows = Counter("teleassist_logger_rows_landed_total", "Rows landed in Parquet, by dataset.", ["dataset"], **r)
        self.rejected = Counter("teleassist_logger_rejected_total", "Payloads kept in _rejected, by reason.", ["reason"], **r)
        self.damaged = Counter("teleassist_logger_wal_damaged_bytes_total", "WAL bytes that were not valid blocks (quarantined).", **r)
        self.segments = Counter("teleassist_logger_segments_landed_total", "WAL segments landed.", **r)
        self.compactions = Counter("teleassist_logger_compactions_total", "Partitions compacted.", **r)
        self.backlog = Gauge("teleassist_logger_backlog_bytes", "Sealed WAL bytes not landed yet.", **r)
        self.waits = Counter("teleassist_logger_backpressure_waits_total", "Times ingest waited for the lander (backlog full).", **r)
        self.land_seconds = Histogram(
            "teleassist_logger_land_seconds", "Time to land one WAL segment.", buckets=(0.01, 0.05, 0.1, 0.25, 0.5, 1, 2.5, 5, 10, 30), **r
        )


class Logger(Service[LoggerConfig]):
    """Records the bus into the lake (see the module docstring)."""

    kind = "logger"
    Config = LoggerConfig
    tick_s = 0.1

    def setup(self) -> None:
        cfg = self.config
        self.lake = Path(cfg.lake or self.context.lake)
        writer = self.context.instance
        self._lock = WriterLock(wal_dir(self.lake, writer))
        self.metrics = _Metrics(self.node.metrics.registry)
        policy = (
            CompactPolicy(cfg.compact_min_files, cfg.compact_small_bytes, cfg.compact_target_bytes, cfg.compression)
            if cfg.compact
            else None
        )
        self.lander = LanderProcess(self.lake, writer, compression=cfg.compression, compact=policy)
        clean_staging(self.lake)  # a compaction this logger was running when it died
        leftovers = pending_segments(self.lake, writer)
        self._done_through = landed_through(self.lake, writer)
        first = max([self._done_through, *(n for n, _ in leftovers)]) + 1
        self.wal = WalWriter(wal_dir(self.lake, writer), first, fsync=cfg.wal_fsync, fsync_interval_s=cfg.wal_fsync_interval_s)
        self._wal_lock = threading.Lock()
        self._failure = ""
        self._backlog = threading.Condition()
        self._backlog_bytes = 0
        self._sealed: queue.SimpleQueue[tuple[int, Path, int, bool] | None] = queue.SimpleQueue()
        for n, path in leftovers:
            self._enqueue(n, path, path.stat().st_size, recovering=True)
        if leftovers:
            self.log.info("recovering the WAL", extra={"fields": {"segments": len(leftovers)}})
        session = None if cfg.all_sessions else self.context.session
        patterns = [keys.pattern(session, s) for s in cfg.streams] or [keys.pattern(session)]
        self.subs = [self.node.subscribe_raw(p, capacity=cfg.channel_capacity) for p in patterns]
        self._lander_thread = threading.Thread(target=self._land_loop, name="logger-lander", daemon=True)
        self._lander_thread.start()
        self._ingest = [
            threading.Thread(target=self._ingest_loop, args=(s,), name=f"logger-ingest:{s.key_expr}", daemon=True) for s in self.subs
        ]
        for t in self._ingest:
            t.start()
        self.log.info("recording", extra={"fields": {"lake": str(self.lake), "keys": ",".join(patterns), "segment": first}})

    # --- ingest ----------------------------------------------------------
    def _ingest_loop(self, sub: RawSubscription) -> None:
        cfg = self.config
        m = self.metrics
        while batch := sub.recv_batch(cfg.batch_max):
            with self._wal_lock:
                try:
                    size = self.wal.append(batch)
                    if self.wal.bytes >= cfg.rotate_bytes:
                        self._seal()
                except OSError as exc:  # full or failing disk: nothing more can be received durably
                    self._failure = f"cannot write the WAL in {self.wal.directory}: {exc}"
                    self.log.error("stopping", extra={"fields": {"reason": self._failure}})
                    self.node.request_stop()
                    return
                m.received.inc(len(batch))
                m.wal_bytes.inc(size)
            self._wait_for_backlog()

    def _wait_for_backlog(self) -> None:
        limit = self.config.max_backlog_bytes
        with self._backlog:
            if self._backlog_bytes > limit:
                self.metrics.waits.inc()
            while self._backlog_bytes > limit and not self.node.stopping:
                self._backlog.wait(0.5)

    def _seal(self) -> None:
        """Seal the active segment (caller holds the WAL lock)."""
        if self.wal.records:
            n, path, size = self.wal.seal()
            self._enqueue(n, path, size, recovering=False)

    def _enqueue(self, n: int, path: Path, size: int, *, recovering: bool) -> None:
        with self._backlog:
            self._backlog_bytes += size
        self.metrics.backlog.set(self._backlog_bytes)
        self._sealed.put((n, path, size, recovering))

    def handle(self, event: Event) -> None:
        if isinstance(event, Tick):
            with self._wal_lock:
                if self.wal.records and self.wal.age_s >= self.config.rotate_s:
                    self._seal()

    # --- landing ---------------------------------------------------------
    def _land_loop(self) -> None:
        """Runs on its own thread, which owns the landing process (it must not outlive this thread)."""
        try:
            try:
                self.lander.start()
            except LakeError as exc:  # land() tries again for every segment
                self.record_error()
                self.log.error("the landing process did not start; will retry", extra={"fields": {"reason": str(exc)}})
            self._land_all()
        finally:
            self.lander.close()

    def _land_all(self) -> None:
        while (item := self._sealed.get()) is not None:
            n, path, size, recovering = item
            failures_while_stopping = 0
            while not self._land_one(n, path, recovering):
                failures_while_stopping += self.node.stopping
                if failures_while_stopping >= STOP_RETRIES:
                    self.log.error("stopping with segments not landed; the next start lands them", extra={"fields": {"from_segment": n}})
                    return  # what is left stays in the WAL
                time.sleep(1.0)
            with self._backlog:
                self._backlog_bytes -= size
                self._backlog.notify_all()
            self.metrics.backlog.set(self._backlog_bytes)

    def _land_one(self, n: int, path: Path, recovering: bool) -> bool:
        m = self.metrics
        t0 = time.perf_counter()
        deaths = self.lander.deaths
        try:
            landed = self.lander.land(n, path, recovering=recovering)
            failure = landed.error
        except LakeError as exc:  # the child could not start, died or answered garbage
            failure = str(exc)
        else:
            if self.lander.deaths > deaths:  # it had died between segments: nothing lost, but it should not happen
                self.record_error()
                self.log.warning(
                    "the landing process had died; a new one took over", extra={"fields": {"exit_code": self.lander.exit_code}}
                )
        if failure:
            self.record_error()
            self.log.error("landing a WAL segment failed; will retry", extra={"fields": {"segment": n, "reason": failure}})
            return False
        self._done_through = landed.done_through
        m.land_seconds.observe(time.perf_counter() - t0)
        m.segments.inc()
        for dataset, rows in landed.rows.items():
            m.rows.labels(dataset).inc(rows)
        for reason, count in landed.rejected.items():
            m.rejected.labels(reason).inc(count)
        if landed.damaged_bytes:
            m.damaged.inc(landed.damaged_bytes)
            self.log.warning("damaged WAL bytes quarantined", extra={"fields": {"segment": n, "bytes": landed.damaged_bytes}})
        m.compactions.inc(landed.compactions)
        for error in landed.compaction_errors:  # a failed compaction leaves the parts as they were
            self.record_error()
            self.log.error("compaction failed", extra={"fields": {"reason": error}})
        return True

    # --- shutdown --------------------------------------------------------
    def teardown(self) -> None:
        """Stop listening, write what the channels still hold, land everything, release the WAL."""
        for sub in self.subs:
            sub.close()
        for t in self._ingest:
            t.join()
        with self._wal_lock:
            if not self._failure:
                self._seal()
                _, path, _ = self.wal.close()
                if not self.wal.records:
                    path.unlink()
        self._sealed.put(None)
        self._lander_thread.join()
        self._lock.release()
        if self._failure:  # a non-zero exit, so a supervisor restarts the logger (with backoff) once there is room
            raise LakeError(self._failure)
        self.log.info("stopped", extra={"fields": {"landed_through": self._done_through}})
