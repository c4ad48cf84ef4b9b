"""Readers for the raw sip-and-puff streams of the 2020 study's phase-2 calibration recordings.

``calibration/<sid>/p_um_given_ui/`` holds CSV exports of one ROS bag
(fixture README §5): ``_joy.csv.gz`` is the device's raw ``/joy`` stream,
``_joy_sip_puff_before.csv.gz`` the label the study's mapping node gave each
sample, and ``_joy_sip_puff.csv.gz`` the label the teleoperation node acted on,
with the sample's pressure and the ``input stopped`` end-of-blow events.
String fields carry literal double quotes, which are stripped here.
"""

from __future__ import annotations

import csv
import gzip
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

PHASE2 = "p_um_given_ui"


@dataclass(frozen=True)
class JoyRow:
    """One raw ``/joy`` message: receive time (s since the bag's first message), pressure, buttons."""

    t_s: float
    stamp_ns: int
    """The message's header stamp (UNIX epoch, ns)."""
    pressure: float
    buttons: tuple[int, ...]


@dataclass(frozen=True)
class LabelRow:
    """One logged label; ``pressure`` is None in the before-stream, which does not carry it."""

    t_s: float
    label: str
    pressure: float | None


def _rows(path: Path) -> Iterator[dict[str, str]]:
    with gzip.open(path, "rt", newline="") if path.suffix == ".gz" else open(path, newline="") as f:
        yield from csv.DictReader(f)


def _list(text: str) -> list[str]:
    inner = text.strip().strip('"').strip("[]")
    return [x.strip() for x in inner.split(",") if x.strip()]


def _label(text: str) -> str:
    return text.strip().strip('"').strip("'")


def recording(pack: Path, subject: str) -> Path:
    """The phase-2 folder of one subject; FileNotFoundError names what is missing."""
    folder = pack / "calibration" / subject / PHASE2
    if not (folder / "_joy.csv.gz").is_file():
        raise FileNotFoundError(f"no raw calibration recording for subject {subject!r}: {folder / '_joy.csv.gz'} is missing")
    return folder


def subjects(pack: Path) -> list[str]:
    """Subjects with a raw phase-2 recording in the pack."""
    root = pack / "calibration"
    return sorted(p.name for p in root.iterdir() if (p / PHASE2 / "_joy.csv.gz").is_file()) if root.is_dir() else []


def read_joy(folder: Path) -> list[JoyRow]:
    """The raw ``/joy`` stream: ``axes`` is ``[p, p]``, buttons ``[puff side, sip side, 0 × 6]``."""
    return [
        JoyRow(
            float(r["rosbagTimestamp"]),
            int(r["secs"]) * 1_000_000_000 + int(r["nsecs"]),
            float(_list(r["axes"])[0]),
            tuple(int(b) for b in _list(r["buttons"])),
        )
        for r in _rows(folder / "_joy.csv.gz")
    ]


def read_labels(folder: Path, *, before: bool) -> list[LabelRow]:
    """The study's labels: the mapping node's (``before=True``) or the acted-on stream with pressures."""
    name = "_joy_sip_puff_before.csv.gz" if before else "_joy_sip_puff.csv.gz"
    out = []
    for r in _rows(folder / name):
        axes = _list(r["axes"])
        out.append(LabelRow(float(r["rosbagTimestamp"]), _label(r["frame_id"]), None if before else float(axes[0])))
    return out
