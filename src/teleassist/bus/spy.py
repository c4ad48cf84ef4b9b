"""Live statistics of bus traffic per key expression: what ``teleassist spy`` shows (pure state, no I/O).

Fed raw records (``(key_expr, payload, recv_ns)``), it decodes each payload
with its stream's typed decoder, counts messages, bytes, decode errors and
sequence gaps per key, and keeps the last decoded message. Rates are the
change between two :meth:`Spy.snapshot` calls, so a refreshing display
shows the rate over its own refresh period.
"""

from __future__ import annotations

from dataclasses import dataclass

import msgspec

from teleassist.bus.sequence import SequenceTracker, Verdict
from teleassist.bus.subscription import RawRecord
from teleassist.schemas import Stream, decoder, keys


@dataclass(slots=True)
class _Key:
    stream: Stream | None
    count: int = 0
    bytes: int = 0
    errors: int = 0
    missing: int = 0
    last: object = None
    last_error: str = ""
    seen_count: int = 0
    seen_bytes: int = 0


_QUIET = frozenset({"schema_version", "session", "boot_ns", "t_ns", "origin_ns"})
"""Header fields left out of the LAST column (the key and TYPE columns say them, or they are noise to a reader)."""


class SpyRow(msgspec.Struct, kw_only=True):
    key_expr: str
    type: str
    """Tag of the last decoded message ("?" before one decoded)."""
    count: int
    rate_hz: float
    bandwidth_bps: float
    """Payload bytes per second."""
    missing: int
    """Messages lost according to sequence numbers."""
    errors: int
    """Payloads that did not decode."""
    last: str
    """The last decoded message as JSON without its routine header fields (or the last decode error)."""


class Spy:
    def __init__(self) -> None:
        self._keys: dict[str, _Key] = {}
        self._decoders = {s: decoder(s) for s in Stream}
        self._tracker = SequenceTracker()
        self._last_ns: int | None = None

    def feed(self, records: list[RawRecord]) -> None:
        for key, payload, _recv_ns in records:
            k = self._keys.get(key)
            if k is None:
                try:
                    stream: Stream | None = keys.parse(key)[1]
                except ValueError:
                    stream = None
                k = self._keys[key] = _Key(stream)
            k.count += 1
            k.bytes += len(payload)
            if k.stream is None:
                k.errors += 1
                k.last_error = "not a teleassist data key"
                continue
            try:
                msg = self._decoders[k.stream].decode(payload)
            except (msgspec.ValidationError, msgspec.DecodeError) as exc:
                k.errors += 1
                k.last_error = str(exc)
                continue
            k.last = msg
            obs = self._tracker.observe(key, msg.source, msg.boot_ns, msg.seq)
            if obs.verdict is Verdict.GAP:
                k.missing += obs.missing

    def snapshot(self, now_ns: int) -> list[SpyRow]:
        """One row per key, rates since the previous snapshot (or since the first, for the first)."""
        dt = (now_ns - self._last_ns) / 1e9 if self._last_ns else 0.0
        self._last_ns = now_ns
        rows = []
        for key in sorted(self._keys):
            k = self._keys[key]
            dn, db = k.count - k.seen_count, k.bytes - k.seen_bytes
            k.seen_count, k.seen_bytes = k.count, k.bytes
            if k.last is not None:
                fields = {n: v for n, v in msgspec.structs.asdict(k.last).items() if n not in _QUIET}  # type: ignore[arg-type]
                last, tag = msgspec.json.encode(fields).decode(), str(type(k.last).__struct_config__.tag)
            else:
                last, tag = f"error: {k.last_error}", "?"
            rows.append(
                SpyRow(
                    key_expr=key,
                    type=tag,
                    count=k.count,
                    rate_hz=dn / dt if dt else 0.0,
                    bandwidth_bps=db / dt if dt else 0.0,
                    missing=k.missing,
                    errors=k.errors,
                    last=last,
                )
            )
        return rows

    def start(self, now_ns: int) -> None:
        """Mark the start of the first rate period."""
        self._last_ns = now_ns


def render(rows: list[SpyRow], width: int = 120) -> str:
    """A fixed-width table of ``rows`` fitted to ``width`` columns."""
    head = f"{'KEY':<44} {'TYPE':<18} {'MSGS':>9} {'RATE/s':>9} {'kB/s':>9} {'LOST':>6} {'ERR':>5}  LAST"
    lines = [head[:width]]
    for r in rows:
        line = f"{r.key_expr[:44]:<44} {r.type[:18]:<18} {r.count:>9} {r.rate_hz:>9.1f} {r.bandwidth_bps / 1e3:>9.2f} {r.missing:>6} {r.errors:>5}  {r.last}"
        lines.append(line[:width])
    if not rows:
        lines.append("(no traffic yet)")
    return "\n".join(lines)
