"""The recorded-raw player: a raw device stream fed through an interface's discretiser, offline.

A :class:`RawSource` is anything that yields raw samples in recorded order
(the 2020 study's calibration recordings today; the lake's raw tables once
they exist: a source only has to yield the same Structs). :func:`play` runs
them through a discretiser exactly as the adapter does live, including the
clock ticks between samples that time-based rules need, so a recording
replays deterministically.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from teleassist.plugins._contract import Discretiser, sample_time
from teleassist.schemas import MeasuredAction, RawSample, SipPuffSample


class RawSource(Protocol):
    """A recorded raw stream; ``name`` says where it came from."""

    name: str

    def samples(self) -> Iterator[RawSample]: ...


@dataclass(frozen=True)
class Played:
    """One raw sample and what the discretiser made of it (clock-fired actions first, then the sample's own)."""

    sample: RawSample
    actions: list[MeasuredAction]

    @property
    def label(self) -> str:
        """The band the sample itself fell in: the label of its last non-end measured action ("" if none)."""
        own = [a.label for a in self.actions if not a.end]
        return own[-1] if own else ""

    @property
    def end_label(self) -> str | None:
        """The label of the end-of-event marker this sample caused, or None."""
        ends = [a.label for a in self.actions if a.end]
        return ends[-1] if ends else None


def fire_due(discretiser: Discretiser, t_ns: int) -> list[MeasuredAction]:
    """The ticks a clock would have delivered up to ``t_ns``: each deadline at or before it, at its own time, in order."""
    fired: list[MeasuredAction] = []
    deadline = discretiser.deadline()
    while deadline is not None and t_ns and deadline <= t_ns:
        out = discretiser.tick(t_ns=deadline)
        fired.extend(out)
        following = discretiser.deadline()
        if following == deadline and not out:
            break  # a deadline that does not move would loop forever; the next sample resolves it
        deadline = following
    return fired


def step_after_due(discretiser: Discretiser, sample: RawSample) -> list[MeasuredAction]:
    """One sample's measured actions, after the ticks that fell due in the silence before it.

    The deadline is asked first: for most samples nothing is due (and with no window configured, never),
    so they cost neither a sample time nor a tick list; the adapter calls this for every reading.
    """
    if discretiser.deadline() is None:
        return discretiser.step(sample)
    return fire_due(discretiser, sample_time(sample)) + discretiser.step(sample)


def play(samples: Iterable[RawSample], discretiser: Discretiser) -> Iterator[Played]:
    """Feed ``samples`` in order; before each one, deliver the ticks that would have fired during the silence before it."""
    for sample in samples:
        yield Played(sample, step_after_due(discretiser, sample))


@dataclass(frozen=True)
class Argallab2020Calibration:
    """The raw ``/joy`` stream of one subject's phase-2 calibration in the 2020 study, as sip-and-puff samples."""

    pack: Path
    subject: str
    instance: str = "sip_and_puff"

    @property
    def name(self) -> str:
        return f"argallab-2020:{self.subject}"

    def samples(self) -> Iterator[SipPuffSample]:
        from teleassist.studies.argallab2020.raw import recording

        for _, sample in argallab2020_samples(recording(self.pack, self.subject), instance=self.instance):
            yield sample


def argallab2020_samples(folder: Path, *, instance: str = "sip_and_puff") -> Iterator[tuple[float, SipPuffSample]]:
    """The raw ``/joy`` stream of a 2020-study phase-2 folder as sip-and-puff samples, each with its receive time.

    The receive time (s on the bag's clock) is the clock of the recording's prompts,
    so a blow can be matched to the prompt window it was made in.
    """
    from teleassist.studies.argallab2020.raw import read_joy

    for row in read_joy(folder):
        yield (
            row.t_s,
            SipPuffSample(
                interface=instance,
                device="breeze",
                pressure=row.pressure + 0.0,
                buttons=list(row.buttons[:2]),
                origin_ns=row.stamp_ns,
                t_ns=row.stamp_ns,
            ),
        )
