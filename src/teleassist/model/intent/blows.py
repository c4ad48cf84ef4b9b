"""Blows (or presses): the raw samples of one measured event, labelled with the command the person was asked for.

Interface-level intent inference learns p(φi | raw samples of a blow so far)
from calibration, where the prompted command is the label. The data layer is
generic over interfaces: a recording is raw samples of one interface with
their times on the prompts' clock; the interface's own discretiser segments
them (one blow = one ``event_id`` of its measured actions, exactly as the
adapter does live); each blow takes the label of the prompt window its first
sample falls in, and a blow that starts outside every window is unlabelled.

:class:`BlowBoundary` is the one rule that says which sample belongs to which
blow, used both here (training data) and by the streaming tracker (live), so
the two cannot disagree.
"""

from __future__ import annotations

from bisect import bisect_right
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

from teleassist.plugins import Discretiser, play
from teleassist.schemas import MeasuredAction, RawSample


@dataclass(frozen=True)
class Prompt:
    """One calibration prompt: the command asked for and its window [t_s, end_s) on the recording's clock."""

    command: str
    t_s: float
    end_s: float
    index: int
    """Position of the prompt in the recording (folds of cross-validation group blows by it)."""


@dataclass(frozen=True)
class Recording:
    """Raw samples of one interface from one participant's phase-2 calibration, with the prompts shown."""

    participant: str
    interface: str
    samples: tuple[RawSample, ...]
    times_s: tuple[float, ...]
    """Each sample's time on the prompts' clock (s)."""
    prompts: tuple[Prompt, ...]
    files: dict[str, str] = field(default_factory=dict)
    """Source file -> sha256, for the trained model's provenance."""

    def __post_init__(self) -> None:
        if len(self.samples) != len(self.times_s):
            raise ValueError(f"recording of {self.participant}: {len(self.samples)} samples but {len(self.times_s)} times")


@dataclass(frozen=True)
class Blow:
    """The raw samples of one blow or press and the measured actions the discretiser made of each."""

    participant: str
    interface: str
    event_id: int
    samples: tuple[RawSample, ...]
    actions: tuple[tuple[MeasuredAction, ...], ...]
    """Per sample: its measured actions of this blow (the end marker not included)."""
    t_s: float
    """Time of the first sample on the prompts' clock."""
    label: str | None = None
    """The prompted command φi, or None when the blow started outside every prompt window."""
    prompt: int | None = None
    """Index of that prompt."""

    def __len__(self) -> int:
        return len(self.samples)

    def commands(self) -> list[str]:
        """The command label of every sample that carries one, in order (what the discretiser measured)."""
        return [a.action for acts in self.actions for a in acts if a.action]


class Place(NamedTuple):
    """Where one sample stands with respect to the blows."""

    event: int | None
    """The blow the sample belongs to, or None."""
    opened: bool = False
    """That blow opened at this sample."""
    ended: bool = False
    """That blow ended at this sample (its end marker came with it)."""
    closed: int | None = None
    """Another blow whose end marker came before this sample's own reading (e.g. an idle end fired by the clock)."""


class BlowBoundary:
    """Which blow a sample belongs to, from the measured actions the discretiser made of it.

    A blow opens at the first action with a new ``event_id`` and closes at its
    ``end`` marker; a sample whose actions only repeat the id of a closed blow
    (a reading between blows, or while waiting for neutral after a fault) is
    in no blow.
    """

    def __init__(self) -> None:
        self.open: int | None = None
        self._closed = 0

    def feed(self, actions: Sequence[MeasuredAction]) -> Place:
        event: int | None = None
        opened = ended = False
        closed: int | None = None
        for a in actions:
            if a.end:
                if self.open is not None and a.event_id == self.open:
                    if event is None:
                        closed = self.open
                    else:
                        ended = True
                    self._closed, self.open = self.open, None
                continue
            if a.event_id > 0 and a.event_id not in (self._closed, self.open):
                if self.open is not None:
                    closed = self.open  # a new id without the old one's end: the old blow is over
                self.open, opened = a.event_id, True
            if self.open is not None and a.event_id == self.open:
                event = self.open
        return Place(event, opened, ended, closed)


def segment(recording: Recording, discretiser: Discretiser) -> list[Blow]:
    """Every blow of the recording, in order, as the discretiser delimits them (unlabelled)."""
    boundary = BlowBoundary()
    blows: list[Blow] = []
    current: tuple[int, float, list[RawSample], list[tuple[MeasuredAction, ...]]] | None = None

    def close() -> None:
        if current is not None:
            eid, t0, samples, actions = current
            blows.append(Blow(recording.participant, recording.interface, eid, tuple(samples), tuple(actions), t0))

    for t_s, played in zip(recording.times_s, play(recording.samples, discretiser)):
        place = boundary.feed(played.actions)
        if place.closed is not None or place.opened:
            close()
            current = None
        if place.opened and place.event is not None:
            current = (place.event, t_s, [], [])
        if place.event is not None and current is not None:
            current[2].append(played.sample)
            current[3].append(tuple(a for a in played.actions if not a.end and a.event_id == place.event))
        if place.ended:
            close()
            current = None
    close()
    return blows


def label(blows: Iterable[Blow], prompts: Sequence[Prompt]) -> list[Blow]:
    """Each blow with the command of the prompt window its first sample falls in (None outside every window)."""
    ordered = sorted(prompts, key=lambda p: p.t_s)
    starts = [p.t_s for p in ordered]
    out = []
    for b in blows:
        k = bisect_right(starts, b.t_s) - 1
        p = ordered[k] if k >= 0 and b.t_s < ordered[k].end_s else None
        out.append(Blow(b.participant, b.interface, b.event_id, b.samples, b.actions, b.t_s, p and p.command, p and p.index))
    return out


def labelled_blows(recording: Recording, discretiser: Discretiser) -> list[Blow]:
    """The recording's blows, segmented and labelled (unlabelled ones included, with ``label`` None)."""
    return label(segment(recording, discretiser), recording.prompts)


@dataclass(frozen=True)
class BlowCounts:
    """How many blows one participant's recording gave: labelled ones per command, and the unlabelled."""

    participant: str
    per_command: dict[str, int]
    unlabelled: int

    @property
    def labelled(self) -> int:
        return sum(self.per_command.values())

    def line(self, labels: Sequence[str]) -> str:
        parts = ", ".join(f"{c} {self.per_command.get(c, 0)}" for c in labels)
        return f"{self.participant}: {self.labelled} labelled blows ({parts}); {self.unlabelled} unlabelled"


def count(participant: str, blows: Iterable[Blow]) -> BlowCounts:
    blows = list(blows)
    per = Counter(b.label for b in blows if b.label is not None)
    return BlowCounts(participant, dict(per), sum(1 for b in blows if b.label is None))


def recordings_blows(recordings: Iterable[Recording]) -> tuple[dict[str, list[Blow]], dict[str, str]]:
    """The segmented, labelled blows of each recording's participant, and every source file's sha256.

    Blows are delimited by the recording's own interface's discretiser with its
    default configuration (for the 2020 study's sip-and-puff: the study's bands).
    """
    from teleassist.plugins import load_interface

    blows: dict[str, list[Blow]] = {}
    files: dict[str, str] = {}
    for recording in recordings:
        blows[recording.participant] = labelled_blows(recording, load_interface(recording.interface).discretiser())
        files.update(recording.files)
    return blows, files
