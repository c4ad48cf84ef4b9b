"""What a service's loop is handed (``node.run(handle)``, ``node.events()``): one of four events."""

from __future__ import annotations

from typing import Any

import msgspec

from teleassist.bus.sequence import Observation


class Received(msgspec.Struct, frozen=True, gc=False):
    """A decoded, validated message and where it came from."""

    key_expr: str
    msg: Any
    recv_ns: int
    observation: Observation


class Tick(msgspec.Struct, frozen=True, gc=False):
    """The timer fired (see ``Node.run(..., tick_s=...)``)."""

    now_ns: int


class QueryReceived(msgspec.Struct, frozen=True):
    """A query on one of the node's queryables; reply with ``node.reply(event, msg)``."""

    key_expr: str
    query: Any
    payload: bytes


class Injected(msgspec.Struct, frozen=True):
    """Something a service's own thread hands to its loop with ``node.inject`` (e.g. samples a device reader read)."""

    payload: Any
    t_ns: int = 0


Event = Received | Tick | QueryReceived | Injected
