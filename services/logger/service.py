"""The logger: every message of a session (or of all sessions) lands in the lake, nothing it received is lost,
and it never slows the robot.

Zenoh's threads, three threads of its own and a child process, so that receiving never waits for a disk:

* **receive**: one :class:`~teleassist.bus.recording.Recording` per stream
  (a Zenoh advanced subscriber: it recovers from the publishers' caches what
  this logger missed while it was down or not yet linked) puts each sample
  into the :class:`~teleassist.lake.inbox.Inbox`, in memory, on Zenoh's own
  thread. It never waits: if the inbox is full (the disk has stalled for
  long) the sample is dropped and counted per stream, and the publishers
  never feel it.
* **WAL writer** takes what the inbox holds and appends it to the
  write-ahead log (:mod:`teleassist.lake.wal`), one ``write(2)`` per batch.
  When that returns, the batch is *received*: SIGKILL of this process from
  then on loses none of it. It seals the active segment by size and age,
  and writes each overflow as a note that lands in ``_gaps``.
* **lander** hands each sealed WAL segment to the landing process
  (:mod:`teleassist.lake.lander`, ``python -m teleassist.lake.lander`` in
  ``ps``), which turns it into Parquet parts, exactly once
  (:mod:`teleassist.lake.ingest`), then compacts partitions that have
  collected many small parts (:mod:`teleassist.lake.compact`). A landing
  that does not answer within ``land_timeout_s`` is abandoned and retried.
* the service loop (main thread) publishes heartbeats and touches no disk,
  so a stalled disk never makes the logger look dead.

Memory stays bounded: the inbox holds at most ``max_buffer_bytes`` of
payloads, and what is not landed yet waits on disk. A restart lands what
the WAL holds before anything else.
"""

from __future__ import annotations

import queue
import threading
import time
from pathlib import Path

from prometheus_client import Counter, Gauge, Histogram

from teleassist.bus import Event, Tick
from teleassist.errors import LakeError
from teleassist.lake.compact import CompactPolicy, clean_staging
from teleassist.lake.inbox import Inbox, overflow_record
from teleassist.lake.ingest import landed_through, pending_segments, wal_dir
from teleassist.lake.lander import LanderProcess
from teleassist.lake.locks import WriterLock
from teleassist.lake.wal import WalWriter
from teleassist.runtime.service import Service
from teleassist.schemas import Stream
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
        self.buffered = Gauge("teleassist_logger_buffered_bytes", "Received payload bytes in memory, not in the WAL yet.", **r)
        self.dropped = Counter(
            "teleassist_logger_dropped_total", "Messages dropped because the WAL could not take them in time, by stream.", ["stream"], **r
        )
        self.missed = Counter(
            "teleassist_logger_missed_total", "Messages Zenoh reported lost for good (beyond the publishers' history).", **r
        )
        self.duplicates = Counter(
            "teleassist_logger_duplicates_total", "Messages received twice (recovered history overlapping the WAL), landed once.", **r
        )
        self.timeouts = Counter("teleassist_logger_land_timeouts_total", "Landings abandoned after land_timeout_s and retried.", **r)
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
        self._failure = ""
        self._backlog_bytes = 0
        self._backlog_lock = threading.Lock()
        self._sealed: queue.SimpleQueue[tuple[int, Path, int, bool] | None] = queue.SimpleQueue()
        for n, path in leftovers:
            self._enqueue(n, path, path.stat().st_size, recovering=True)
        if leftovers:
            self.log.info("recovering the WAL", extra={"fields": {"segments": len(leftovers)}})
        self._dropped_seen: dict[str, int] = {}
        self._missed_seen = 0
        self.inbox = Inbox(cfg.max_buffer_bytes)
        self._lander_thread = threading.Thread(target=self._land_loop, name="logger-lander", daemon=True)
        self._lander_thread.start()
        self._writer = threading.Thread(target=self._write_loop, name="logger-wal", daemon=True)
        self._writer.start()
        session = None if cfg.all_sessions else self.context.session
        streams = [Stream(s) for s in cfg.streams] or list(Stream)
        t0 = time.monotonic()
        deployment = self.context.deployment
        expect = [] if cfg.all_sessions else [n for n, t in deployment.services.items() if t.get("enabled", True)]
        peers = self.node.wait_linked(cfg.link_wait_s, expect=expect)
        self.recordings = [self.node.record(s, self.inbox.put, session=session) for s in streams]
        fields = {"lake": str(self.lake), "session": session or "*", "streams": len(streams), "segment": first}
        self.log.info("recording", extra={"fields": {**fields, "services_seen": len(peers), "linked_s": round(time.monotonic() - t0, 3)}})

    # --- the WAL ---------------------------------------------------------
    def _write_loop(self) -> None:
        """Move what the inbox holds into the WAL, seal by size and age, until the inbox is closed and empty."""
        cfg, inbox, wal, m = self.config, self.inbox, self.wal, self.metrics
        try:
            while True:
                timeout = max(0.01, cfg.rotate_s - wal.age_s) if wal.records else cfg.rotate_s
                records, overflow = inbox.take(timeout)
                notes = [overflow_record(session, stream, o) for (session, stream), o in overflow.items()]
                for batch in (records[i : i + cfg.batch_max] for i in range(0, len(records), cfg.batch_max)):
                    m.wal_bytes.inc(wal.append(batch))
                    m.received.inc(len(batch))
                if notes:
                    wal.append(notes)
                    self.log.warning(
                        "the WAL fell behind: messages dropped", extra={"fields": {k[1]: o.count for k, o in overflow.items()}}
                    )
                if wal.records and (wal.bytes >= cfg.rotate_bytes or wal.age_s >= cfg.rotate_s):
                    self._enqueue(*wal.seal(), recovering=False)
                if inbox.closed and not records:
                    return
                if records and not inbox.closed:
                    time.sleep(cfg.write_interval_s)  # let the next ones gather: one wake per interval, not per message
        except OSError as exc:  # full or failing disk: nothing more can be received durably
            self._failure = f"cannot write the WAL in {wal.directory}: {exc}"
            self.log.error("stopping", extra={"fields": {"reason": self._failure}})
            self.node.request_stop()

    def _enqueue(self, n: int, path: Path, size: int, *, recovering: bool) -> None:
        with self._backlog_lock:
            self._backlog_bytes += size
        self.metrics.backlog.set(self._backlog_bytes)
        self._sealed.put((n, path, size, recovering))

    def handle(self, event: Event) -> None:
        if isinstance(event, Tick):  # mirror the counters kept off the receive path
            m = self.metrics
            m.buffered.set(self.inbox.bytes)
            missed = sum(r.missed for r in self.recordings)
            if missed > self._missed_seen:
                m.missed.inc(missed - self._missed_seen)
                self._missed_seen = missed
            for stream, n in list(self.inbox.dropped.items()):
                if n > self._dropped_seen.get(stream, 0):
                    m.dropped.labels(stream).inc(n - self._dropped_seen.get(stream, 0))
                    self._dropped_seen[stream] = n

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
            with self._backlog_lock:
                self._backlog_bytes -= size
            self.metrics.backlog.set(self._backlog_bytes)

    def _land_one(self, n: int, path: Path, recovering: bool) -> bool:
        m = self.metrics
        t0 = time.perf_counter()
        deaths = self.lander.deaths
        try:
            landed = self.lander.land(n, path, recovering=recovering, timeout_s=self.config.land_timeout_s)
            failure = landed.error
        except TimeoutError as exc:  # a hung landing (a stalled disk): a new child retries it
            m.timeouts.inc()
            failure = str(exc)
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
        m.duplicates.inc(landed.duplicates)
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
        """Stop listening, write what the inbox still holds, land everything, release the WAL."""
        for rec in self.recordings:
            rec.close()
        self.inbox.close()
        self._writer.join()
        if not self._failure:
            if self.wal.records:
                self._enqueue(*self.wal.seal(), recovering=False)
            _, path, _ = self.wal.close()
            path.unlink()  # the fresh segment seal() opened: empty
        self._sealed.put(None)
        self._lander_thread.join()
        self._lock.release()
        if self._failure:  # a non-zero exit, so a supervisor restarts the logger (with backoff) once there is room
            raise LakeError(self._failure)
        self.log.info("stopped", extra={"fields": {"landed_through": self._done_through}})
