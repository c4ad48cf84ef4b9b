"""Hostile payloads for every key of a session: what a broken device, a buggy plugin or an attacker could put on the bus.

Each case is (key, payload, expected verdict): ``reject`` (the subscriber's
decoder must refuse and count it: undecodable, invalid, oversized, wrong
session) or ``drop`` (it decodes, but the sequence check must drop and count
it: duplicate, out of order, stale incarnation), or ``accept`` for the one
harmless message that opens each sequence attack. Seeded, so a failure
reproduces.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from typing import Any, Literal

import msgspec
import numpy as np

from teleassist.bus import MAX_PAYLOAD
from teleassist.schemas import STREAM_TYPES, AssistanceControl, Heartbeat, RobotCommand, Stream, encode, keys, stream_of
from teleassist.schemas.examples import EXAMPLES

Verdict = Literal["reject", "drop", "accept", "shed"]

NAMES = (None, "sip_and_puff", "adapter", "inference", "policy", "simulator", "logger")
"""Key names of the targets: the interface instance, each service instance, and no name."""

HARMLESS: dict[Stream, tuple[Any, Any]] = {
    # (what opens the sequence: no motion, no state change; what a replay of it must never do: move)
    Stream.COMMAND: (
        RobotCommand(interface="sip_and_puff", action="", end=True),
        RobotCommand(interface="sip_and_puff", action="Soft Puff", magnitude=1.0),
    ),
    Stream.CONTROL: (AssistanceControl(policy="none"), AssistanceControl(policy="corrective", epsilon=1.0)),
    Stream.HEARTBEAT: (Heartbeat(service="fuzzer", instance="fuzzer"), Heartbeat(service="fuzzer", instance="fuzzer", state="stopping")),
}
"""Streams whose sequence checks are attacked with valid messages."""


@dataclass(frozen=True)
class Case:
    key_expr: str
    make: Callable[[], bytes]
    """The payload, made at send time (valid messages carry a fresh t_ns)."""
    verdict: Verdict
    """reject/drop: counted by the bus; shed: accepted by the bus and shed by the freshness rule (services/freshness.py)."""
    kind: str


def _fixed(payload: bytes) -> Callable[[], bytes]:
    return lambda: payload


def _examples(stream: Stream) -> list[Any]:
    return [e for e in EXAMPLES if stream_of(e) is stream]


def _stamped(msg: Any, session: str, *, seq: int, source: str = "fuzzer", boot_ns: int = 1_000, age_s: float = 0.0) -> Callable[[], bytes]:
    """``msg`` with a header; ``age_s``: its raw sample (``origin_ns``) that long ago, published now."""
    m = copy.deepcopy(msg)
    m.session, m.source, m.boot_ns, m.seq = session, source, boot_ns, seq

    def make() -> bytes:
        m.t_ns = time.time_ns()
        if age_s:
            m.origin_ns = m.t_ns - int(age_s * 1e9)
        return encode(m)

    return make


def _poisoned(example: Any, session: str, rng: np.random.Generator) -> Iterator[tuple[str, bytes]]:
    """The example with one number made NaN, +inf or -inf (or a number where a number is not allowed)."""
    data = msgspec.to_builtins(example)
    data["session"] = session
    numbers = [
        k
        for k, v in data.items()
        if isinstance(v, (int, float)) and not isinstance(v, bool) and k not in ("seq", "boot_ns", "t_ns", "origin_ns", "schema_version")
    ]
    for value, kind in ((math.nan, "nan"), (math.inf, "inf"), (-math.inf, "-inf")):
        field = numbers[int(rng.integers(len(numbers)))] if numbers else "seq"
        yield kind, msgspec.msgpack.encode({**data, field: value})


def cases(session: str, *, per_key: int = 110, huge_keys: int = 12, seed: int = 0) -> list[Case]:
    """At least ``per_key`` cases for every stream × name, ``huge_keys`` of the keys also get an oversized payload."""
    rng = np.random.default_rng(seed)
    out: list[Case] = []
    others = {s: [e for e in EXAMPLES if stream_of(e) is not s] for s in STREAM_TYPES}
    boot = 2_000
    targets = [(s, n) for s in STREAM_TYPES for n in NAMES]
    for i, (stream, name) in enumerate(targets):
        key = keys.key(session, stream, name)
        own = _examples(stream)
        n = 0
        if stream in HARMLESS:  # 1 accepted + 3 dropped per round
            harmless, forbidden = HARMLESS[stream]
            for _ in range(4):
                boot += 10
                out.append(Case(key, _stamped(harmless, session, seq=5, boot_ns=boot), "accept", "sequence_open"))
                out.append(Case(key, _stamped(forbidden, session, seq=5, boot_ns=boot), "drop", "duplicate"))
                out.append(Case(key, _stamped(forbidden, session, seq=2, boot_ns=boot), "drop", "out_of_order"))
                out.append(Case(key, _stamped(forbidden, session, seq=9, boot_ns=boot - 5), "drop", "stale_incarnation"))
                n += 4
            if stream is Stream.COMMAND:  # a motion command from a raw sample long gone must not move the robot either
                out.append(Case(key, _stamped(forbidden, session, seq=100, boot_ns=boot, age_s=5.0), "shed", "too_old"))
                n += 1
        if i % max(1, len(targets) // huge_keys) == 0:
            out.append(Case(key, _fixed(rng.bytes(MAX_PAYLOAD + 1)), "reject", "huge"))
            n += 1
        while n < per_key:
            pick = n % 5
            if pick == 0:
                out.append(Case(key, _fixed(rng.bytes(int(rng.integers(0, 300)))), "reject", "random_bytes"))
            elif pick == 1:
                wrong = others[stream][int(rng.integers(len(others[stream])))]
                out.append(Case(key, _stamped(wrong, session, seq=int(rng.integers(1 << 30))), "reject", "wrong_schema"))
            elif pick == 2 and own:
                for kind, payload in _poisoned(own[int(rng.integers(len(own)))], session, rng):
                    out.append(Case(key, _fixed(payload), "reject", kind))
                    n += 1
                continue
            elif pick == 3 and own:
                out.append(
                    Case(
                        key,
                        _stamped(own[int(rng.integers(len(own)))], "another-session", seq=int(rng.integers(1 << 30))),
                        "reject",
                        "session_mismatch",
                    )
                )
            else:
                blob = msgspec.msgpack.encode(
                    {"type": str(rng.choice(["raw", "robot_command", "heartbeat", ""])), "session": session, "x": float(rng.normal())}
                )
                out.append(Case(key, _fixed(blob), "reject", "garbled_message"))
            n += 1
    return out
