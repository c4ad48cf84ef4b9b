"""Keyboard emulation: key events in, raw samples out, so anyone can drive without hardware.

An emulation is a pure object: a browser page or a terminal turns key presses
into :class:`KeyEvent` values (key names are the browser's
``KeyboardEvent.key``: ``"ArrowUp"``, ``"Shift"``, ``" "``, ``"1"``) and calls
:meth:`KeyboardEmulation.handle`; a clock calls :meth:`KeyboardEmulation.tick`
at the device's rate. Both return the raw samples a real device would have
sent, which go to the adapter exactly like a backend's.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Protocol

import msgspec

from teleassist.schemas import RawSample
from teleassist.schemas.types import Count, Name


class KeyEvent(msgspec.Struct, frozen=True, kw_only=True):
    """A key went down or up at ``t_ns`` (wall clock, ns)."""

    key: Name
    down: bool
    t_ns: Count = 0


class KeyboardEmulation(Protocol):
    bindings: Mapping[str, str]
    """Key name → what it does, for a help overlay."""
    rate_hz: float
    """How often :meth:`tick` should be called while keys are held."""

    def handle(self, event: KeyEvent) -> list[RawSample]: ...

    def tick(self, *, t_ns: int) -> list[RawSample]: ...


class HeldKeys:
    """The set of keys held now, case-folded for letters so Shift+q still releases q."""

    def __init__(self, known: Mapping[str, str]) -> None:
        self._known = {k.lower() if len(k) == 1 else k for k in known}
        self.held: set[str] = set()

    def update(self, event: KeyEvent) -> bool:
        """Apply ``event``; True when it changed the held set of known keys."""
        key = event.key.lower() if len(event.key) == 1 else event.key
        if key not in self._known:
            return False
        before = key in self.held
        if event.down:
            self.held.add(key)
        else:
            self.held.discard(key)
        return before != event.down

    def __contains__(self, key: str) -> bool:
        return (key.lower() if len(key) == 1 else key) in self.held
