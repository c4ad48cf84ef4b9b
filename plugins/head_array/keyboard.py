"""Drive a head array from the keyboard: ArrowDown presses the back pad, ArrowLeft/ArrowRight the side pads, Space the user switch.

Shift presses a pad half-way (for proportional pads); Escape holds the
signal-lost fault while it is down, to rehearse the stop.
"""

from __future__ import annotations

from teleassist.plugins import HeldKeys, KeyEvent
from teleassist.schemas import HeadArraySample

BINDINGS = {
    "ArrowDown": "back pad",
    "ArrowLeft": "left pad",
    "ArrowRight": "right pad",
    " ": "user switch",
    "Shift": "press pads half-way",
    "Escape": "signal lost while held",
}


class HeadArrayKeyboard:
    bindings = BINDINGS
    rate_hz = 100.0

    def __init__(self, *, instance: str, device: str = "keyboard") -> None:
        self.instance, self.device = instance, device
        self.keys = HeldKeys(BINDINGS)
        self._last: tuple[tuple[float, ...], bool, bool] | None = None

    def handle(self, event: KeyEvent) -> list[HeadArraySample]:
        self.keys.update(event)
        return self.tick(t_ns=event.t_ns)

    def tick(self, *, t_ns: int) -> list[HeadArraySample]:
        level = 0.6 if "Shift" in self.keys else 1.0
        pads = tuple(level if k in self.keys else 0.0 for k in ("ArrowDown", "ArrowLeft", "ArrowRight"))
        state = (pads, " " in self.keys, "Escape" not in self.keys)
        if state == self._last:
            return []
        first, self._last = self._last is None, state
        idle = (
            (0.0, 0.0, 0.0),
            False,
            True,
        )  # before the first key the head was off every pad: report that first, as a device reports its initial state
        return [
            HeadArraySample(interface=self.instance, device=self.device, pads=list(p), switch=sw, signal_ok=ok, t_ns=t_ns, origin_ns=t_ns)
            for p, sw, ok in ([idle, state] if first and state != idle else [state])
        ]
