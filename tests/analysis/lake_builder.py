"""Hand-built lakes for the analysis tests: messages stamped like the bus would, written through the lake's own layout."""

from __future__ import annotations

import math
from collections import Counter
from pathlib import Path

import msgspec
import pyarrow.parquet as pq

from teleassist.lake import layout
from teleassist.lake.arrow import to_table
from teleassist.schemas import (
    AssistanceDecision,
    Header,
    MeasuredAction,
    QuestionnaireResponse,
    RobotState,
    SessionEvent,
    Stream,
    TrialEvent,
    keys,
    stream_of,
)
from teleassist.task.trial import make_trial

S = 1_000_000_000
TRIAL = make_trial(turns=3)
"""Start (22.5, 5), goal (7.5, 15), 50 s limit: the study's geometry."""


class LakeBuilder:
    def __init__(self, root: Path) -> None:
        self.root = root
        self.rows: dict[tuple[str, Stream], list[tuple[str, int, Header]]] = {}
        self.seq: Counter[str] = Counter()

    def add(self, session: str, msg: Header, t_ns: int, *, origin_ns: int = 0, name: str | None = None) -> Header:
        stream = stream_of(msg)
        key = keys.key(session, stream, name)
        msg = msgspec.structs.replace(msg, session=session, source="test", seq=self.seq[key], t_ns=t_ns, origin_ns=origin_ns)
        self.seq[key] += 1
        self.rows.setdefault((session, stream), []).append((key, t_ns, msg))
        return msg

    def trial(
        self,
        session: str,
        trial_id: str,
        *,
        participant: str,
        condition: str,
        block: int = 0,
        index: int = 0,
        start_s: float,
        end_s: float,
        final: tuple[float, float] = (7.5, 15.0),
        modes: str = "xyxyx",
        config: str | None = None,
    ) -> None:
        """Start and end markers, and robot states from the start position to ``final`` through ``modes`` (one state per letter)."""
        common = dict(trial_id=trial_id, participant=participant, condition=condition, block=block, trial=index)
        doc = TRIAL.to_json() if config is None else config
        self.add(session, TrialEvent(kind="start", config=doc, **common), round(start_s * S))
        n = len(modes)
        for k, mode in enumerate(modes):
            f = k / max(1, n - 1)
            x, y = 22.5 + f * (final[0] - 22.5), 5.0 + f * (final[1] - 5.0)
            t = start_s + (end_s - start_s) * (k + 0.5) / (n + 1)
            self.add(session, RobotState(trial_id=trial_id, x=x, y=y, theta=0.0, mode=mode), round(t * S))
        self.add(session, TrialEvent(kind="end", config=doc, **common), round(end_s * S))

    def signal(self, session: str, start_s: float, pattern: str, *, policy: str = "filter", interface: str = "snp") -> None:
        """Measured samples 10 ms apart from ``start_s``: ``P`` passed, ``F`` filtered, ``C`` corrected, ``.`` no command, ``|`` end of blow."""
        blow = 1
        for k, c in enumerate(pattern):
            t = round((start_s + 0.01 * k) * S)
            if c == "|":
                self.add(
                    session,
                    MeasuredAction(interface=interface, action="", label="input stopped", event_id=blow, end=True),
                    t,
                    origin_ns=t,
                    name=interface,
                )
                blow += 1
                continue
            action = "" if c == "." else "Soft Puff"
            self.add(
                session,
                MeasuredAction(interface=interface, action=action, label=action or "Zero Band", event_id=blow),
                t,
                origin_ns=t,
                name=interface,
            )
            if c in "PFC":
                outcome = {"P": "passed", "F": "filtered", "C": "corrected"}[c]
                output = "" if c == "F" else "Soft Puff"
                self.add(
                    session,
                    AssistanceDecision(
                        interface=interface, event_id=blow, policy=policy, epsilon=0.9, measured="Soft Puff", outcome=outcome, output=output
                    ),
                    t + 2_000_000,
                    origin_ns=t,
                    name=interface,
                )

    def questionnaire(self, session: str, t_s: float, **fields: object) -> None:
        self.add(session, QuestionnaireResponse(**fields), round(t_s * S))  # type: ignore[arg-type]

    def session(self, session: str, participant: str, t_s: float = 0.0) -> None:
        self.add(session, SessionEvent(kind="start", participant=participant, protocol="test"), round(t_s * S))

    def write(self, *, drop: dict[Stream, str] | None = None) -> Path:
        """Write one part per session and stream; ``drop`` removes a column from that stream's files (an older schema)."""
        for (session, stream), rows in self.rows.items():
            table = to_table(stream, rows)
            if drop and stream in drop:
                table = table.drop_columns([drop[stream]])
            path = layout.partition_dir(self.root, stream, session) / layout.part_name(rows[0][1], "test", 0)
            layout.write_atomic(path, lambda tmp, table=table: pq.write_table(table, tmp))
        self.rows.clear()
        return self.root


def close(a: float | None, b: float, tol: float = 1e-9) -> bool:
    return a is not None and math.isclose(a, b, abs_tol=tol)
