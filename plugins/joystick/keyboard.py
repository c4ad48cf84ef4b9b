"""Drive a joystick from the keyboard: arrows deflect fully (half with Shift), 1 / Space and 2 press the buttons."""

from __future__ import annotations

from teleassist.plugins import HeldKeys, KeyEvent
from teleassist.schemas import JoystickSample

BINDINGS = {
    "ArrowRight": "deflect right",
    "ArrowLeft": "deflect left",
    "ArrowUp": "deflect forward",
    "ArrowDown": "deflect back",
    "Shift": "half deflection",
    "1": "Button 1",
    " ": "Button 1",
    "2": "Button 2",
}


class JoystickKeyboard:
    bindings = BINDINGS
    rate_hz = 100.0

    def __init__(self, *, instance: str, device: str = "keyboard") -> None:
        self.instance, self.device = instance, device
        self.keys = HeldKeys(BINDINGS)
        self._last: tuple[list[float], list[int]] | None = None

    def state(self) -> tuple[list[float], list[int]]:
        k = 0.5 if "Shift" in self.keys else 1.0
        x = k * (("ArrowRight" in self.keys) - ("ArrowLeft" in self.keys))
        y = k * (("ArrowUp" in self.keys) - ("ArrowDown" in self.keys))
        buttons = [int("1" in self.keys or " " in self.keys), int("2" in self.keys)]
        return [float(x), float(y)], buttons

    def handle(self, event: KeyEvent) -> list[JoystickSample]:
        self.keys.update(event)
        return self.tick(t_ns=event.t_ns)

    def tick(self, *, t_ns: int) -> list[JoystickSample]:
        """A sample when the state changed (event-driven, like the js API); the first one is preceded by the idle state, as the js API reports a device's initial state."""
        state = self.state()
        if state == self._last:
            return []
        first, self._last = self._last is None, state
        idle = ([0.0, 0.0], [0, 0])
        return [
            JoystickSample(interface=self.instance, device=self.device, axes=axes, buttons=buttons, t_ns=t_ns, origin_ns=t_ns)
            for axes, buttons in ([idle, state] if first and state != idle else [state])
        ]
