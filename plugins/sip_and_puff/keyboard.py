"""Drive a sip-and-puff from the keyboard: held keys set a target pressure that ramps like the Breeze's.

ArrowUp puffs and ArrowDown sips, softly, or hard with Shift held; keys 1-4
give Hard Puff, Hard Sip, Soft Puff and Soft Sip directly (the study's
phase-1 numbering). The pressure moves toward the target in the device's
steps (~0.011 per 4 ms), so a hard blow passes through the soft band as a
real one does and the ramp windows have something to do. Like the device,
nothing is sent while the pressure is steady, and releasing every key ends
the blow with a release event (both buttons 0).
"""

from __future__ import annotations

from teleassist.plugins import HeldKeys, KeyEvent
from teleassist.plugins.sip_and_puff.config import SipPuffConfig
from teleassist.schemas import SipPuffSample

STEP = 0.0108582  # the Breeze's pressure step, normalised
RATE_HZ = 250.0

BINDINGS = {
    "ArrowUp": "puff (soft; hard with Shift)",
    "ArrowDown": "sip (soft; hard with Shift)",
    "Shift": "make ArrowUp/ArrowDown hard",
    "1": "Hard Puff",
    "2": "Hard Sip",
    "3": "Soft Puff",
    "4": "Soft Sip",
}


class SipPuffKeyboard:
    bindings = BINDINGS
    rate_hz = RATE_HZ

    def __init__(self, config: SipPuffConfig, *, instance: str, device: str = "keyboard") -> None:
        sip, puff, _ = config.normalised()
        # aim at the middle of each band, so the band is unambiguous whatever the thresholds
        self.levels = {
            "Soft Sip": (sip.deadband + sip.soft) / 2,
            "Hard Sip": (sip.hard + 1.0) / 2,
            "Soft Puff": -(puff.deadband + puff.soft) / 2,
            "Hard Puff": -(puff.hard + 1.0) / 2,
        }
        self.instance, self.device = instance, device
        self.keys = HeldKeys(BINDINGS)
        self.pressure = 0.0
        self._blowing = False

    def target(self) -> float:
        """The pressure the held keys ask for (a later key in the table wins over an earlier one)."""
        hard = "Shift" in self.keys
        wanted = ""
        if "ArrowUp" in self.keys:
            wanted = "Hard Puff" if hard else "Soft Puff"
        if "ArrowDown" in self.keys:
            wanted = "Hard Sip" if hard else "Soft Sip"
        for key in ("1", "2", "3", "4"):
            if key in self.keys:
                wanted = BINDINGS[key]
        return self.levels[wanted] if wanted else 0.0

    def handle(self, event: KeyEvent) -> list[SipPuffSample]:
        self.keys.update(event)
        return self.tick(t_ns=event.t_ns)

    def tick(self, *, t_ns: int) -> list[SipPuffSample]:
        target = self.target()
        if self.pressure == target:
            if target == 0.0 and self._blowing:
                self._blowing = False
                return [self._sample(t_ns, buttons=[0, 0])]
            return []
        delta = target - self.pressure
        self.pressure = target if abs(delta) <= STEP else self.pressure + STEP * (1 if delta > 0 else -1)
        self._blowing = True
        side = target if target != 0.0 else self.pressure
        return [self._sample(t_ns, buttons=[1, 0] if side < 0 else [0, 1])]

    def _sample(self, t_ns: int, *, buttons: list[int]) -> SipPuffSample:
        return SipPuffSample(
            interface=self.instance, device=self.device, pressure=round(self.pressure, 7), buttons=buttons, t_ns=t_ns, origin_ns=t_ns
        )
