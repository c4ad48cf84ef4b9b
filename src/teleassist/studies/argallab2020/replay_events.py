"""The measured actions of a participant's assisted trials as index arrays, in session order, with the study's decisions.

Every inference event of the ``filter`` and ``corrective`` logs that pairs
with a measured label (:func:`~teleassist.studies.argallab2020.trials.logged_inferences`)
becomes one event: policy, mode, a*, φm, and the decision the study logged
(outcome and output, ``Zero Band`` as no command). Trials come in the order
the importer lays a session out (:func:`~teleassist.studies.argallab2020.importer.timeline_order`;
the real order was not recorded), events in log order within a trial, so an
online adaptation can be replayed through them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from teleassist.model.agreement import EventCounts
from teleassist.model.assistance import CORRECTED, FILTERED, PASSED
from teleassist.model.errors import DataError
from teleassist.model.inference import encode
from teleassist.model.vocabulary import NO_COMMAND, ControlMapping
from teleassist.studies.argallab2020.calibration import END_OF_BLOW
from teleassist.studies.argallab2020.importer import timeline_order
from teleassist.studies.argallab2020.trials import NO_COMMAND as STUDY_NO_COMMAND
from teleassist.studies.argallab2020.trials import TrialFile, logged_inferences, read_trial

POLICIES = ("filter", "corrective")
"""The assisted conditions, by policy name; ``policy`` arrays index this tuple."""


@dataclass(frozen=True, eq=False)
class ReplayEvents:
    """One participant's replayable events (arrays of equal length, session order)."""

    participant: str
    policy: np.ndarray
    mode: np.ndarray
    action: np.ndarray
    measured: np.ndarray
    """Index into the model's measured labels."""
    outcome: np.ndarray
    """The study's outcome code (passed, filtered, corrected)."""
    output: np.ndarray
    """The study's output, index into Φ or NO_COMMAND."""
    trial: np.ndarray
    """Index of the event's trial in session order."""
    blow: np.ndarray
    """Blow id, unique over the session: blows end at the log's ``input stopped`` rows."""
    trials: tuple[str, ...]
    """File name of each trial, session order."""
    unpaired: int
    """Inference events without a measured label to pair with (left out)."""

    def __len__(self) -> int:
        return int(self.policy.shape[0])

    def counts(self, mapping: ControlMapping, measured_labels: tuple[str, ...]) -> EventCounts:
        shape = (len(mapping.task.modes), len(mapping.task.actions), len(measured_labels))
        return EventCounts.from_events(self.policy, self.mode, self.action, self.measured, POLICIES, shape)


def read_replay_events(
    participant: str, trials: list[TrialFile], mapping: ControlMapping, measured_labels: tuple[str, ...] = ()
) -> ReplayEvents:
    """The events of ``trials`` (a participant's logs; unassisted ones are skipped)."""
    labels = measured_labels or mapping.interface.actions
    columns: dict[str, list[np.ndarray]] = {k: [] for k in ("policy", "mode", "action", "measured", "outcome", "output", "trial", "blow")}
    names: list[str] = []
    unpaired = 0
    ordered = [t for t in timeline_order(trials) if t.assisted]
    blows_before = 0
    for n, trial in enumerate(ordered):
        frame = read_trial(trial.path)
        log = logged_inferences(trial, frame=frame)
        stops = np.flatnonzero((frame["sip_puff_frame_id"] == END_OF_BLOW).fill_null(False).to_numpy())
        blow = blows_before + np.searchsorted(stops, log.measured_row)
        blows_before += len(stops) + 1
        names.append(log.trial.path.name)
        keep = np.array([m != "" for m in log.measured], dtype=bool)
        unpaired += int((~keep).sum())
        if not keep.any():
            continue
        try:
            mode = encode(_kept(log.mode, keep), mapping.task.modes, "mode")
            action = encode(_kept(log.optimal_action, keep), mapping.task.actions, "optimal_a")
            measured = encode(_kept(log.measured, keep), labels, "measured label")
            output = encode(_kept(log.u_corrected, keep), (*mapping.interface.actions, STUDY_NO_COMMAND), "u_corrected")
        except ValueError as exc:
            raise DataError(f"{log.trial.path}: {exc}") from None
        flag = log.corrected_or_filtered[keep]
        intervened = FILTERED if log.trial.policy == "filter" else CORRECTED
        columns["policy"].append(np.full(mode.shape, POLICIES.index(log.trial.policy)))
        columns["mode"].append(mode)
        columns["action"].append(action)
        columns["measured"].append(measured)
        columns["outcome"].append(np.where(flag, intervened, PASSED))
        columns["output"].append(np.where(output == len(mapping.interface.actions), NO_COMMAND, output))
        columns["trial"].append(np.full(mode.shape, n))
        columns["blow"].append(blow[keep])
    if not names:
        raise DataError(f"participant {participant}: no filter or corrective trial log to replay")
    arrays = {k: (np.concatenate(v) if v else np.zeros(0, dtype=np.intp)).astype(np.intp) for k, v in columns.items()}
    return ReplayEvents(participant, **arrays, trials=tuple(names), unpaired=unpaired)


def _kept(values: list[str], keep: np.ndarray) -> list[str]:
    return [v for v, k in zip(values, keep) if k]
