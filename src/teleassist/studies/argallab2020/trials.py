"""Reader for the 2020 study's per-trial CSV logs (fixture README sections 1-3).

A log is a time-ordered outer merge of ROS topics, one message per row. The
functions here find the logs of a folder, read one into a polars frame of
strings, and pair every logged inference event with what it was computed from:

- φm is the measured label of the ``/joy_sip_puff_before`` row the inference
  answers. Rows pair by order of arrival (first in, first out): a handful of
  before-rows are recorded after the inference row they caused, so "the
  latest before-row" would be wrong for them. A pending before-row older than
  ``pair_window`` when an inference arrives is left unanswered.
- the mode is the latest ``/robot_state`` mode at the inference row: the
  study's service read the mode when it was called, a few ms after the
  sample; 255 of the fixtures' inference events fall right after a mode
  switch, and all of them match with this mode and not with the mode at the
  before-row.

Command before-rows that never get an inference event are reported too. In the
fixtures they are samples after the robot reached the goal (the service
returned no command and logged nothing) and samples in the last few ms of a
trial, cut off by the end marker.
"""

from __future__ import annotations

import re
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import polars as pl

from teleassist.model.errors import DataError
from teleassist.model.vocabulary import SIP_AND_PUFF

CONDITION_POLICY = {"no": "none", "filter": "filter", "corrective": "corrective"}
"""The study's condition names and the assistance policies that reproduce them."""

NAME = re.compile(
    r"^(?P<subject>[A-Za-z0-9.-]+)_(?P<condition>no|filter|corrective)_assistance_(?P<block>\d+)_(?P<trial>\d+)\.csv(?:\.gz)?$"
)

BASE_COLUMNS = (
    "time",
    "robot_continuous_position",
    "robot_continuous_orientation",
    "robot_linear_velocity",
    "robot_angular_velocity",
    "robot_discrete_state",
    "discrete_location",
    "discrete_orientation",
    "robot_state_mode",
    "sip_puff_frame_id",
    "sip_puff_axes",
    "sip_puff_buttons",
    "mode_frame_id",
    "mode",
    "trial_marker",
    "sip_puff_before_frame_id",
    "user_vel",
)
INFERENCE_COLUMNS = ("optimal_a", "u_intended", "normalized_h", "u_corrected", "is_corrected_or_filtered", "is_u_intended_equals_um")
NO_COMMAND = "Zero Band"
"""The study's label for "no command", also its ``u_corrected`` for a filtered sample."""
BUTTON_ORDER = ("Hard Puff", "Soft Puff", "Soft Sip", "Hard Sip")
"""The one-hot order of ``sip_puff_buttons``; not the canonical HP, HS, SP, SS."""
DEFAULT_PAIR_WINDOW = 0.25
"""Seconds a measured sample may wait for its inference event (the fixtures' longest wait is 43 ms)."""


@dataclass(frozen=True)
class TrialFile:
    """A trial log and what its file name says."""

    path: Path
    subject: str
    condition: str
    """``no``, ``filter`` or ``corrective``."""
    block: int
    trial: int
    """The trial-configuration index."""

    @property
    def policy(self) -> str:
        return CONDITION_POLICY[self.condition]

    @property
    def assisted(self) -> bool:
        return self.condition != "no"

    @classmethod
    def parse(cls, path: Path) -> TrialFile | None:
        """The file's fields, or None when the name is not ``<subject>_<condition>_assistance_<block>_<trial>.csv[.gz]``."""
        m = NAME.match(path.name)
        if not m:
            return None
        return cls(path, m["subject"], m["condition"], int(m["block"]), int(m["trial"]))


def button_label(buttons: str) -> str | None:
    """The command of a ``sip_puff_buttons`` cell, e.g. ``"[0, 1, 0, 0]"`` is Soft Puff; None when no button is set."""
    try:
        bits = [int(b) for b in buttons.strip("[]").split(",")]
    except ValueError:
        raise DataError(f"sip_puff_buttons {buttons!r} is not a bracketed list of 0/1") from None
    if len(bits) != len(BUTTON_ORDER) or sum(bits) > 1 or any(b not in (0, 1) for b in bits):
        raise DataError(f"sip_puff_buttons {buttons!r} is not a one-hot list of {len(BUTTON_ORDER)}")
    return BUTTON_ORDER[bits.index(1)] if 1 in bits else None


def find_trials(root: str | Path) -> dict[str, list[TrialFile]]:
    """The trial logs under ``root/<subject>/``, by subject, sorted by condition, block and trial."""
    root = Path(root)
    if not root.is_dir():
        raise DataError(f"{root}: not a folder of trial logs")
    found: dict[str, list[TrialFile]] = {}
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        trials = [t for t in (TrialFile.parse(p) for p in sorted(folder.iterdir()) if p.is_file()) if t and t.subject == folder.name]
        if trials:
            found[folder.name] = sorted(trials, key=lambda t: (t.condition, t.block, t.trial))
    return found


def read_trial(path: str | Path) -> pl.DataFrame:
    """One log as a frame of strings (empty cells are null), its columns checked against the format."""
    path = Path(path)
    try:
        frame = pl.read_csv(path, infer_schema=False)
    except (OSError, pl.exceptions.PolarsError) as exc:
        raise DataError(f"{path}: cannot read the trial log ({exc})") from None
    expected = BASE_COLUMNS + (INFERENCE_COLUMNS if set(INFERENCE_COLUMNS) & set(frame.columns) else ())
    missing = [c for c in expected if c not in frame.columns]
    if missing:
        raise DataError(f"{path}: missing column {missing[0]!r} (a study trial log has {len(expected)} columns)")
    return frame


@dataclass(frozen=True)
class Unanswered:
    """A measured command that no inference event answered."""

    time: float
    label: str
    location: str
    """The robot's waypoint label when the sample was given up on (at the end of the log, the final one)."""
    cut_off: bool
    """True when the end marker came before any output for it: the trial ended while it was in flight."""


@dataclass(frozen=True)
class LoggedInferences:
    """Every inference event of one assisted trial, with the measured label and mode it was computed from."""

    trial: TrialFile
    time: np.ndarray
    mode: list[str]
    optimal_action: list[str]
    measured: list[str]
    """"" when no pending before-row could be paired with the event."""
    u_intended: list[str]
    normalized_h: np.ndarray
    u_corrected: list[str]
    corrected_or_filtered: np.ndarray
    unanswered: list[Unanswered]
    measured_row: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """Row number in the log of the before-row each event was paired with (-1 when unpaired); the importer links events to samples by it."""
    row: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    """Row number in the log of each inference event."""

    def __len__(self) -> int:
        return len(self.mode)


def logged_inferences(trial: TrialFile, *, pair_window: float = DEFAULT_PAIR_WINDOW, frame: pl.DataFrame | None = None) -> LoggedInferences:
    """Pair the inference events of an assisted trial with their measured labels and modes (see the module docstring).

    ``frame`` is the log as :func:`read_trial` returned it, when the caller has read it already.
    """
    frame = read_trial(trial.path) if frame is None else frame
    if "optimal_a" not in frame.columns:
        raise DataError(f"{trial.path}: no inference columns: a {trial.condition!r} trial log should have them")
    commands = set(SIP_AND_PUFF.actions)
    try:
        rows = (
            frame.with_row_index("_row")
            .select(
                "_row",
                pl.col("time").cast(pl.Float64),
                "robot_state_mode",
                "discrete_location",
                "sip_puff_before_frame_id",
                "sip_puff_frame_id",
                *INFERENCE_COLUMNS[:5],
            )
            .filter(
                pl.col("robot_state_mode").is_not_null()
                | pl.col("sip_puff_before_frame_id").is_in(commands)
                | pl.col("optimal_a").is_not_null()
                | pl.col("sip_puff_frame_id").is_not_null()
            )
            .rows()
        )
    except pl.exceptions.PolarsError as exc:
        raise DataError(f"{trial.path}: column 'time' is not numeric ({exc})") from None
    times, modes, actions, measured, intended, entropy, corrected, flags = [], [], [], [], [], [], [], []
    unanswered: list[Unanswered] = []
    pending: deque[tuple[float, str, int]] = deque()
    measured_rows, event_rows = [], []
    mode = location = ""
    last_output = -float("inf")
    for n, t, state_mode, loc, before, after, optimal, u_int, h, u_corr, flag in rows:
        if state_mode is not None:
            mode, location = state_mode, loc or location
        if before in commands:
            pending.append((t, before, n))
        if after is not None:
            last_output = t
        if optimal is None:
            continue
        while pending and t - pending[0][0] > pair_window:
            p = pending.popleft()
            unanswered.append(Unanswered(p[0], p[1], location, False))
        times.append(t)
        modes.append(mode)
        actions.append(optimal)
        paired = pending.popleft() if pending else None
        measured.append(paired[1] if paired else "")
        measured_rows.append(paired[2] if paired else -1)
        event_rows.append(n)
        intended.append(u_int)
        try:
            entropy.append(float(h))
        except (TypeError, ValueError):
            raise DataError(f"{trial.path}: normalized_h {h!r} at time {t} is not a number") from None
        corrected.append(u_corr)
        if flag not in ("True", "False"):
            raise DataError(f"{trial.path}: is_corrected_or_filtered {flag!r} at time {t} is not True or False")
        flags.append(flag == "True")
    unanswered += [Unanswered(p[0], p[1], location, p[0] > last_output) for p in pending]
    return LoggedInferences(
        trial,
        np.array(times),
        modes,
        actions,
        measured,
        intended,
        np.array(entropy),
        corrected,
        np.array(flags, dtype=bool),
        unanswered,
        measured_row=np.array(measured_rows, dtype=np.int64),
        row=np.array(event_rows, dtype=np.int64),
    )


def iter_logged_inferences(trials: list[TrialFile], *, pair_window: float = DEFAULT_PAIR_WINDOW) -> Iterator[LoggedInferences]:
    """:func:`logged_inferences` of every assisted trial in ``trials``."""
    for trial in trials:
        if trial.assisted:
            yield logged_inferences(trial, pair_window=pair_window)
