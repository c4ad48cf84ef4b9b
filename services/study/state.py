"""Protocol state on disk: one small JSON file per participant, written atomically, and an append-only calibration journal.

``<state_dir>/<participant>.json`` holds where the session is (stage, queue,
block, trial slot, submissions seen). It is rewritten after every change
through a temporary file, fsync and rename (``teleassist.lake.write_atomic``),
so a crash leaves the old or the new file, never half of one.
``<participant>.calibration.jsonl`` gets one line per closed calibration
prompt (its answer, or every labelled sample of its window), fsynced before
the state that depends on it is written; a torn last line from a crash is
ignored when reading. Together they let a session resume where it stopped.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

import msgspec

from teleassist.errors import TeleassistError
from teleassist.lake.layout import write_atomic
from teleassist.services.study.plan import Block

STATE_FORMAT = "teleassist.study_state"
STATE_VERSION = 1

Stage = Literal["created", "phase1", "phase1_done", "phase2", "review", "evaluation", "tlx", "tlx_weights", "post", "done"]


class StateError(TeleassistError):
    """A state file that cannot be read back; the message names it."""


class Prompt(msgspec.Struct, kw_only=True):
    """A calibration prompt waiting to be shown (or shown now)."""

    prompt_id: int
    phase: int
    block: int
    target: str
    mode: str = ""
    window_s: float
    requeues: int = 0
    """How often this prompt was asked again because it went unanswered."""


class OpenPrompt(msgspec.Struct, kw_only=True):
    prompt: Prompt
    shown_ns: int
    closes_ns: int


class TrialRun(msgspec.Struct, kw_only=True):
    """The trial the simulator was asked to run."""

    trial_id: str
    block: int
    slot: int
    sent_ns: int
    confirmed: bool = False
    stop_sent: bool = False
    rerun: bool = False
    """Stopped by the experimenter to be run again: its end is recorded but the slot repeats."""


class TrialResult(msgspec.Struct, kw_only=True):
    trial_id: str
    block: int
    slot: int
    condition: str
    success: bool
    time_s: float
    final_distance: float
    mode_switches: int
    discarded: bool = False


class FitChoice(msgspec.Struct, kw_only=True):
    counting: str = "time-weighted"
    deadband: str = "merge"
    smoothing: float = 0.01


class SessionState(msgspec.Struct, kw_only=True, forbid_unknown_fields=True):
    """Everything needed to resume one participant's session."""

    format: str = STATE_FORMAT
    format_version: int = STATE_VERSION
    participant: str
    interface: str
    instance: str
    index: int
    """Order in which the participant was created (drives counterbalancing and the trial seed)."""
    keyboard: bool = True
    """The participant page's keys drive the interface (no device attached)."""
    notes: str = ""
    created_ns: int = 0
    stage: Stage = "created"
    paused: bool = False
    next_prompt_id: int = 0
    phase1_attempt: int = 0
    queue: list[Prompt] = []
    open: OpenPrompt | None = None
    wait_until_ns: int = 0
    phase1_max_l2: float | None = None
    phase1_worst: str = ""
    fit: FitChoice = msgspec.field(default_factory=FitChoice)
    model_ref: str = ""
    block_order: list[str] = []
    blocks: list[Block] = []
    block: int = 0
    slot: int = 0
    block_running: bool = False
    running: TrialRun | None = None
    trial_runs: int = 0
    stalled: str = ""
    results: list[TrialResult] = []
    submitted: list[str] = []
    """Questionnaires done, e.g. ``nasa_tlx:0``, ``ranking``, ``likert``."""
    nonces: list[str] = []
    """Recent submission ids, so a replayed or double-clicked submission is refused."""
    cue: str = "off"
    resumes: int = 0
    prior: bool = False
    """Phase 2 runs with the population prior and the stopping rule (the fitted model is a partial calibration)."""
    phase2_stopped: bool = False
    """The experimenter ended phase 2 with the prior: no more prompts from the stopping rule."""
    adaptation_frozen: bool = False
    """The experimenter froze the online adaptation of the participant's model."""


class JournalEntry(msgspec.Struct, kw_only=True):
    """One closed calibration prompt."""

    prompt: Prompt
    attempt: int = 0
    shown_ns: int
    closed_ns: int
    response: str | None = None
    """Phase 1: the answer (None: no answer in time)."""
    rt_s: float | None = None
    labels: list[str] = []
    """Phase 2: the measured label of every sample in the window."""
    events: list[int] = []
    magnitudes: list[float] = []


_state_decoder = msgspec.json.Decoder(SessionState)
_entry_decoder = msgspec.json.Decoder(JournalEntry)
_encoder = msgspec.json.Encoder()


class StateStore:
    """The state folder: ``<participant>.json`` and ``<participant>.calibration.jsonl`` per participant."""

    def __init__(self, root: str | Path) -> None:
        self.root = Path(root)

    def state_path(self, participant: str) -> Path:
        return self.root / f"{participant}.json"

    def journal_path(self, participant: str) -> Path:
        return self.root / f"{participant}.calibration.jsonl"

    def participants(self) -> list[str]:
        if not self.root.is_dir():
            return []
        return sorted(p.name[:-5] for p in self.root.iterdir() if p.name.endswith(".json") and not p.name.startswith("."))

    def exists(self, participant: str) -> bool:
        return self.state_path(participant).is_file()

    def load(self, participant: str) -> SessionState:
        path = self.state_path(participant)
        try:
            state = _state_decoder.decode(path.read_bytes())
        except FileNotFoundError:
            raise StateError(f"no study state for participant {participant!r} in {self.root}") from None
        except (msgspec.DecodeError, msgspec.ValidationError) as exc:
            raise StateError(f"{path}: not a readable study state: {exc}") from None
        if state.format != STATE_FORMAT or state.format_version > STATE_VERSION or state.participant != participant:
            raise StateError(f"{path}: not a study state of version <= {STATE_VERSION} for {participant!r}")
        return state

    def save(self, state: SessionState) -> None:
        data = _encoder.encode(state)
        write_atomic(self.state_path(state.participant), lambda tmp: tmp.write_bytes(data))

    def append(self, participant: str, entry: JournalEntry) -> None:
        self.root.mkdir(parents=True, exist_ok=True)
        with open(self.journal_path(participant), "a+b") as f:
            if f.tell() > 0:  # a torn last line must not swallow this one
                f.seek(-1, os.SEEK_END)
                if f.read(1) != b"\n":
                    f.write(b"\n")
            f.write(_encoder.encode(entry) + b"\n")
            f.flush()
            os.fsync(f.fileno())

    def journal(self, participant: str) -> list[JournalEntry]:
        """Every closed prompt in order; a torn or damaged line (a crash mid-write) is skipped."""
        try:
            lines = self.journal_path(participant).read_bytes().splitlines()
        except FileNotFoundError:
            return []
        out = []
        for line in lines:
            try:
                out.append(_entry_decoder.decode(line))
            except (msgspec.DecodeError, msgspec.ValidationError):
                continue
        return out
