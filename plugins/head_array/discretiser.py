"""Three pads and a user switch → Forward/Reverse (back pad), Left, Right and Switch, with a lost signal as stop.

The strongest active pad drives (ties go back, left, right); moving from one
pad to another ends one event and starts the next. The back pad's direction
comes from the reverse method (see :class:`~teleassist.plugins.head_array.config.HeadArrayConfig`).
The user switch is its own event and carries ``Switch`` only when pressed.

A lost signal (``signal_ok`` False: the normally-closed circuit opened) ends
every event; afterwards nothing is accepted until every pad and the switch
have been released, so motion never resumes by itself when the cable comes back.
The same interlock is engaged at start: a head already on a pad, or a switch
already held, when the adapter starts does nothing until released.

A pad is active strictly above ``threshold`` (which is > 0), so a pad at
rest (proximity 0) is never a push.
"""

from __future__ import annotations

from teleassist.plugins import finite, measured, sample_time
from teleassist.plugins.head_array.config import HeadArrayConfig
from teleassist.schemas import HeadArraySample, MeasuredAction, RawSample

PADS = ("back", "left", "right")
LOST, INVALID, RESET, RELEASED, WAIT = "signal lost", "invalid", "reset", "Released", "waiting for release"
_NS = 1_000_000_000


class HeadArrayDiscretiser:
    def __init__(self, config: HeadArrayConfig, *, instance: str) -> None:
        self.config, self.instance = config, instance
        self.rejected = 0
        self.event_id = 0
        self._open: str | None = None  # "pad:<name>" or "switch"
        self._need_release = True  # neutral-at-start interlock
        self.reversed = False
        self._back_released_ns: int | None = None
        self._back_pressed_ns: int | None = None

    def _end(self, sample: RawSample | None, label: str, t: int) -> MeasuredAction:
        if self._open == "pad:back":
            self._back_released_ns = t
        self._open = None
        return measured(sample, instance=self.instance, label=label, event_id=self.event_id, end=True, t_ns=t)

    def _valid(self, sample: RawSample) -> bool:
        return (
            isinstance(sample, HeadArraySample)
            and isinstance(sample.pads, list)
            and len(sample.pads) == 3
            and all(finite(p, 0.0, 1.0) for p in sample.pads)
            and isinstance(sample.switch, bool)
            and isinstance(sample.signal_ok, bool)
        )

    def _stop(self, sample: RawSample | None, label: str, t: int) -> list[MeasuredAction]:
        """Fault or reset: end the event, forget the direction (forward again: no surprise reverse), wait for a release."""
        self._need_release = True
        if self._open:
            out = [self._end(sample, label, t)]
            self._forget_direction()
            return out
        self._forget_direction()
        return [measured(sample, instance=self.instance, label=label, event_id=self.event_id, t_ns=t)]

    def step(self, sample: RawSample) -> list[MeasuredAction]:
        t = sample_time(sample) if isinstance(sample, HeadArraySample) else 0
        if not self._valid(sample):
            self.rejected += 1
            return self._stop(None, INVALID, t)
        assert isinstance(sample, HeadArraySample)
        if not sample.signal_ok:
            return self._stop(sample, LOST, t)
        strength = [p if p > self.config.threshold else 0.0 for p in sample.pads]
        idle = not sample.switch and not any(strength)
        if self._need_release:
            if not idle:
                return [measured(sample, instance=self.instance, label=WAIT, event_id=self.event_id)]
            self._need_release = False
        out: list[MeasuredAction] = []
        want = "switch" if sample.switch else (f"pad:{PADS[strength.index(max(strength))]}" if any(strength) else None)
        if self._open and self._open != want:
            out.append(self._end(sample, RELEASED, t))
        if want is None:
            return out or [measured(sample, instance=self.instance, label=RELEASED, event_id=self.event_id)]
        if want == "switch":
            if self._open == "switch":
                return [measured(sample, instance=self.instance, label="Switch held", event_id=self.event_id)]
            self.event_id += 1
            self._open = "switch"
            out.append(measured(sample, instance=self.instance, action="Switch", label="Switch", event_id=self.event_id, magnitude=1.0))
            return out
        pad = want.split(":", 1)[1]
        if self._open != want:
            self.event_id += 1
            self._open = want
            if pad == "back":
                self._direction_on_press(t)
        label = {"left": "Left", "right": "Right"}.get(pad) or ("Reverse" if self.reversed else "Forward")
        out.append(
            measured(
                sample, instance=self.instance, action=label, label=label, event_id=self.event_id, magnitude=self._magnitude(max(strength))
            )
        )
        return out

    def _forget_direction(self) -> None:
        self.reversed = False
        self._back_released_ns = self._back_pressed_ns = None

    def _direction_on_press(self, t: int) -> None:
        self.reversed = self._reversed_at(t)
        self._back_pressed_ns = t

    def _reversed_at(self, t: int) -> bool:
        c = self.config
        if c.reverse == "auto_toggle":
            recent = self._back_released_ns is not None and t - self._back_released_ns <= c.toggle_s * _NS
            return (not self.reversed) if recent else False
        return self._back_pressed_ns is not None and t - self._back_pressed_ns <= c.double_click_s * _NS and not self.reversed

    def back_direction(self, t_ns: int) -> str:
        """What a back-pad push starting at ``t_ns`` would drive ("Forward" or "Reverse"), without changing anything.

        A person who knows their head array plans with it (the generative model does).
        """
        return "Reverse" if self._reversed_at(t_ns) else "Forward"

    def _magnitude(self, value: float) -> float:
        c = self.config
        if c.pads == "switch":
            return 1.0
        return min(max((value - c.threshold) / (c.full - c.threshold), 0.0), 1.0)

    def tick(self, *, t_ns: int) -> list[MeasuredAction]:
        return []

    def deadline(self) -> int | None:
        return None

    def reset(self, *, t_ns: int) -> list[MeasuredAction]:
        """End any open event and wait for a release, even when none was open (the device may come back with a head on a pad)."""
        if self._open:
            return self._stop(None, RESET, t_ns)
        self._need_release = True
        self._forget_direction()
        return []
