"""Replay the study's raw calibration recordings through a discretiser and compare with the labels it logged.

Two logged streams are compared (fixture README §3, §5):

- ``after`` (``/joy_sip_puff``): the label the teleoperation node acted on.
  Each row carries its sample's pressure, so it pairs with exactly one raw
  ``/joy`` message: the first unpaired one with that pressure received within
  50 ms before it. The study labelled a release message by its pressure
  (``Zero Band``) and then logged ``input stopped``; both rows pair with it,
  and compare with our band label and our end-of-blow marker.
- ``before`` (``/joy_sip_puff_before``): the mapping node's label. It carries
  no pressure, so rows pair with raw messages first-in first-out by receive
  time, as the node's callback queue consumed them (a raw message more than
  10 ms older than the row is taken as never labelled).

Unpaired logged rows count as disagreements. A mismatch whose logged label
equals our label of the neighbouring raw message is flagged as a pairing
slip (a message missing from one of the recorded streams), not a threshold
difference.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import msgspec

from teleassist.studies.argallab2020.raw import JoyRow, LabelRow, read_joy, read_labels, recording

AFTER_WINDOW_S = 0.05
BEFORE_WINDOW_S = 0.01
_REORDER_S = 0.002  # rosbag receive times of two topics may swap by this much


@dataclass(frozen=True)
class Mismatch:
    t_s: float
    logged: str
    ours: str
    pressure: float | None
    slip: bool
    """True when the logged label is our label of the neighbouring raw message."""


@dataclass(frozen=True)
class StreamAgreement:
    stream: str
    logged: int
    paired: int
    agreed: int
    mismatches: tuple[Mismatch, ...] = field(default=())

    @property
    def percent(self) -> float:
        return 100.0 * self.agreed / self.logged if self.logged else 100.0

    @property
    def slips(self) -> int:
        return sum(m.slip for m in self.mismatches)


@dataclass(frozen=True)
class SubjectAgreement:
    subject: str
    raw: int
    after: StreamAgreement
    before: StreamAgreement
    recording_gaps: int
    """Rows by which the recorded before-stream and the after-stream's band labels differ as sequences (messages missing from one recording)."""
    on_boundary: int
    """Raw samples whose |pressure| lies exactly on a band edge (where the inclusive/exclusive choice would matter)."""


def _released(row: JoyRow) -> bool:
    return not any(row.buttons)


def _pair_after(joy: list[JoyRow], logged: list[LabelRow]) -> list[int | None]:
    out: list[int | None] = []
    k = 0
    for row in logged:
        stopped = row.label == "input stopped"
        match = None
        j = k
        while j < len(joy) and joy[j].t_s <= row.t_s + _REORDER_S:
            if joy[j].t_s >= row.t_s - AFTER_WINDOW_S and (_released(joy[j]) if stopped else joy[j].pressure == row.pressure):
                match = j
                break
            j += 1
        if match is not None:
            # a release message also owns the ``input stopped`` row that follows its band row
            k = match if _released(joy[match]) and not stopped else match + 1
        out.append(match)
    return out


def _pair_before(joy: list[JoyRow], logged: list[LabelRow]) -> list[int | None]:
    out: list[int | None] = []
    k = 0
    for row in logged:
        while k < len(joy) and joy[k].t_s < row.t_s - BEFORE_WINDOW_S:
            k += 1
        if k < len(joy) and joy[k].t_s <= row.t_s + _REORDER_S:
            out.append(k)
            k += 1
        else:
            out.append(None)
    return out


def _compare(stream: str, logged: list[LabelRow], pairs: list[int | None], bands: list[str], ends: list[str | None]) -> StreamAgreement:
    def ours(row: LabelRow, j: int) -> str:
        if not 0 <= j < len(bands):
            return ""
        return (ends[j] or "") if row.label == "input stopped" else bands[j]

    agreed = paired = 0
    mismatches = []
    for row, j in zip(logged, pairs):
        if j is None:
            mismatches.append(Mismatch(row.t_s, row.label, "", row.pressure, slip=False))
            continue
        paired += 1
        label = ours(row, j)
        if label == row.label:
            agreed += 1
        else:
            mismatches.append(Mismatch(row.t_s, row.label, label, row.pressure, slip=row.label in (ours(row, j - 1), ours(row, j + 1))))
    return StreamAgreement(stream, len(logged), paired, agreed, tuple(mismatches))


def _sequence_gaps(a: list[str], b: list[str], *, look: int = 4, agree: int = 8) -> int:
    """Rows to skip in either sequence so that they agree: a linear-time diff for sequences that differ by a few dropped rows."""
    i = j = gaps = 0
    while i < len(a) and j < len(b):
        if a[i] == b[j]:
            i, j = i + 1, j + 1
            continue
        # the smallest skip after which the next `agree` labels line up again
        skip = next(
            (
                (da, db)
                for n in range(1, 2 * look + 1)
                for da in range(n + 1)
                if (db := n - da) <= look and da <= look and a[i + da : i + da + agree] == b[j + db : j + db + agree]
            ),
            (1, 1),
        )
        gaps += max(skip)
        i, j = i + skip[0], j + skip[1]
    return gaps + (len(a) - i) + (len(b) - j)


def subject_agreement(
    pack: Path, subject: str, *, config: msgspec.Struct | dict | None = None, interface: str = "sip_and_puff"
) -> SubjectAgreement:
    """Play one subject's raw recording through ``interface``'s discretiser (the study's thresholds by default) and compare."""
    from teleassist.plugins import load_interface, play
    from teleassist.studies.argallab2020.plugin import Argallab2020Calibration

    plugin = load_interface(interface)
    disc = plugin.discretiser(config=plugin.config(config))
    played = list(play(Argallab2020Calibration(pack, subject).samples(), disc))
    return labels_agreement(pack, subject, [p.label for p in played], [p.end_label for p in played], config=config, interface=interface)


def labels_agreement(
    pack: Path,
    subject: str,
    bands: list[str],
    ends: list[str | None],
    *,
    config: msgspec.Struct | dict | None = None,
    interface: str = "sip_and_puff",
) -> SubjectAgreement:
    """Compare labels made elsewhere (e.g. by the live adapter over the bus) with the study's: ``bands[i]`` and ``ends[i]`` for raw message i."""
    from teleassist.plugins import load_interface

    plugin = load_interface(interface)
    folder = recording(pack, subject)
    joy = read_joy(folder)
    if len(bands) != len(joy) or len(ends) != len(joy):
        raise ValueError(f"subject {subject}: {len(bands)} labels for {len(joy)} raw messages")
    after = read_labels(folder, before=False)
    before = read_labels(folder, before=True)
    gaps = _sequence_gaps([r.label for r in before], [r.label for r in after if r.label != "input stopped"])
    sip, puff, _ = plugin.config(config).normalised()  # type: ignore[attr-defined]
    edges = {e for t in (sip, puff) for e in (t.deadband, t.soft, t.hard)}
    on_boundary = sum(abs(r.pressure) in edges for r in joy)
    return SubjectAgreement(
        subject,
        len(joy),
        recording_gaps=gaps,
        on_boundary=on_boundary,
        after=_compare("after", after, _pair_after(joy, after), bands, ends),
        before=_compare("before", before, _pair_before(joy, before), bands, ends),
    )
