"""The interface form of the inference: p(φi | the raw samples of the blow so far), from an intent model, with no robot or task state.

The adapter publishes every raw sample (``raw/<name>``) and the measured
actions the discretiser made of it (``measured/<name>``, the same
``origin_ns``), as two streams. This joins them causally: a measured action's
result comes from the tracker after exactly the raw samples up to the one it
descends from, whichever stream's message arrived first, so in lock-step the
results never depend on arrival order, and no result ever depends on a later
sample.

The blow rule is :class:`~teleassist.model.intent.blows.BlowBoundary`'s (the one
that segmented the training data): a measured action with a new ``event_id``
opens a blow, its ``end`` marker closes it, and a raw sample is stepped into
the tracker when a measured action of the open blow descends from it.
Measured actions wait in order (``PENDING_MAX``); one whose raw sample has not
arrived waits (on the wall clock at most ``raw_wait_ns``, then it gets no
result: the policy gives no command, never a guess). An end marker needs no
sample. A measured command whose blow the tracker has not seen a sample of
gets a result with ``inferred == ""`` (nothing inferred).
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from teleassist.model.intent import IntentModel, IntentPosterior
from teleassist.plugins import sample_time
from teleassist.schemas import InferenceResult, MeasuredAction, RawSample

RAW_KEPT = 4096
"""Raw samples kept for measured actions still to come; the oldest is dropped beyond this."""
PENDING_MAX = 4096
"""Measured actions waiting for their raw sample; the oldest is dropped beyond this."""


@dataclass
class _Waiting:
    measured: MeasuredAction
    seq: int
    arrived_ns: int


class IntentStream:
    """One interface instance's raw samples and measured actions joined into interface-form results."""

    def __init__(self, model: IntentModel, *, raw_wait_ns: int, dropped: dict[str, int] | None = None) -> None:
        """``dropped``: the counter of measured commands that got no result, by reason (shared with the other forms')."""
        self.model = model
        self.tracker = model.tracker()
        self.raw_wait_ns = raw_wait_ns
        self._raw: deque[tuple[int, RawSample]] = deque()
        self._newest_raw = -1
        """Time of the newest raw sample received (a measured action at or before it has every sample it needs)."""
        self._waiting: deque[_Waiting] = deque()
        self._open: int | None = None
        self._closed = 0
        self._stepped = -1
        """Time of the last raw sample stepped into the tracker in the open blow (-1: none yet)."""
        self.dropped = {} if dropped is None else dropped

    def on_raw(self, sample: RawSample, *, now_ns: int = 0) -> list[tuple[MeasuredAction, int, InferenceResult | None]]:
        t = sample_time(sample)
        self._raw.append((t, sample))
        self._newest_raw = max(self._newest_raw, t)
        while len(self._raw) > RAW_KEPT:
            self._raw.popleft()
        return self.drain(now_ns)

    def on_measured(
        self, measured: MeasuredAction, seq: int, *, now_ns: int = 0
    ) -> list[tuple[MeasuredAction, int, InferenceResult | None]]:
        """Queue ``measured`` (every one, with or without a command: each moves the blow rule) and answer what can be answered."""
        self._waiting.append(_Waiting(measured, seq, now_ns))
        if len(self._waiting) > PENDING_MAX:
            self._waiting.popleft()
            self._count("overflow")
        return self.drain(now_ns)

    def drain(self, now_ns: int = 0) -> list[tuple[MeasuredAction, int, InferenceResult | None]]:
        """(measured, seq, result) for every measured action that can be answered now, in order; the result is None for one without a command."""
        out: list[tuple[MeasuredAction, int, InferenceResult | None]] = []
        while self._waiting:
            w = self._waiting[0]
            m = w.measured
            if m.end and not m.action:
                self._close(m.event_id)
            elif m.origin_ns > self._newest_raw:
                if m.frame or not now_ns or now_ns - w.arrived_ns < self.raw_wait_ns:
                    break  # its raw sample is still to come (lock-step: always waits; the policy's own timeout applies)
                self._count("no_raw")  # wall clock: waited long enough; no result, so the policy gives no command
                self._waiting.popleft()
                continue
            else:
                self._advance(m)
                if m.action:
                    out.append((m, w.seq, self._result(m, w.seq)))
            self._waiting.popleft()
        return out

    def _close(self, event_id: int) -> None:
        if self._open is not None and event_id == self._open:
            self._closed, self._open = self._open, None

    def _advance(self, m: MeasuredAction) -> None:
        """The blow rule for a non-end measured action, then the raw sample it descends from into the tracker."""
        if m.event_id > 0 and m.event_id not in (self._closed, self._open):
            self._open, self._stepped = m.event_id, -1
            self.tracker.reset(m.event_id)
        raw = self._raw
        while raw and raw[0][0] < m.origin_ns:
            raw.popleft()  # a sample no measured action of the open blow descends from (between blows)
        if m.end or self._open is None or m.event_id != self._open:
            return
        if raw and raw[0][0] == m.origin_ns and m.origin_ns > self._stepped:
            self.tracker.step(raw.popleft()[1])
            self._stepped = m.origin_ns

    def _result(self, m: MeasuredAction, seq: int) -> InferenceResult:
        post: IntentPosterior = self.tracker.current
        seen = self._open is not None and m.event_id == self._open and post.event_id == m.event_id and post.samples > 0
        if seen and not math.isfinite(post.entropy):  # a corrupt sample upstream: nothing inferred, never a guess
            self._count("bad_posterior")
            seen = False
        labels = list(self.model.labels)
        return InferenceResult(
            interface=m.interface,
            event_id=m.event_id,
            measured=m.action,
            inferred=post.inferred if seen else "",
            labels=labels,
            posterior=[min(1.0, max(0.0, p)) for p in post.posterior] if seen else [],
            entropy=min(1.0, max(0.0, post.entropy)) if seen else 1.0,
            mode="",  # no robot state at all: the policy's safety rules then hold in every mode
            form="interface",
            model=self.model.ref,
            measured_seq=seq,
            evidence=1.0 if seen else 0.0,
            origin_ns=m.origin_ns,  # type: ignore[arg-type]
        )

    def _count(self, reason: str) -> None:
        self.dropped[reason] = self.dropped.get(reason, 0) + 1
