"""Two axes and two buttons → directions and button presses, one event per deflection or press.

Processing order per sample: validate, low-pass, subtract the centre estimate,
deadzone (radial or per axis) with the live range rescaled from 0, then the
dominant axis names the direction (a measured action carries one φ).

Events: a deflection opens an event that ends when the stick is back in the
deadzone. A button press ends any deflection and is its own event: only the
press carries ``Button k`` (one mode switch per press); while it is held,
and afterwards until the stick has been back at the centre, deflection is
ignored, so a switch never turns into motion.

Neutral interlock: at start, and after bad data or a reset, nothing acts
until the stick has been seen centred (and a held button released), so a
stick already pushed, or still pushed after a glitch, never moves the robot.

Centre: the estimate starts at the configured ``centre`` (the anchor) and
never adopts a start-up reading. It follows slow drift only while the stick
is centred, at most ``recenter_rate`` per second; a reading inside the
deadzone around the anchor is centred whatever the estimate, so releasing
the stick never reads as a deflection. An estimate that would leave
``recenter_band`` of the anchor is dropped (back to the anchor) and the stick
is locked until it is centred again.
"""

from __future__ import annotations

import math

from teleassist.plugins import finite, measured, sample_time
from teleassist.plugins.joystick.config import JoystickConfig
from teleassist.schemas import JoystickSample, MeasuredAction, RawSample

CENTRE, INVALID, RESET, HELD, DRIFTED = "Centre", "invalid", "reset", "held", "centre out of band"
BUTTONS = ("Button 1", "Button 2")


def deadzone(x: float, y: float, *, inner: float, outer: float, radial: bool) -> tuple[float, float]:
    """Deflection with the inner deadzone removed and the live range rescaled to [0, 1] from its edge."""

    def scale(r: float) -> float:
        return 0.0 if r < inner else min((r - inner) / (outer - inner), 1.0)

    if radial:
        r = math.hypot(x, y)
        if r == 0.0:
            return 0.0, 0.0
        k = scale(r)
        return x / r * k, y / r * k
    return math.copysign(scale(abs(x)), x), math.copysign(scale(abs(y)), y)


def direction(x: float, y: float) -> tuple[str, float]:
    """The dominant axis as a label and its magnitude; ("", 0) at the centre. Ties go to x."""
    if x == 0.0 and y == 0.0:
        return "", 0.0
    if abs(x) >= abs(y):
        return ("Right" if x > 0 else "Left"), abs(x)
    return ("Forward" if y > 0 else "Back"), abs(y)


class JoystickDiscretiser:
    def __init__(self, config: JoystickConfig, *, instance: str) -> None:
        self.config, self.instance = config, instance
        self.rejected = 0
        self.event_id = 0
        self.anchor: tuple[float, float] = (float(config.centre[0]), float(config.centre[1]))
        self.centre: tuple[float, float] = self.anchor
        self._filtered: tuple[float, float] | None = None
        self._last_t = 0
        self._dt = 0
        self._open = False  # a deflection or press event is open
        self._button: int | None = None  # index of the held button that opened the event
        self._need_centre = True  # neutral-at-start interlock: motion only after the stick was seen centred
        self._need_release = True  # ... and a button only after every button was seen released

    def recenter(self, x: float, y: float) -> None:
        """Adopt (x, y), in device units after filtering, as the centre estimate (e.g. on a clinician's command); it must lie within ``recenter_band`` of ``centre``."""
        if math.hypot(x - self.anchor[0], y - self.anchor[1]) > self.config.recenter_band:
            raise ValueError(
                f"centre ({x}, {y}) is more than recenter_band {self.config.recenter_band} from the configured centre {self.anchor}; configure centre instead"
            )
        self.centre = (x, y)

    def _end(self, sample: RawSample | None, label: str, t: int) -> MeasuredAction:
        self._open = False
        self._button = None
        return measured(sample, instance=self.instance, label=label, event_id=self.event_id, end=True, t_ns=t)

    def _valid(self, sample: RawSample) -> bool:
        return (
            isinstance(sample, JoystickSample)
            and isinstance(sample.axes, list)
            and len(sample.axes) >= 2
            and all(finite(a) for a in sample.axes[:2])
            and isinstance(sample.buttons, list)
            and all(isinstance(b, int) and not isinstance(b, bool) and 0 <= b <= 1 for b in sample.buttons)
        )

    def _interlock(self) -> None:
        """Bad data or a reset: nothing acts until the stick is centred and every button released."""
        self._need_centre = self._need_release = True

    def step(self, sample: RawSample) -> list[MeasuredAction]:
        t = sample_time(sample) if isinstance(sample, JoystickSample) else 0
        if not self._valid(sample):
            self.rejected += 1
            self._interlock()
            if self._open:
                return [self._end(None, INVALID, t)]
            return [measured(None, instance=self.instance, label=INVALID, event_id=self.event_id, t_ns=t)]
        assert isinstance(sample, JoystickSample)
        x, y = self._filter(float(sample.axes[0]), float(sample.axes[1]), t)
        pressed = [i for i, b in enumerate(sample.buttons[:2]) if b]
        out: list[MeasuredAction] = []
        if self._need_release:
            if pressed:  # a button held through start-up or a fault: it must be released before it counts
                return [measured(sample, instance=self.instance, label=f"{BUTTONS[pressed[0]]} (locked)", event_id=self.event_id)]
            self._need_release = False
        if self._button is not None:
            if self._button in pressed:
                return [measured(sample, instance=self.instance, label=f"{BUTTONS[self._button]} {HELD}", event_id=self.event_id)]
            out.append(self._end(sample, CENTRE, t))
        elif pressed:
            if self._open:
                out.append(self._end(sample, CENTRE, t))
            self.event_id += 1
            self._open, self._button, self._need_centre = True, pressed[0], True
            out.append(
                measured(
                    sample,
                    instance=self.instance,
                    action=BUTTONS[pressed[0]],
                    label=BUTTONS[pressed[0]],
                    event_id=self.event_id,
                    magnitude=1.0,
                )
            )
            return out
        label, magnitude = self._deflection(x, y, self.centre)
        if label and self.centre != self.anchor and not self._deflection(x, y, self.anchor)[0]:
            label, magnitude = "", 0.0  # inside the deadzone around the anchor: centred whatever the estimate says
        if not label:
            self._need_centre = False
            if self._open:
                out.append(self._end(sample, CENTRE, t))
            elif not self._follow_drift(x, y):
                self._need_centre = True
                out.append(measured(sample, instance=self.instance, label=DRIFTED, event_id=self.event_id))
            elif not out:
                out.append(measured(sample, instance=self.instance, label=CENTRE, event_id=self.event_id))
            return out
        if self._need_centre:  # after a press or bad data: motion resumes only from the centre
            out.append(measured(sample, instance=self.instance, label=f"{label} (locked)", event_id=self.event_id))
            return out
        if not self._open:
            self.event_id += 1
            self._open = True
        out.append(measured(sample, instance=self.instance, action=label, label=label, event_id=self.event_id, magnitude=magnitude))
        return out

    def _filter(self, x: float, y: float, t: int) -> tuple[float, float]:
        hz = self.config.lowpass_hz
        if not hz or self._filtered is None or t <= self._last_t:
            self._filtered = (x, y)
        else:
            a = 1.0 - math.exp(-2.0 * math.pi * hz * (t - self._last_t) / 1e9)
            fx, fy = self._filtered
            self._filtered = (fx + a * (x - fx), fy + a * (y - fy))
        self._dt = (t - self._last_t) if self._last_t and t > self._last_t else 0
        self._last_t = t
        return self._filtered

    def _deflection(self, x: float, y: float, centre: tuple[float, float]) -> tuple[str, float]:
        c = self.config
        dx, dy = deadzone(x - centre[0], y - centre[1], inner=c.inner, outer=c.outer, radial=c.shape == "radial")
        return direction(dx, dy)

    def _follow_drift(self, x: float, y: float) -> bool:
        """Move the centre estimate toward a centred reading at a capped rate; False (and back to the anchor) if it would leave the band."""
        c = self.config
        if not c.recenter or not self._dt:
            return True
        cx, cy = self.centre
        dt_s = self._dt / 1e9
        a = 1.0 - math.exp(-dt_s / c.recenter_tau_s)
        mx, my = a * (x - cx), a * (y - cy)
        step, cap = math.hypot(mx, my), c.recenter_rate * dt_s
        if step > cap:
            mx, my = mx * cap / step, my * cap / step
        nx, ny = cx + mx, cy + my
        if math.hypot(nx - self.anchor[0], ny - self.anchor[1]) > c.recenter_band:
            self.centre = self.anchor
            return False
        self.centre = (nx, ny)
        return True

    def tick(self, *, t_ns: int) -> list[MeasuredAction]:
        return []

    def deadline(self) -> int | None:
        return None

    def reset(self, *, t_ns: int) -> list[MeasuredAction]:
        self._interlock()
        return [self._end(None, RESET, t_ns)] if self._open else []
