"""Import the 2020 study's logs into the lake, under the same streams and message types as a live session.

``SRC`` is laid out like the fixture pack: ``trials/<subject>/*.csv[.gz]``
and, where present, ``models/<subject>.json``, ``calibration/<subject>/``
and ``trial_configs/<idx>.json``. A missing part is reported and skipped.
Each subject becomes one session, ``argallab2020-<subject>``, holding:

- ``session``: a start and an end :class:`SessionEvent` (protocol
  ``argallab-2020``; the block order was not recorded, so it is empty);
- ``calibration``: every phase-1 and phase-2 prompt (show and end of window)
  and response from the calibration recordings;
- ``model``: a :class:`UserModelAnnouncement` of the fitted model;
- per trial: an :class:`AssistanceControl` with the trial's policy, the
  :class:`TrialEvent` markers (``start``; ``success`` or ``timeout``;
  ``end`` with the outcome) carrying participant, condition, block and trial
  from the file name and the trial configuration as JSON; the robot states;
  one :class:`MeasuredAction` per measured label (with its blow id), and an
  ``input stopped`` one with ``end=True`` at the end of each blow; one
  :class:`SipPuffSample` per measured sample whose pressure is known; one
  :class:`InferenceResult` and one :class:`AssistanceDecision` per logged
  inference event; one :class:`RobotCommand` per label the robot acted on.

How the rows of a log become linked messages (fixture README §3):
inference events pair with measured labels as :func:`logged_inferences`
pairs them; the label the robot acted on (the after-row, which carries the
pressure) pairs first-in first-out with the measured label it descends from,
within :data:`COMMAND_WINDOW_S`, skipping at most
:data:`COMMAND_LOOKAHEAD` - 1 measured labels whose output was never
recorded. A paired chain shares ``origin_ns`` (the measured label's time) and
``event_id``, exactly as a live pipeline's messages descend from one raw
sample; what does not pair keeps ``origin_ns = 0`` and is counted in the
report. The raw samples are reconstructed: the pressure is the logged one,
the time is the measured label's, and ``buttons`` is empty because the trial
logs do not record the device's buttons (a discretiser then ends a blow at
the Zero Band, as for any source without release events).

Wall clock (the logs only have seconds since each trial's start marker, and
the calibration bags seconds since their first message): every session
starts at :data:`EPOCH_NS` (2020-03-01T00:00:00Z, during the study, the
same for every subject so that an import does not depend on which subjects
are imported together). The session start is at the epoch, phase-1
calibration 1 s later on its own clock, phase 2 :data:`GAP_NS` after the
last phase-1 message, the model announcement :data:`GAP_NS` after that,
then the trials back to back with :data:`GAP_NS` between the end of one and
the start of the next, in the order block 0 then block 1, conditions none,
filter, corrective, trial index ascending (the real order was not recorded).
A message's time is its segment's base plus its logged offset, rounded to the
nanosecond; ``recv_ns`` equals ``t_ns``. Sequence numbers count from 0 per
key expression with no gaps, and ``boot_ns`` is the epoch, so the lake tools
see one publisher incarnation per key.

The import is deterministic, so it is idempotent: a session already in the
lake is refused unless ``replace`` (same file names are atomically replaced
and stale parts removed) or ``skip_existing`` is given.
"""

from __future__ import annotations

import itertools
import math
import os
from collections import Counter, deque
from collections.abc import Iterable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import msgspec
import polars as pl

from teleassist import __version__
from teleassist.errors import ConfigError, TeleassistError
from teleassist.lake import layout
from teleassist.model.assistance import PAPER_CONDITIONS
from teleassist.model.errors import DataError
from teleassist.model.vocabulary import SIP_AND_PUFF
from teleassist.schemas import (
    AssistanceControl,
    AssistanceDecision,
    CalibrationPrompt,
    CalibrationResponse,
    Header,
    InferenceResult,
    MeasuredAction,
    RobotCommand,
    RobotState,
    SessionEvent,
    SipPuffSample,
    Stream,
    TrialEvent,
    UserModelAnnouncement,
    keys,
    stream_of,
)
from teleassist.studies.argallab2020.trial_configs import StudyTrialConfig, load_trial_config
from teleassist.studies.argallab2020.trials import (
    CONDITION_POLICY,
    NO_COMMAND,
    LoggedInferences,
    TrialFile,
    find_trials,
    logged_inferences,
    read_trial,
)
from teleassist.studies.argallab2020.verify import check_trial
from teleassist.task.metrics import trial_outcome

EPOCH_NS = 1_583_020_800 * 1_000_000_000
"""2020-03-01T00:00:00Z: where every imported session's synthetic clock starts."""
GAP_NS = 10 * 1_000_000_000
"""Synthetic pause between calibration phases, the model and successive trials."""
SOURCE = "import.argallab2020"
"""Header ``source`` of every imported message."""
WRITER = "argallab2020"
"""Writer segment of the part file names."""
SESSION_PREFIX = "argallab2020-"
INTERFACE = "sip_and_puff"
"""Interface instance name: the key-expression suffix of the per-interface streams."""
PROTOCOL = "argallab-2020"
EPSILON = 0.9
"""The study's entropy threshold."""
MODEL_VERSION = "1"
COMMAND_WINDOW_S = 0.05
"""Seconds an acted-on label may follow its measured label (the fixtures' 99.9th percentile is 13 ms)."""
COMMAND_LOOKAHEAD = 3
PHASE1_WINDOW_S = 5.0
"""The study's phase-1 answer window, seconds."""
_COMMANDS = frozenset(SIP_AND_PUFF.actions)
_STOPPED = "input stopped"
_PER_INTERFACE = frozenset({Stream.RAW, Stream.MEASURED, Stream.INFERENCE, Stream.DECISION, Stream.COMMAND})


def session_id(subject: str) -> str:
    """The lake session of one subject."""
    return keys.check_segment(f"{SESSION_PREFIX}{subject}", "session id")


@dataclass
class SubjectImport:
    """What the import did for one subject."""

    subject: str
    session: str
    status: str = "imported"
    """imported, replaced, or skipped (already in the lake)."""
    trials: int = 0
    rows: Counter[str] = field(default_factory=Counter)
    """Messages written, by stream."""
    notes: list[str] = field(default_factory=list)
    """Parts that were missing or skipped, and warnings, one sentence each."""
    unpaired_samples: int = 0
    """Measured labels whose acted-on label was never recorded (no pressure, no command link)."""
    unpaired_commands: int = 0
    """Acted-on labels that no measured label explains (``origin_ns`` 0)."""
    decisions: int = 0
    """Logged inference events (decisions) imported."""
    decisions_matched: int | None = None
    """Of those, how many the subject's model recomputes exactly (None without a model)."""


@dataclass
class ImportReport:
    lake: Path
    subjects: list[SubjectImport]
    missing: list[str] = field(default_factory=list)
    """Parts of SRC that are absent (reported, not fatal)."""

    @property
    def imported(self) -> list[SubjectImport]:
        return [s for s in self.subjects if s.status != "skipped"]


class _Timeline:
    """One session's messages as records; headers are stamped in time order when the tables are built."""

    def __init__(self, session: str) -> None:
        self.session = session
        self._records: list[tuple[int, int, type[Header], dict[str, Any]]] = []

    def add(self, t_ns: int, cls: type[Header], fields: dict[str, Any], origin_ns: int = 0) -> dict[str, Any]:
        """Queue one message; the returned fields may still be updated (e.g. a magnitude learnt later)."""
        fields["origin_ns"] = origin_ns
        self._records.append((t_ns, len(self._records), cls, fields))
        return fields

    def messages(self) -> dict[Stream, list[tuple[str, int, Header]]]:
        out: dict[Stream, list[tuple[str, int, Header]]] = {}
        seq: Counter[str] = Counter()
        key_of: dict[type[Header], tuple[Stream, str]] = {}
        for t_ns, _, cls, fields in sorted(self._records, key=lambda r: (r[0], r[1])):
            if cls not in key_of:
                stream = stream_of(cls)
                key_of[cls] = stream, keys.key(self.session, stream, INTERFACE if stream in _PER_INTERFACE else None)
            stream, key = key_of[cls]
            msg = cls(session=self.session, source=SOURCE, boot_ns=EPOCH_NS, seq=seq[key], t_ns=t_ns, **fields)
            seq[key] += 1
            out.setdefault(stream, []).append((key, t_ns, msg))
        return out

    @property
    def last_ns(self) -> int:
        return max((r[0] for r in self._records), default=EPOCH_NS)


def _ns(base_ns: int, seconds: float) -> int:
    return base_ns + round(seconds * 1e9)


def _floats(text: str | None, n: int, what: str, where: str) -> list[float]:
    try:
        values = msgspec.json.decode(text or "", type=list[float])
    except (msgspec.DecodeError, msgspec.ValidationError):
        raise DataError(f"{where}: {what} {text!r} is not a bracketed list of numbers") from None
    if len(values) != n or not all(math.isfinite(v) for v in values):
        raise DataError(f"{where}: {what} {text!r} is not a list of {n} finite numbers")
    return values


@dataclass
class _Pending:
    """A measured label waiting for the label the robot acted on."""

    t: float
    t_ns: int
    label: str
    expected: str | None
    """The acted-on label it should produce (None: a command with no inference event, which the study turned into no command)."""
    event_id: int
    measured: dict[str, Any]
    outcome: str


class _Subject:
    """One subject's import: a timeline and the counters that continue across its trials."""

    def __init__(self, subject: str, report: SubjectImport, model_ref: str) -> None:
        from teleassist.studies.argallab2020.verify import SubjectReport

        self.subject, self.report, self.model_ref = subject, report, model_ref
        self.assistant: Any | None = None
        """The trial's assistant (its policy bound to the subject's model), when there is a model."""
        self.verified = SubjectReport(subject)
        """The decision checker's tally over the subject's assisted trials."""
        self.timeline = _Timeline(report.session)
        self.blow = 1

    # --- trials -------------------------------------------------------------

    def trial(self, trial: TrialFile, config: StudyTrialConfig | None, start_ns: int) -> int:
        """Queue one trial's messages from ``start_ns``; returns the time of its last message."""
        where = str(trial.path)
        frame = read_trial(trial.path)
        logs = logged_inferences(trial, frame=frame) if trial.assisted else None
        if logs is not None and self.assistant is not None:
            check_trial(logs, self.assistant, tolerance=1e-3, keep=0, report=self.verified)
        at_row = {int(r): k for k, r in enumerate(logs.row)} if logs is not None else {}
        of_before = {int(r): k for k, r in enumerate(logs.measured_row) if r >= 0} if logs is not None else {}
        condition = CONDITION_POLICY[trial.condition]
        trial_id = f"{self.subject}-{condition}-{trial.block}-{trial.trial}"
        if config is not None and config.condition != condition:
            self.report.notes.append(
                f"{trial.path.name}: the file name says {condition} but trial_configs/{trial.trial}.json was made for {config.condition}"
            )
        common = dict(trial_id=trial_id, participant=self.subject, condition=condition, block=trial.block, trial=trial.trial)
        tl = self.timeline
        tl.add(start_ns - 1_000_000, AssistanceControl, dict(policy=condition, epsilon=EPSILON, trial_id=trial_id))
        numbers = ("time", "robot_continuous_orientation", "robot_angular_velocity", "discrete_orientation")
        for column in numbers:
            bad = frame.filter(pl.col(column).is_not_null() & ~pl.col(column).cast(pl.Float64, strict=False).is_finite().fill_null(False))
            if bad.height:
                line = frame.with_row_index().filter(pl.col(column) == bad[column][0])["index"][0] + 2
                raise DataError(f"{where}:{line}: {column} {bad[column][0]!r} is not a finite number")
        rows = frame.select(
            pl.col("time").cast(pl.Float64),
            "robot_continuous_position",
            pl.col("robot_continuous_orientation").cast(pl.Float64),
            "robot_linear_velocity",
            pl.col("robot_angular_velocity").cast(pl.Float64),
            "discrete_location",
            pl.col("discrete_orientation").cast(pl.Float64),
            "robot_state_mode",
            "sip_puff_frame_id",
            "sip_puff_axes",
            "trial_marker",
            "sip_puff_before_frame_id",
        ).rows()
        pending: deque[_Pending] = deque()
        samples: dict[int, tuple[int, int]] = {}
        """Row of each measured label -> (its time, its blow id)."""
        states: list[tuple[float, float, str, str, float]] = []
        end_time: float | None = None
        started = False
        last_ns = start_ns
        for n, (time, pos, ori, lin, ang, loc, dori, mode, after, axes, marker, before) in enumerate(rows):
            if time is None:
                raise DataError(f"{where}:{n + 2}: time is empty")
            t = time
            t_ns = _ns(start_ns, t)
            last_ns = max(last_ns, t_ns)
            if marker == "start" and not started:
                started = True
                tl.add(t_ns, TrialEvent, dict(kind="start", config=config.trial.to_json() if config else "", **common))
            if pos is not None:
                x, y = _floats(pos, 2, "robot_continuous_position", f"{where}:{n + 2}")
                vx, vy = _floats(lin, 2, "robot_linear_velocity", f"{where}:{n + 2}")
                if ori is None or ang is None or dori is None:
                    raise DataError(f"{where}:{n + 2}: a robot state without orientation or angular velocity")
                omega, orientation = ang, dori
                tl.add(
                    t_ns,
                    RobotState,
                    dict(
                        trial_id=trial_id,
                        x=x,
                        y=y,
                        theta=ori,
                        vx=vx,
                        vy=vy,
                        omega=omega,
                        mode=mode or "",
                        location=loc or "",
                        orientation=orientation,
                        moving=bool(vx or vy or omega),
                        elapsed_s=max(0.0, t),
                    ),
                    origin_ns=0,
                )
                states.append((x, y, mode or "", loc or "", orientation))
            if before is not None:
                action = before if before in _COMMANDS else ""
                measured = tl.add(
                    t_ns, MeasuredAction, dict(interface=INTERFACE, action=action, label=before, event_id=self.blow), origin_ns=t_ns
                )
                samples[n] = (t_ns, self.blow)
                k = of_before.get(n)
                if k is not None:
                    assert logs is not None
                    expected: str | None = logs.u_corrected[k]
                    outcome = self._outcome(trial, bool(logs.corrected_or_filtered[k]))
                else:
                    expected = None if (trial.assisted and action) else before
                    outcome = "passed"
                pending.append(_Pending(t, t_ns, before, expected, self.blow, measured, outcome))
            if n in at_row:
                assert logs is not None
                self._decision(logs, at_row[n], trial, t_ns, samples.get(int(logs.measured_row[at_row[n]])))
            if after is not None:
                self._acted_on(pending, after, axes, t, t_ns, f"{where}:{n + 2}")
            if marker == "end":
                end_time = t
        self.report.unpaired_samples += len(pending)
        if not started or end_time is None:
            self.report.notes.append(f"{trial.path.name}: no {'start' if not started else 'end'} marker; the trial has no outcome")
            return last_ns
        self._end(trial, config, common, states, end_time, _ns(start_ns, end_time))
        self.report.trials += 1
        return last_ns

    @staticmethod
    def _outcome(trial: TrialFile, intervened: bool) -> str:
        if not intervened:
            return "passed"
        return "filtered" if trial.condition == "filter" else "corrected"

    def _decision(self, logs: LoggedInferences, k: int, trial: TrialFile, t_ns: int, sample: tuple[int, int] | None) -> None:
        """The inference result and the decision of logged inference event ``k``, linked to its measured label ``sample`` (time, blow)."""
        origin, event = sample if sample is not None else (0, self.blow)
        measured, inferred, entropy = logs.measured[k], logs.u_intended[k], float(min(1.0, max(0.0, logs.normalized_h[k])))
        outcome = self._outcome(trial, bool(logs.corrected_or_filtered[k]))
        output = "" if logs.u_corrected[k] == NO_COMMAND else logs.u_corrected[k]
        posterior: list[float] = []
        reason = f"logged by the 2020 study: {outcome}"
        if self.assistant is not None and measured:
            decision = self.assistant.decide(logs.mode[k], logs.optimal_action[k], measured)
            if decision.inference is not None:
                posterior = [min(1.0, max(0.0, p)) for p in decision.inference.posterior]
            if (decision.outcome, decision.output) == (outcome, output):
                reason = decision.reason
        self.report.decisions += 1
        tl = self.timeline
        tl.add(
            t_ns,
            InferenceResult,
            dict(
                interface=INTERFACE,
                event_id=event,
                measured=measured,
                inferred=inferred,
                labels=list(SIP_AND_PUFF.actions),
                posterior=posterior,
                entropy=entropy,
                mode=logs.mode[k],
                optimal_action=logs.optimal_action[k],
                form="known_goal",
                model=self.model_ref,
            ),
            origin_ns=origin,
        )
        tl.add(
            t_ns,
            AssistanceDecision,
            dict(
                interface=INTERFACE,
                event_id=event,
                policy=CONDITION_POLICY[trial.condition],
                epsilon=EPSILON,
                measured=measured,
                inferred=inferred,
                entropy=entropy,
                outcome=outcome,
                output=output,
                reason=reason,
            ),
            origin_ns=origin,
        )

    def _acted_on(self, pending: deque[_Pending], label: str, axes: str | None, t: float, t_ns: int, where: str) -> None:
        """Pair one acted-on label with the measured label it descends from, and queue the command (and the end of a blow)."""
        tl = self.timeline
        if label == _STOPPED:
            tl.add(t_ns, MeasuredAction, dict(interface=INTERFACE, action="", label=_STOPPED, event_id=self.blow, end=True), origin_ns=t_ns)
            tl.add(t_ns, RobotCommand, dict(interface=INTERFACE, event_id=self.blow, action="", end=True), origin_ns=t_ns)
            self.blow += 1
            return
        while pending and t - pending[0].t > COMMAND_WINDOW_S:
            pending.popleft()
            self.report.unpaired_samples += 1
        match = next(
            (
                i
                for i, p in enumerate(list(pending)[:COMMAND_LOOKAHEAD])
                if p.expected == label or (p.expected is None and label == NO_COMMAND)
            ),
            None,
        )
        action = label if label in _COMMANDS else ""
        if match is None:
            self.report.unpaired_commands += 1
            tl.add(t_ns, RobotCommand, dict(interface=INTERFACE, event_id=self.blow, action=action), origin_ns=0)
            return
        for _ in range(match):
            pending.popleft()
            self.report.unpaired_samples += 1
        p = pending.popleft()
        (pressure,) = _floats(axes, 1, "sip_puff_axes", where)
        pressure = min(1.0, max(-1.0, pressure))
        p.measured["magnitude"] = abs(pressure)
        p.measured["saturated"] = abs(pressure) >= 1.0
        tl.add(p.t_ns, SipPuffSample, dict(interface=INTERFACE, device="argallab2020", pressure=pressure), origin_ns=p.t_ns)
        outcome = p.outcome if p.expected is not None else ("filtered" if action == "" and p.label in _COMMANDS else "passed")
        tl.add(t_ns, RobotCommand, dict(interface=INTERFACE, event_id=p.event_id, action=action, outcome=outcome), origin_ns=p.t_ns)

    def _end(
        self,
        trial: TrialFile,
        config: StudyTrialConfig | None,
        common: dict[str, Any],
        states: list[tuple[float, float, str, str, float]],
        end_time: float,
        end_ns: int,
    ) -> None:
        switches = sum(a[2] != b[2] for a, b in itertools.pairwise(states))
        steps = switches + sum(a[3] != b[3] or a[4] != b[4] for a, b in itertools.pairwise(states))
        outcome: dict[str, Any] = dict(time_s=max(0.0, end_time), mode_switches=switches, steps=steps)
        if config is not None and states:
            o = trial_outcome(config.trial, x=states[-1][0], y=states[-1][1], time_s=end_time, mode_switches=switches, steps=steps)
            outcome = o.event_fields()
            reason = "success" if o.success else ("timeout" if end_time > config.trial.time_limit_s else "")
            if reason:
                self.timeline.add(end_ns, TrialEvent, dict(kind=reason, **common, **outcome))
        self.timeline.add(end_ns, TrialEvent, dict(kind="end", config=config.trial.to_json() if config else "", **common, **outcome))

    # --- calibration, model, session ---------------------------------------

    def calibration(self, folder: Path, base_ns: int) -> int:
        """Queue both calibration phases from ``base_ns``; returns the time of the last message."""
        from teleassist.studies.argallab2020.calibration import read_calibration

        recording = read_calibration(folder)
        tl, pid, last = self.timeline, 0, base_ns
        common = dict(participant=self.subject, interface=INTERFACE)
        for m in recording.internal:
            t0 = m.t_s or 0.0
            tl.add(
                _ns(base_ns, t0),
                CalibrationPrompt,
                dict(**common, phase=1, block=m.block, prompt_id=pid, target=m.action, mode=m.mode, window_s=PHASE1_WINDOW_S),
            )
            end = m.end_s if m.end_s is not None else t0 + PHASE1_WINDOW_S
            tl.add(
                _ns(base_ns, end),
                CalibrationPrompt,
                dict(**common, phase=1, block=m.block, prompt_id=pid, kind="end", target=m.action, mode=m.mode, window_s=PHASE1_WINDOW_S),
            )
            if m.response is not None and m.rt_s is not None:
                tl.add(
                    _ns(base_ns, t0 + m.rt_s),
                    CalibrationResponse,
                    dict(**common, phase=1, prompt_id=pid, response=m.response, rt_s=max(0.0, m.rt_s)),
                )
            last = max(last, _ns(base_ns, end))
            pid += 1
        base2 = last + GAP_NS
        last = base2
        for d in recording.distortion:
            t0 = d.t_s or 0.0
            end = d.end_s if d.end_s is not None else (d.times[-1] if d.times else t0)
            window = max(0.0, end - t0)
            tl.add(_ns(base2, t0), CalibrationPrompt, dict(**common, phase=2, prompt_id=pid, target=d.intended, window_s=window))
            tl.add(
                _ns(base2, end), CalibrationPrompt, dict(**common, phase=2, prompt_id=pid, kind="end", target=d.intended, window_s=window)
            )
            for label, event, ts in zip(d.labels, d.events, d.times):
                tl.add(
                    _ns(base2, ts),
                    CalibrationResponse,
                    dict(**common, phase=2, prompt_id=pid, response=label, rt_s=max(0.0, ts - t0), event_id=event),
                )
            last = max(last, _ns(base2, end))
            pid += 1
        return last

    def announce(self, model: Any, t_ns: int) -> None:
        self.timeline.add(
            t_ns,
            UserModelAnnouncement,
            dict(
                participant=self.subject,
                interface=INTERFACE,
                version=MODEL_VERSION,
                digest=model.digest,
                model_json=model.to_json().decode(),
            ),
        )


def timeline_order(trials: Iterable[TrialFile]) -> list[TrialFile]:
    """The order the import lays a subject's trials out in (the real order was not recorded): block, then none, filter, corrective, then trial index."""
    return sorted(trials, key=lambda t: (t.block, PAPER_CONDITIONS.index(CONDITION_POLICY[t.condition]), t.trial))


def _study_model(path: Path, subject: str, src: Path) -> Any:
    """The subject's model with provenance that names the file relative to SRC and no import time, so re-imports are identical."""
    from teleassist.studies.argallab2020.models import read_any_model

    model = read_any_model(path, participant=subject)
    source = dict(model.metadata.source)
    if "file" in source:
        source["file"] = str(path.relative_to(src)) if path.is_relative_to(src) else path.name
    return replace(model, metadata=msgspec.structs.replace(model.metadata, fitted_at="", source=source)).with_ref(
        f"{subject}/{INTERFACE}/{MODEL_VERSION}"
    )


def _existing(lake: Path, session: str) -> list[Path]:
    return list(layout.parts(lake, session=session))


def _write(lake: Path, session: str, messages: dict[Stream, list[tuple[str, int, Header]]]) -> set[Path]:
    import pyarrow.parquet as pq

    from teleassist.lake.arrow import to_table

    written = set()
    for stream, rows in messages.items():
        table = to_table(stream, rows)
        path = layout.partition_dir(lake, stream, session) / layout.part_name(rows[0][1], WRITER, 0)
        layout.write_atomic(path, lambda tmp, table=table: pq.write_table(table, tmp, compression="zstd"))
        written.add(path)
    return written


def _subjects(src: Path, report: ImportReport) -> tuple[dict[str, list[TrialFile]], dict[str, Path], dict[str, Path]]:
    trials: dict[str, list[TrialFile]] = {}
    if (src / "trials").is_dir():
        trials = find_trials(src / "trials")
    else:
        report.missing.append(f"{src / 'trials'}: no trial logs (only models and calibration are imported)")
    models = {p.stem: p for p in sorted((src / "models").glob("*.json"))} if (src / "models").is_dir() else {}
    if not models:
        report.missing.append(f"{src / 'models'}: no fitted models (inference results carry no posterior, no model announcements)")
    calib = {p.name: p for p in sorted((src / "calibration").iterdir()) if p.is_dir()} if (src / "calibration").is_dir() else {}
    if not calib:
        report.missing.append(f"{src / 'calibration'}: no calibration recordings")
    if not (src / "trial_configs").is_dir():
        report.missing.append(
            f"{src / 'trial_configs'}: no trial configurations (trial events carry no configuration, outcomes have no distance to goal)"
        )
    return trials, models, calib


def import_argallab2020(
    src: str | Path,
    lake: str | Path,
    *,
    participants: Iterable[str] | None = None,
    replace_existing: bool = False,
    skip_existing: bool = False,
    processes: int | None = None,
) -> ImportReport:
    """Import ``src`` (laid out like the fixture pack) into ``lake``; see the module docstring.

    Subjects are converted in up to ``processes`` worker processes (default: one per core).
    """
    src, lake = Path(src), Path(lake)
    if replace_existing and skip_existing:
        raise ConfigError("choose one of replace and skip-existing")
    if not src.is_dir():
        raise DataError(f"{src}: not a folder (expected trials/, models/, calibration/ and trial_configs/ as in the fixture pack)")
    report = ImportReport(lake, [])
    trials, models, calib = _subjects(src, report)
    wanted = set(participants) if participants is not None else None
    subjects = sorted(s for s in set(trials) | set(models) | set(calib) if wanted is None or s in wanted)
    if wanted is not None and (unknown := sorted(wanted - set(subjects))):
        raise DataError(f"{src}: no data for participant {unknown[0]!r}")
    if not subjects:
        raise DataError(f"{src}: nothing to import (no trials/<subject>/, models/<subject>.json or calibration/<subject>/)")
    for s in subjects:
        try:
            session_id(s)
        except ValueError as exc:
            raise DataError(f"{src}: subject id {s!r} cannot name a session ({exc})") from None
    existing = {s: _existing(lake, session_id(s)) for s in subjects}
    clash = [s for s in subjects if existing[s]]
    if clash and not (replace_existing or skip_existing):
        raise TeleassistError(
            f"{lake}: session {session_id(clash[0])} is already in the lake ({len(clash)} of {len(subjects)} sessions are); use --replace to re-import or --skip-existing"
        )
    jobs = [
        _Job(subject, src, lake, trials.get(subject, []), models.get(subject), calib.get(subject), existing[subject])
        for subject in subjects
    ]
    todo = [j for j in jobs if not (j.existing and skip_existing)]
    report.subjects = [SubjectImport(j.subject, session_id(j.subject), status="skipped") for j in jobs if j.existing and skip_existing]
    workers = max(1, min(processes if processes is not None else (os.cpu_count() or 1), len(todo)))
    if workers == 1:
        report.subjects += [_import_subject(j) for j in todo]
    else:  # one subject per process: the conversion is pure Python, so threads would not help
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            report.subjects += list(pool.map(_import_subject, todo))
    report.subjects.sort(key=lambda s: s.subject)
    return report


@dataclass(frozen=True)
class _Job:
    """One subject's inputs (picklable, for a worker process)."""

    subject: str
    src: Path
    lake: Path
    trials: list[TrialFile]
    model: Path | None
    calibration: Path | None
    existing: list[Path]


def _import_subject(job: _Job) -> SubjectImport:
    """Convert and write one subject's session."""
    item, messages = subject_messages(job)
    written = _write(job.lake, item.session, messages)
    if job.existing:
        item.status = "replaced"
        for stale in set(job.existing) - written:
            os.unlink(stale)
    return item


def subject_job(src: str | Path, subject: str) -> _Job:
    """The inputs of one subject of ``src`` (laid out like the fixture pack), for :func:`subject_messages`."""
    src = Path(src)
    trials, models, calib = _subjects(src, ImportReport(Path(), []))
    return _Job(subject, src, Path(), trials.get(subject, []), models.get(subject), calib.get(subject), [])


def subject_messages(job: _Job) -> tuple[SubjectImport, dict[Stream, list[tuple[str, int, Header]]]]:
    """One subject's session as the messages an import writes, by stream, in time order (nothing is written)."""
    from teleassist.model.assistance import Assistant
    from teleassist.plugins.assistance import load_policy

    subject, src = job.subject, job.src
    item = SubjectImport(subject, session_id(subject))
    model = _study_model(job.model, subject, src) if job.model is not None else None
    assistants = {}
    if model is not None:
        assistants = {c: Assistant(model, load_policy(CONDITION_POLICY[c]), epsilon=EPSILON) for c in ("filter", "corrective")}
    work = _Subject(subject, item, model.ref if model else "")
    tl = work.timeline
    tl.add(
        EPOCH_NS,
        SessionEvent,
        dict(
            kind="start",
            participant=subject,
            interface=INTERFACE,
            protocol=PROTOCOL,
            notes=f"imported from the 2020 study's logs by teleassist {__version__}; wall clock synthesised from 2020-03-01T00:00:00Z; block order not recorded",
        ),
    )
    t = EPOCH_NS + 1_000_000_000
    if job.calibration is not None:
        t = work.calibration(job.calibration, t) + GAP_NS
    else:
        item.notes.append(f"no calibration recording (calibration/{subject}/): skipped")
    if model is not None:
        work.announce(model, t)
        t += GAP_NS
    else:
        item.notes.append(f"no model (models/{subject}.json): inference results carry no posterior, decisions are not recomputed")
    if not job.trials:
        item.notes.append(f"no trial logs (trials/{subject}/): skipped")
    configs: dict[int, StudyTrialConfig] = {}
    for trial in timeline_order(job.trials):
        config = None
        cpath = src / "trial_configs" / f"{trial.trial}.json"
        if cpath.is_file():
            config = configs.get(trial.trial) or configs.setdefault(trial.trial, load_trial_config(cpath))
        elif (src / "trial_configs").is_dir():
            item.notes.append(f"{trial.path.name}: no trial_configs/{trial.trial}.json")
        work.assistant = assistants.get(trial.condition)
        t = work.trial(trial, config, t) + GAP_NS
    if model is not None and job.trials:
        item.decisions_matched = work.verified.matched
    tl.add(tl.last_ns + 1_000_000_000, SessionEvent, dict(kind="end", participant=subject, interface=INTERFACE, protocol=PROTOCOL))
    messages = tl.messages()
    item.rows.update({s.value: len(rows) for s, rows in messages.items()})
    return item, messages
