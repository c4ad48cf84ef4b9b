"""Normalised pressure → the study's bands, with blow boundaries, ramp windows and saturation.

Every sample gets one :class:`~teleassist.schemas.MeasuredAction`
whose ``label`` is the band exactly as the study named it (so calibration
data keeps its time-weighted counts) and whose ``action`` is the command, or
"" when the band carries none or a window holds it back. A blow starts with
the first sample after a release and ends at the device's release event (both
buttons 0): that sample is labelled by its pressure like any other, with no
command, and is followed by one more measured action, ``input stopped`` with
``end=True``, as the study logged it.

Bad data or a reset in the middle of a blow ends it (stop, never guess) and
arms an interlock: until the device reports a release event or a Zero Band
reading, every sample is labelled ``waiting for neutral`` and carries no
command, so the rest of that same physical blow can never open a second
event (and a second mode switch).

Band edges (fixture README §2; the study's config did not record which edges
are inclusive, and no recorded sample lies on one): Zero Band |v| < deadband,
Soft deadband <= |v| <= soft, Soft-Hard Deadband soft < |v| <= hard, Hard
|v| > hard. Exactly 0 is always the Zero Band.
"""

from __future__ import annotations

from teleassist.plugins import finite, measured, sample_time
from teleassist.plugins.sip_and_puff.config import SipPuffConfig, Thresholds
from teleassist.schemas import MeasuredAction, RawSample, SipPuffSample

ZERO, STOPPED, INVALID, RESET, WAIT = "Zero Band", "input stopped", "invalid", "reset", "waiting for neutral"
_MS = 1_000_000
_COMMAND = {f"{k} {s}": f"{k} {s}" for k in ("Soft", "Hard") for s in ("Sip", "Puff")}
"""Band name → the command it carries (the deadbands and the Zero Band carry none)."""
_BUTTON_VALUES = frozenset({0, 1})


_NAMES = {side: (f"Soft {side}", f"Soft-Hard {side} Deadband", f"Hard {side}") for side in ("Sip", "Puff")}
"""Per side: the soft, soft-hard deadband and hard band names (built once: a band is named for every sample)."""


def band(v: float, sip: Thresholds, puff: Thresholds) -> str:
    """The study's band name of normalised pressure ``v`` (sip > 0)."""
    if v == 0.0:
        return ZERO
    if v > 0:
        t, (soft, between, hard) = sip, _NAMES["Sip"]
    else:
        t, (soft, between, hard) = puff, _NAMES["Puff"]
        v = -v
    if v < t.deadband:
        return ZERO
    if v <= t.soft:
        return soft
    if v <= t.hard:
        return between
    return hard


class SipPuffDiscretiser:
    """The adapter's per-sample core for one sip-and-puff instance."""

    def __init__(self, config: SipPuffConfig, *, instance: str) -> None:
        self.config, self.instance = config, instance
        self.sip, self.puff, self.saturation = config.normalised()
        self.ramp_up_ns = int(config.ramp_up_ms * _MS)
        self.ramp_down_ns = int(config.ramp_down_ms * _MS)
        self.end_idle_ns = int(config.end_idle_ms * _MS)
        self._timed = bool(self.ramp_up_ns or self.ramp_down_ns or self.end_idle_ns)
        self._sip_on, self._puff_on, self._lock = config.sip_enabled, config.puff_enabled, config.lock_after_switch
        self.rejected = 0
        self.event_id = 0
        self._in_blow = False
        self._await_neutral = False  # a blow was cut by bad data or a reset: nothing until release / Zero Band
        self._new_blow()

    def _new_blow(self) -> None:
        self._soft_since: int | None = None  # start of the current run of soft readings
        self._soft_emitted = False  # the pending soft command of that run went out
        self._last: SipPuffSample | None = None
        self._last_hard_ns: int | None = None
        self._zero_since: int | None = None
        self._switched = False

    def _end(self, sample: RawSample | None, label: str, t_ns: int) -> MeasuredAction:
        self._in_blow = False
        self._new_blow()
        return measured(sample, instance=self.instance, label=label, event_id=self.event_id, end=True, t_ns=t_ns)

    def _cut(self, label: str, t_ns: int) -> MeasuredAction:
        """End the open blow on a fault and arm the interlock: the rest of that blow carries nothing."""
        self._await_neutral = True
        return self._end(None, label, t_ns)

    def step(self, sample: RawSample) -> list[MeasuredAction]:
        t = sample_time(sample) if isinstance(sample, SipPuffSample) else 0
        if not self._valid(sample):
            self.rejected += 1
            if self._in_blow:  # bad data mid-blow: stop, never guess
                return [self._cut(INVALID, t)]
            return [measured(None, instance=self.instance, label=INVALID, event_id=self.event_id, t_ns=t)]
        assert isinstance(sample, SipPuffSample)
        released = bool(sample.buttons) and not any(sample.buttons)
        if self._await_neutral:
            neutral = released or band(sample.pressure, self.sip, self.puff) == ZERO
            if not neutral:
                return [measured(sample, instance=self.instance, label=WAIT, event_id=self.event_id)]
            self._await_neutral = False
            return [measured(sample, instance=self.instance, label=band(sample.pressure, self.sip, self.puff), event_id=self.event_id)]
        if released:  # the device's release event: its band (no command), then the end
            label = measured(sample, instance=self.instance, label=band(sample.pressure, self.sip, self.puff), event_id=self.event_id)
            return [label, self._end(sample, STOPPED, t)]
        out = self.tick(t_ns=t) if self._timed else []
        if not sample.buttons and band(sample.pressure, self.sip, self.puff) == ZERO:
            # a source without release events: the Zero Band ends the blow (or end_idle_ms does)
            if not self._in_blow:
                return [*out, measured(sample, instance=self.instance, label=ZERO, event_id=self.event_id)]
            if not self.end_idle_ns:
                return [*out, self._end(sample, STOPPED, t)]
        if not self._in_blow:
            self._in_blow = True
            self.event_id += 1
        out.append(self._label(sample, t))
        return out

    def _valid(self, sample: RawSample) -> bool:
        if not isinstance(sample, SipPuffSample) or not finite(sample.pressure) or not isinstance(sample.buttons, list):
            return False
        try:
            return _BUTTON_VALUES.issuperset(sample.buttons)
        except TypeError:  # an unhashable element
            return False

    def _label(self, sample: SipPuffSample, t: int) -> MeasuredAction:
        v = sample.pressure
        label = band(v, self.sip, self.puff)
        action = _COMMAND.get(label, "")
        self._last = sample
        if label == ZERO:
            self._zero_since = t if self._zero_since is None else self._zero_since
        else:
            self._zero_since = None
        hard = action[:1] == "H"
        if hard:
            self._last_hard_ns = t
            self._soft_since = None
        elif action:
            if self._soft_since is None:
                self._soft_since, self._soft_emitted = t, False
            ready = self._soft_ready_at()
            if ready is not None and t < ready:
                action = ""  # held back by a ramp window: the pass through the soft band to or from a hard blow
            else:
                self._soft_emitted = True
        else:
            self._soft_since = None
        if action and not (self._sip_on if v > 0 else self._puff_on):
            action = ""
        if self._switched and self._lock:
            action = ""
        if hard and action:
            self._switched = True
        return measured(
            sample,
            instance=self.instance,
            action=action,
            label=label,
            event_id=self.event_id,
            magnitude=abs(v),
            saturated=abs(v) >= self.saturation,
        )

    def tick(self, *, t_ns: int) -> list[MeasuredAction]:
        """Release a soft command whose window elapsed while the device was silent, or end an idle blow."""
        if not self._in_blow:
            return []
        idle_end = self._idle_end_at()
        if idle_end is not None and t_ns >= idle_end:
            return [self._end(None, STOPPED, t_ns)]
        ready = self._ramp_deadline()
        if ready is None or t_ns < ready or self._last is None:
            return []
        self._soft_emitted = True
        v = self._last.pressure
        if not (self._sip_on if v > 0 else self._puff_on):
            return []
        label = band(v, self.sip, self.puff)
        return [
            measured(
                self._last,
                instance=self.instance,
                action=label,
                label=label,
                event_id=self.event_id,
                magnitude=abs(v),
                saturated=abs(v) >= self.saturation,
                t_ns=t_ns,
            )
        ]

    def _idle_end_at(self) -> int | None:
        if not self.end_idle_ns or self._zero_since is None or not self._in_blow:
            return None
        return self._zero_since + self.end_idle_ns

    def _soft_ready_at(self) -> int | None:
        """When the current soft run may become a command; None when there is no pending run."""
        if self._soft_since is None or self._soft_emitted:
            return None
        ready = self._soft_since + self.ramp_up_ns
        if self.ramp_down_ns and self._last_hard_ns is not None:
            ready = max(ready, self._last_hard_ns + self.ramp_down_ns)
        return ready

    def _ramp_deadline(self) -> int | None:
        """A pending soft command that only a tick can release (a window is holding it)."""
        ready = self._soft_ready_at()
        if ready is None or ready == self._soft_since or (self._switched and self._lock):
            return None
        return ready

    def deadline(self) -> int | None:
        """When :meth:`tick` may next emit something (ns), or None."""
        if not self._timed:  # no window configured (the default): time alone never releases anything; asked per sample
            return None
        times = [t for t in (self._ramp_deadline(), self._idle_end_at()) if t is not None]
        return min(times) if times else None

    def reset(self, *, t_ns: int) -> list[MeasuredAction]:
        """End the open blow, if any (device lost, adapter stopping), and wait for neutral.

        The interlock is armed even when no blow is open: after a lost device's
        reading (a release) the device may come back in the middle of the same
        blow, and that must not open a second event.
        """
        self._await_neutral = True
        return [self._cut(RESET, t_ns)] if self._in_blow else []
