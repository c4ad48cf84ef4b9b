"""The 2020 study's phase-2 calibration as a raw recording for interface-level intent inference.

Each ``<sid>/p_um_given_ui/`` folder gives the raw ``/joy`` stream (as
sip-and-puff samples, with their receive times) and the prompted commands
with their windows, both on the bag's clock (fixture README §5).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from teleassist.model.errors import DataError
from teleassist.model.intent.blows import Blow, Prompt, Recording, labelled_blows
from teleassist.plugins import argallab2020_samples
from teleassist.studies.argallab2020.calibration import read_distortion_session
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
    pairs = list(argallab2020_samples(folder, instance=instance))
    return Recording(
        participant=participant,
        interface="sip_and_puff",
        samples=tuple(s for _, s in pairs),
        times_s=tuple(t for t, _ in pairs),
        prompts=prompts,
        files=files,
    )


def calibration_blows(calibration: Path, chosen: list[str] | None = None) -> tuple[dict[str, list[Blow]], dict[str, str]]:
    """The segmented, labelled blows of each participant (default: every one with a raw recording), and every source file's sha256.

    Blows are delimited by the real sip-and-puff discretiser with its default
    configuration, which is the study's bands.
    """
    from teleassist.plugins import load_interface

    have = participants(calibration)
    chosen = chosen or have
    missing = [p for p in chosen if p not in have]
    if missing:
        raise DataError(f"{calibration}: no raw phase-2 recording for participant {missing[0]!r}; have {', '.join(have) or 'none'}")
    plugin = load_interface("sip_and_puff")
    blows: dict[str, list[Blow]] = {}
    files: dict[str, str] = {}
    for p in chosen:
        recording = read_phase2(calibration, p)
        blows[p] = labelled_blows(recording, plugin.discretiser())
        files.update(recording.files)
    return blows, files
