"""Reader for the 2020 study's calibration recordings (CSV exports of ROS bags; fixture README section 5).

``<sid>/p_ui_given_a/`` is Phase 1: action graphics (``_action_prompt.csv``)
and the keys pressed (``_user_response.csv``, 1-4 = HP, HS, SP, SS). A prompt's
window runs to the next message on the prompt topic; its first response counts.

``<sid>/p_um_given_ui/`` is Phase 2: the prompted command
(``_command_prompt.csv``, each followed by a blank that closes its window) and
the labelled samples on ``/joy_sip_puff`` (``_joy_sip_puff.csv.gz``). The
study fitted from that stream: counted on it, the time-weighted fit
reproduces the study's models about three times closer than on
``/joy_sip_puff_before``. Blows are delimited by its ``input stopped`` rows.

Assumption: ``mode_switch_right_k`` / ``mode_switch_left_k`` show a switch
from mode k (1 = x, 2 = y, 3 = t). The true mapping of mode switches is the
same in every mode, so this only matters for a participant who answered a
switch prompt differently in different modes.
"""

from __future__ import annotations

import csv
import gzip
import hashlib
import io
from bisect import bisect_left
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from teleassist.model.errors import DataError
from teleassist.model.fitting import DistortionTrial, MappingTrial
from teleassist.model.vocabulary import SIP_AND_PUFF

ACTION_PROMPTS: dict[str, tuple[str, str]] = {
    "up": ("y", "move_p"),
    "down": ("y", "move_n"),
    "right": ("x", "move_p"),
    "left": ("x", "move_n"),
    "counterclockwise": ("t", "move_p"),
    "clockwise": ("t", "move_n"),
    **{f"mode_switch_right_{k}": (mode, "mode_r") for k, mode in enumerate("xyt", start=1)},
    **{f"mode_switch_left_{k}": (mode, "mode_l") for k, mode in enumerate("xyt", start=1)},
}
"""The study's action graphics as (mode, task action)."""

RESPONSE_KEYS = {"1": "Hard Puff", "2": "Hard Sip", "3": "Soft Puff", "4": "Soft Sip"}
"""Answer keys as numbered on the study's screen."""

TRAINING_MARKER = "hard_puff_training"
END_OF_BLOW = "input stopped"


@dataclass(frozen=True)
class CalibrationRecording:
    """Both phases of one participant's calibration, with the digests of the files read (for provenance)."""

    folder: Path
    internal: list[MappingTrial]
    distortion: list[DistortionTrial]
    files: dict[str, str] = field(default_factory=dict)
    """Relative path -> sha256 of each file read."""


def _rows(path: Path, files: dict[str, str], root: Path) -> Iterator[dict[str, str]]:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise DataError(f"{path}: cannot read the calibration file ({exc.strerror})") from None
    files[str(path.relative_to(root))] = hashlib.sha256(raw).hexdigest()
    text = gzip.decompress(raw).decode() if path.suffix == ".gz" else raw.decode()
    yield from csv.DictReader(io.StringIO(text))


def _value(row: dict[str, str], column: str, path: Path, line: int) -> str:
    """A field with the exporter's literal quotes removed; ``''`` is the empty string."""
    try:
        raw = row[column]
    except KeyError:
        raise DataError(f"{path}: no column {column!r}") from None
    if raw is None:
        raise DataError(f"{path}:{line}: missing value in column {column!r}")
    return "" if raw == "''" else raw.strip('"')


def _time(row: dict[str, str], path: Path, line: int) -> float:
    try:
        return float(row["rosbagTimestamp"])
    except (KeyError, TypeError, ValueError):
        raise DataError(f"{path}:{line}: rosbagTimestamp is not a number") from None


def _commands(path: Path, files: dict[str, str], root: Path) -> list[tuple[float, str, int]]:
    """(time, command, line number) of every row of a prompt or response file, in time order.

    An export is not guaranteed to be in time order (bags merged or re-indexed),
    and the prompt windows and the bisection of answers into them need it to be.
    """
    rows = [(_time(r, path, n + 2), _value(r, "command", path, n + 2), n + 2) for n, r in enumerate(_rows(path, files, root))]
    return sorted(rows, key=lambda row: (row[0], row[2]))


def _find(folder: Path, name: str) -> Path:
    for candidate in (folder / name, folder / f"{name}.gz"):
        if candidate.is_file():
            return candidate
    raise DataError(f"{folder}: missing {name} (plain or .gz)")


def read_internal_model_session(folder: Path, files: dict[str, str] | None = None, root: Path | None = None) -> list[MappingTrial]:
    """Phase 1 prompts and first answers from a ``p_ui_given_a`` folder."""
    files = {} if files is None else files
    root = root or folder
    prompt_path, response_path = _find(folder, "_action_prompt.csv"), _find(folder, "_user_response.csv")
    events, responses = _commands(prompt_path, files, root), _commands(response_path, files, root)
    response_times = [r[0] for r in responses]
    trials, block = [], 0
    for t, shown, line, end in _windows(events):
        if shown == TRAINING_MARKER:
            block += 1
            continue
        if shown not in ACTION_PROMPTS:
            raise DataError(f"{prompt_path}:{line}: unknown action graphic {shown!r}; expected one of {', '.join(ACTION_PROMPTS)}")
        lo, hi = bisect_left(response_times, t), bisect_left(response_times, end)
        mode, action = ACTION_PROMPTS[shown]
        window_end = None if end == float("inf") else end
        if lo == hi:
            trials.append(MappingTrial(mode, action, None, block, t_s=t, end_s=window_end))
            continue
        rt, key, rline = responses[lo]
        if key not in RESPONSE_KEYS:
            raise DataError(f"{response_path}:{rline}: unknown answer {key!r}; expected one of {', '.join(RESPONSE_KEYS)}")
        trials.append(MappingTrial(mode, action, RESPONSE_KEYS[key], block, rt - t, t_s=t, end_s=window_end))
    return trials


def read_distortion_session(folder: Path, files: dict[str, str] | None = None, root: Path | None = None) -> list[DistortionTrial]:
    """Phase 2 prompts with the labels, blow ids and |pressure| of the ``/joy_sip_puff`` samples in each window."""
    files = {} if files is None else files
    root = root or folder
    prompt_path, sample_path = _find(folder, "_command_prompt.csv"), _find(folder, "_joy_sip_puff.csv")
    prompts = _commands(prompt_path, files, root)
    samples: list[tuple[float, str, int, float]] = []
    blow = 0
    for n, r in enumerate(_rows(sample_path, files, root)):
        label = _value(r, "frame_id", sample_path, n + 2)
        try:
            pressure = abs(float(_value(r, "axes", sample_path, n + 2).strip("[]").split(",")[0]))
        except ValueError:
            raise DataError(f"{sample_path}:{n + 2}: axes is not a bracketed list of numbers") from None
        samples.append((_time(r, sample_path, n + 2), label, blow, pressure))
        if label == END_OF_BLOW:
            blow += 1
    samples.sort(key=lambda s: s[0])
    sample_times = [s[0] for s in samples]
    trials = []
    for t, asked, line, end in _windows(prompts):
        if asked not in SIP_AND_PUFF.actions:
            raise DataError(f"{prompt_path}:{line}: unknown command {asked!r}; expected one of {', '.join(SIP_AND_PUFF.actions)}")
        window = samples[bisect_left(sample_times, t) : bisect_left(sample_times, end)]
        trials.append(
            DistortionTrial(
                asked,
                tuple(s[1] for s in window),
                tuple(s[2] for s in window),
                tuple(s[3] for s in window),
                times=tuple(s[0] for s in window),
                t_s=t,
                end_s=None if end == float("inf") else end,
            )
        )
    return trials


def _windows(events: list[tuple[float, str, int]]) -> Iterator[tuple[float, str, int, float]]:
    """(time, shown, line, end) of every non-blank prompt; its window runs to the next message on the prompt topic."""
    for n, (t, shown, line) in enumerate(events):
        if shown:
            yield t, shown, line, events[n + 1][0] if n + 1 < len(events) else float("inf")


def read_calibration(folder: str | Path) -> CalibrationRecording:
    """Both phases from a participant's folder laid out as ``calibration/<sid>/`` of the fixture pack."""
    folder = Path(folder)
    internal_dir, distortion_dir = folder / "p_ui_given_a", folder / "p_um_given_ui"
    for d in (internal_dir, distortion_dir):
        if not d.is_dir():
            raise DataError(f"{folder}: missing folder {d.name}/ (expected p_ui_given_a/ and p_um_given_ui/)")
    files: dict[str, str] = {}
    internal = read_internal_model_session(internal_dir, files, folder)
    distortion = read_distortion_session(distortion_dir, files, folder)
    return CalibrationRecording(folder, internal, distortion, files)
