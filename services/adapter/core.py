"""The adapter's core: raw samples of one interface instance in, measured actions out.

A thin layer over the interface plugin's discretiser that delivers the clock
ticks time-based rules need (ramp windows, idle ends) exactly as the
recorded-raw player does, and stamps the lock-step frame a measured action
answers. No I/O: the adapter service publishes what it returns, and the
in-process composition calls the same methods.
"""

from __future__ import annotations

from collections.abc import Iterable

from teleassist.plugins import LoadedInterface, MeasuredAction, RawSample, fire_due, step_after_due


class AdapterCore:
    """One interface instance's discretiser with its ticks."""

    def __init__(self, plugin: LoadedInterface, config: object, instance: str) -> None:
        self.plugin = plugin
        self.instance = instance
        self.discretiser = plugin.discretiser(config=config, instance=instance)  # type: ignore[arg-type]

    @property
    def rejected(self) -> int:
        """Raw samples the discretiser refused (out of range, wrong type)."""
        return int(self.discretiser.rejected)

    def step(self, sample: RawSample, *, frame: int = 0) -> list[MeasuredAction]:
        """The measured actions of one raw sample, after the ticks that fell due in the silence before it."""
        return self._stamp(step_after_due(self.discretiser, sample), frame)

    def due(self, now_ns: int, *, frame: int = 0) -> list[MeasuredAction]:
        """Measured actions that time alone releases up to ``now_ns`` (a ramp window ran out while the device was silent)."""
        return self._stamp(fire_due(self.discretiser, now_ns), frame)

    def feed(self, samples: Iterable[RawSample], *, until_ns: int | None = None, frame: int = 0) -> list[MeasuredAction]:
        """Every sample in order, then the ticks due up to ``until_ns``: one lock-step frame's worth."""
        out = [a for s in samples for a in self.step(s, frame=frame)]
        if until_ns is not None:
            out += self.due(until_ns, frame=frame)
        return out

    def reset(self, now_ns: int, *, frame: int = 0) -> list[MeasuredAction]:
        """End any open blow or press (the source went away, the adapter stops): the robot stops."""
        return self._stamp(self.discretiser.reset(t_ns=now_ns), frame)

    def _stamp(self, actions: list[MeasuredAction], frame: int) -> list[MeasuredAction]:
        for a in actions:
            a.interface = self.instance
            a.frame = frame
        return actions
