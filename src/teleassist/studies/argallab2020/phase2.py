"""The 2020 study's phase-2 calibration as a raw recording for interface-level intent inference.

Each ``<sid>/p_um_given_ui/`` folder gives the raw ``/joy`` stream (as
sip-and-puff samples, with their receive times) and the prompted commands
with their windows, both on the bag's clock (fixture README §5).
"""

from __future__ import annotations

import hashlib
from collections.abc import Sequence
from pathlib import Path

from teleassist.model.errors import DataError
from teleassist.model.intent.blows import Blow, Prompt, Recording, recordings_blows
from teleassist.studies.argallab2020.calibration import read_distortion_session
from teleassist.studies.argallab2020.plugin import timed_samples
from teleassist.studies.argallab2020.raw import PHASE2

RAW_FILE = "_joy.csv.gz"


def participants(calibration: Path) -> list[str]:
    """The participants of a calibration folder laid out as ``<sid>/p_um_given_ui/`` with a raw stream."""
    if not calibration.is_dir():
        raise DataError(f"{calibration}: no such calibration folder")
    return sorted(p.name for p in calibration.iterdir() if (p / PHASE2 / RAW_FILE).is_file())


def read_phase2(calibration: Path, participant: str, *, instance: str = "sip_and_puff") -> Recording:
    """One participant's raw phase-2 stream and prompts from ``calibration/<participant>/p_um_given_ui/``."""
    folder = calibration / participant / PHASE2
    raw = folder / RAW_FILE
    if not raw.is_file():
        raise DataError(f"{calibration}: participant {participant!r} has no raw phase-2 recording ({raw} is missing)")
    files: dict[str, str] = {}
    trials = read_distortion_session(folder, files, calibration)
    files[str(raw.relative_to(calibration))] = hashlib.sha256(raw.read_bytes()).hexdigest()
    prompts = tuple(
        Prompt(t.intended, float(t.t_s), float("inf") if t.end_s is None else float(t.end_s), n)
        for n, t in enumerate(trials)
        if t.t_s is not None
    )
    pairs = list(timed_samples(folder, instance=instance))
    return Recording(
        participant=participant,
        interface="sip_and_puff",
        samples=tuple(s for _, s in pairs),
        times_s=tuple(t for t, _ in pairs),
        prompts=prompts,
        files=files,
    )


def read_raw_calibration(calibration: Path, chosen: Sequence[str] | None = None) -> list[Recording]:
    """The raw phase-2 recording of each participant of ``calibration`` (default: every one with a raw stream)."""
    have = participants(calibration)
    missing = [p for p in chosen or () if p not in have]
    if missing:
        raise DataError(f"{calibration}: no raw phase-2 recording for participant {missing[0]!r}; have {', '.join(have) or 'none'}")
    return [read_phase2(calibration, p) for p in chosen or have]


def calibration_blows(calibration: Path, chosen: Sequence[str] | None = None) -> tuple[dict[str, list[Blow]], dict[str, str]]:
    """The segmented, labelled blows of each participant and every source file's sha256 (see :func:`~teleassist.model.intent.blows.recordings_blows`)."""
    return recordings_blows(read_raw_calibration(calibration, chosen))
