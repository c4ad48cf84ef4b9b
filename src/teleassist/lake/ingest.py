"""Sealed WAL segments become Parquet parts, exactly once.

Every step is repeatable, so a crash anywhere costs nothing but a redo:

1. read the segment's records (damaged byte ranges are quarantined, not dropped);
2. decode each payload with its stream's typed decoder and run the sequence
   checks; a payload that does not land as a row lands in ``_rejected``,
   sequence anomalies and the logger's overflow notes land in ``_gaps``, and a
   message already landed (same key, source, boot and seq: recovered history
   that overlaps what the WAL held) is not landed again;
3. write one part per (dataset, session) present in the segment, named by
   ``(first recv_ns, writer, segment number)`` — the same name on a redo, so a
   redo replaces the part (atomic rename) instead of adding a second copy;
4. save the state (last segment done, the sequence tracker), atomically;
5. delete the segment.

A crash before 4 redoes the segment from the state before it (same rows,
same names); a crash between 4 and 5 finds the segment already done and
just deletes it. The sequence tracker is part of the state, so messages a
publisher sent while the logger was down, and that no history recovered,
show up as a ``gap``, and the history a restarted logger recovers is landed
once.
"""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import msgspec
import pyarrow as pa
import pyarrow.parquet as pq

from teleassist.bus import RawRecord, SequenceTracker, Verdict
from teleassist.lake import layout
from teleassist.lake.arrow import to_table
from teleassist.lake.compact import compacted_names
from teleassist.lake.inbox import OVERFLOW_PREFIX, parse_overflow
from teleassist.lake.locks import partition_lock
from teleassist.lake.tables import GAPS, GAPS_SCHEMA, REJECTED, REJECTED_SCHEMA, UNKNOWN_SESSION, partition, table
from teleassist.lake.wal import SegmentRead, read_segment, segments
from teleassist.schemas import SCHEMA_VERSION, STREAM_TYPES, Header, Stream, decoder, keys

STATE_FILE = "state.json"
_CHUNK_ROWS = 10_000
"""Decoded messages are turned into Arrow every this many rows, bounding the Python objects alive."""


def wal_dir(lake: Path, writer: str) -> Path:
    return Path(lake) / layout.WAL_DIR / keys.check_segment(writer, "writer")


@dataclass
class Landed:
    """What one segment turned into."""

    segment: int
    rows: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    """Rows per dataset (streams, ``_gaps``, ``_rejected``)."""
    rejected: dict[str, int] = field(default_factory=lambda: defaultdict(int))
    """Rejected payloads per reason."""
    damaged_bytes: int = 0
    duplicates: int = 0
    """Messages not landed because they had been already."""
    partitions: set[Path] = field(default_factory=set)
    skipped: bool = False
    """True when the segment had been landed before a crash and was only deleted."""


class _Parsed(msgspec.Struct):
    """What a key says, and the decoder that fits its traffic."""

    session: str
    stream: Stream | None
    error: str = ""
    """Why the key names no stream (a ``bad_key``); empty for a stream's key and an overflow note."""
    decoder: msgspec.msgpack.Decoder[Header] | None = None
    """The stream's decoder, or once a key's type is known on a multi-type stream, that type's own (faster than the union's)."""


class SegmentLander:
    """Lands the sealed segments of one writer's WAL into the lake (one thread calls it)."""

    def __init__(self, lake: Path, writer: str, *, compression: str = "zstd") -> None:
        self.lake = Path(lake)
        self.writer = keys.check_segment(writer, "writer")
        self.dir = wal_dir(lake, writer)
        self.compression = compression
        self._decoders = {s: decoder(s) for s in Stream}
        self._single = {cls: msgspec.msgpack.Decoder(cls) for s in Stream if len(STREAM_TYPES[s]) > 1 for cls in STREAM_TYPES[s]}
        self._keys: dict[str, _Parsed] = {}
        self.tracker = SequenceTracker()
        self._last_t: dict[tuple[str, str], int] = {}
        """Publication time of the last message landed per (key, source): where a gap after it begins."""
        self.done_through = -1
        self.load_state()

    # --- state -----------------------------------------------------------
    def load_state(self) -> None:
        """(Re)load the state saved after the last landed segment."""
        state = _read_state(self.dir)
        self.tracker = SequenceTracker()
        self.done_through = int(state["done_through"])
        self.tracker.restore([tuple(t) for t in state["tracks"]])
        self._last_t = {(k, src): t for k, src, t in state.get("last_t", [])}

    def _save_state(self) -> None:
        state = {
            "version": 2,
            "writer": self.writer,
            "done_through": self.done_through,
            "tracks": self.tracker.snapshot(),
            "last_t": [(k, src, t) for (k, src), t in self._last_t.items()],
        }
        data = json.dumps(state).encode()
        layout.write_atomic(self.dir / STATE_FILE, lambda tmp: tmp.write_bytes(data))

    # --- classification ---------------------------------------------------
    def _parse(self, key: str) -> _Parsed:
        p = self._keys.get(key)
        if p is None and key.startswith(OVERFLOW_PREFIX):
            return _Parsed("", None)
        if p is None:
            try:
                session, stream, _ = keys.parse(key)
                keys.check_segment(session, "session id")
                p = _Parsed(session, stream, decoder=self._decoders[stream])
            except ValueError as exc:
                p = _Parsed(_session_guess(key), None, str(exc))
            if len(self._keys) < 100_000:
                self._keys[key] = p
        return p

    def _classify(self, records: Iterable[RawRecord], out: _Groups) -> None:
        observe, last_t = self.tracker.observe, self._last_t
        for key, payload, recv_ns in records:
            p = self._parse(key)
            if p.stream is None:
                if p.error:
                    out.reject(p.session, key, recv_ns, "bad_key", p.error, payload)
                else:
                    self._overflow(key, payload, recv_ns, out)
                continue
            try:
                msg: Header = self._decode(p, payload)
            except msgspec.ValidationError as exc:
                out.reject(p.session, key, recv_ns, "invalid", str(exc), payload)
                continue
            except msgspec.DecodeError as exc:
                out.reject(p.session, key, recv_ns, "undecodable", str(exc), payload)
                continue
            if msg.session != p.session:
                out.reject(p.session, key, recv_ns, "session_mismatch", f"header session {msg.session!r}", payload)
                continue
            if msg.schema_version > SCHEMA_VERSION:
                out.reject(p.session, key, recv_ns, "newer_schema", f"schema_version {msg.schema_version} > {SCHEMA_VERSION}", payload)
            obs = observe(key, msg.source, msg.boot_ns, msg.seq)
            v = obs.verdict
            track = (key, msg.source)
            if v is not Verdict.IN_ORDER and not (v is Verdict.FIRST and msg.seq == 0):
                if v is Verdict.DUPLICATE or v is Verdict.OUT_OF_ORDER:  # landed before: recovered history, or a repeat
                    out.repeat(p.session, key, p.stream.value, msg, v.value, recv_ns)
                    continue
                if v is Verdict.GAP:
                    row = ("gap", msg.seq - obs.missing - 1, obs.missing, last_t.get(track, msg.boot_ns))
                elif v is Verdict.FIRST:
                    row = ("joined", -1, msg.seq, msg.boot_ns)
                else:
                    row = (v.value, -1, 0, msg.t_ns)
                kind, prev, missing, from_ns = row
                out.gap(
                    p.session,
                    (key, p.stream.value, msg.source, msg.boot_ns, kind, prev, msg.seq, missing, recv_ns, from_ns, msg.t_ns, missing or 1),
                )
            if v is not Verdict.STALE:
                last_t[track] = msg.t_ns
            out.row(p.stream, p.session, key, recv_ns, msg)

    def _overflow(self, key: str, payload: bytes, recv_ns: int, out: _Groups) -> None:
        """An overflow note of the logger: one ``_gaps`` row for its session and stream."""
        try:
            session, stream, o = parse_overflow(key, payload)
            keys.check_segment(session, "session id")
        except (ValueError, msgspec.DecodeError) as exc:
            out.reject(UNKNOWN_SESSION, key, recv_ns, "bad_key", f"overflow note: {exc}", payload)
            return
        out.gap(session, (key, stream, self.writer, 0, "overflow", -1, -1, o.count, recv_ns, o.first_ns, o.last_ns, o.count))

    def _decode(self, p: _Parsed, payload: bytes) -> Header:
        stream_decoder = self._decoders[p.stream]  # type: ignore[index]
        if p.decoder is not stream_decoder:
            try:
                return p.decoder.decode(payload)  # type: ignore[union-attr]
            except (msgspec.ValidationError, msgspec.DecodeError):
                pass  # another type on this key, or bad bytes: the stream decoder decides, and words the reason
        msg = stream_decoder.decode(payload)
        p.decoder = self._single.get(type(msg), stream_decoder)
        return msg

    # --- landing ----------------------------------------------------------
    def land(self, n: int, path: Path, *, recovering: bool = False) -> Landed:
        """Land segment ``n`` (see the module docstring); ``recovering`` skips parts a compaction already merged."""
        result = Landed(n)
        if n <= self.done_through:
            path.unlink(missing_ok=True)
            result.skipped = True
            return result
        groups = _Groups()
        report = SegmentRead()
        for block in read_segment(path, report):
            self._classify(block, groups)
            if groups.pending >= _CHUNK_ROWS:
                groups.flush()
        groups.flush()
        for dataset, session, tab in groups.tables():
            part_dir = partition(self.lake, dataset, session)
            name = layout.part_name(int(tab["recv_ns"][0].as_py()), self.writer, n)
            meta = {**(tab.schema.metadata or {}), b"teleassist.writer": self.writer.encode(), b"teleassist.wal_segment": str(n).encode()}
            tab = tab.replace_schema_metadata(meta)
            with partition_lock(part_dir):
                if recovering and name in compacted_names(part_dir):
                    continue
                layout.write_atomic(part_dir / name, lambda tmp, t=tab: pq.write_table(t, tmp, compression=self.compression))
            result.rows[dataset] += tab.num_rows
            result.partitions.add(part_dir)
        result.rejected.update(groups.rejected_reasons)
        result.duplicates = groups.repeats
        data = path.read_bytes() if report.damaged else b""
        for offset, length in report.damaged:
            q = self.lake / layout.QUARANTINE_DIR / layout.WAL_DIR / self.writer / f"{path.stem}-{offset:012d}.bin"
            layout.write_atomic(q, lambda tmp, o=offset, ln=length: tmp.write_bytes(data[o : o + ln]))
            result.damaged_bytes += length
        self.done_through = n
        self._save_state()
        path.unlink()
        layout.fsync_path(self.dir)
        return result


def _session_guess(key: str) -> str:
    parts = key.split("/")
    try:
        return keys.check_segment(parts[1], "session id") if len(parts) > 1 else UNKNOWN_SESSION
    except ValueError:
        return UNKNOWN_SESSION


class _Groups:
    """Rows of one segment grouped by (dataset, session), as Arrow tables built chunk by chunk."""

    def __init__(self) -> None:
        self._rows: dict[tuple[Stream, str], list[tuple[str, int, Header]]] = defaultdict(list)
        self._gaps: dict[str, list[tuple[object, ...]]] = defaultdict(list)
        self._rejected: dict[str, list[tuple[object, ...]]] = defaultdict(list)
        self._repeated: dict[tuple[str, str, str, str, int, str], list[int]] = {}
        self._tables: dict[tuple[str, str], list[pa.Table]] = defaultdict(list)
        self.rejected_reasons: dict[str, int] = defaultdict(int)
        self.repeats = 0
        """Messages not landed because they had been already, in this segment."""
        self.pending = 0

    def row(self, stream: Stream, session: str, key: str, recv_ns: int, msg: Header) -> None:
        self._rows[(stream, session)].append((key, recv_ns, msg))
        self.pending += 1

    def gap(self, session: str, row: tuple[object, ...]) -> None:
        self._gaps[session].append(row)

    def repeat(self, session: str, key: str, stream: str, msg: Header, kind: str, recv_ns: int) -> None:
        """A message landed before: one ``_gaps`` row per publisher and kind sums a segment's repeats."""
        agg = self._repeated.get((session, key, stream, msg.source, msg.boot_ns, kind))
        if agg is None:
            self._repeated[(session, key, stream, msg.source, msg.boot_ns, kind)] = [msg.seq, msg.seq, 1, recv_ns, msg.t_ns, msg.t_ns]
        else:
            agg[0], agg[1], agg[2], agg[3] = min(agg[0], msg.seq), max(agg[1], msg.seq), agg[2] + 1, recv_ns
            agg[4], agg[5] = min(agg[4], msg.t_ns), max(agg[5], msg.t_ns)
        self.repeats += 1

    def reject(self, session: str, key: str, recv_ns: int, reason: str, detail: str, payload: bytes) -> None:
        self._rejected[session].append((key, recv_ns, reason, detail, payload))
        self.rejected_reasons[reason] += 1

    def flush(self) -> None:
        for (session, key, stream, source, boot_ns, kind), (lo, hi, n, recv_ns, t0, t1) in self._repeated.items():
            self._gaps[session].append((key, stream, source, boot_ns, kind, lo, hi, 0, recv_ns, t0, t1, n))
        self._repeated.clear()
        for (stream, session), rows in self._rows.items():
            self._tables[(stream.value, session)].append(to_table(stream, rows))
        for session, rows in self._gaps.items():
            self._tables[(GAPS, session)].append(table(GAPS_SCHEMA, rows))
        for session, rows in self._rejected.items():
            self._tables[(REJECTED, session)].append(table(REJECTED_SCHEMA, rows))
        self._rows.clear()
        self._gaps.clear()
        self._rejected.clear()
        self.pending = 0

    def tables(self) -> Iterable[tuple[str, str, pa.Table]]:
        for (dataset, session), parts in self._tables.items():
            yield dataset, session, pa.concat_tables(parts) if len(parts) > 1 else parts[0]


def _read_state(directory: Path) -> dict[str, Any]:
    """The landing state saved after the last landed segment of a WAL folder; nothing landed yet if there is none."""
    path = directory / STATE_FILE
    return json.loads(path.read_text()) if path.exists() else {"done_through": -1, "tracks": []}


def landed_through(lake: Path, writer: str) -> int:
    """The last segment of ``writer`` landed so far (-1: none), from its saved landing state."""
    return int(_read_state(wal_dir(lake, writer))["done_through"])


def pending_segments(lake: Path, writer: str) -> list[tuple[int, Path]]:
    """Segments of ``writer`` not landed yet (what a restart recovers)."""
    return segments(wal_dir(lake, writer))


def writers(lake: Path) -> list[str]:
    """Every writer with a WAL folder in the lake."""
    root = Path(lake) / layout.WAL_DIR
    return sorted(p.name for p in root.iterdir() if p.is_dir()) if root.is_dir() else []
