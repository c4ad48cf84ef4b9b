"""The study's raw calibration recordings replayed through the sip-and-puff adapter service over the bus reproduce the labels the study logged.

The adapter runs with ``source = "replay"`` (as fast as the bus takes it,
times shifted onto the wall clock); a probe collects the raw samples and the
measured actions it publishes, and the labels are compared with the study's
logs by the same code as the offline ``teleassist plugins play --agreement``.
"""

from __future__ import annotations

from pathlib import Path

import pytest
from pipeline_helpers import Services, collect, deployment

from teleassist.bus import BusConfig, Node
from teleassist.schemas import MeasuredAction, SipPuffSample, Stream
from teleassist.studies.argallab2020.agreement import labels_agreement, subject_agreement
from teleassist.studies.argallab2020.raw import read_joy, recording

pytestmark = pytest.mark.fixtures


def bands_and_ends(actions: list[MeasuredAction]) -> tuple[list[str], list[str | None]]:
    """Per raw sample, in order: the label of its own measured action, and the label of the end marker it caused (the discretiser gives each sample one, a release one more)."""
    bands: list[str] = []
    ends: list[str | None] = []
    for a in actions:
        if a.end:
            ends[-1] = a.label
        else:
            bands.append(a.label)
            ends.append(None)
    return bands, ends


@pytest.mark.parametrize("subject", ["002", "003"])
def test_the_live_adapter_reproduces_every_label_the_study_logged(
    subject: str, argallab_pack: Path, tmp_path: Path, bus: BusConfig, session_id: str, services: Services
) -> None:
    n = len(read_joy(recording(argallab_pack, subject)))
    dep = deployment(
        bus, session_id, tmp_path / "lake", {"adapter": {"source": "replay", "replay": {"config": {"subject": subject}, "speed": 0.0}}}
    )
    with Node(service="probe", session=session_id, bus=bus) as probe:
        probe.subscribe(Stream.RAW)
        probe.subscribe(Stream.MEASURED)
        services.start(dep, "adapter")  # the replay begins once its loop runs, and the probe is listening already

        seen = {"raw": 0, "last": -1, "ends": set()}

        def complete(ms: list[object]) -> bool:  # incremental: looks at the newest message only
            m = ms[-1] if ms else None
            if isinstance(m, SipPuffSample):
                seen["raw"] += 1
                seen["last"] = m.origin_ns
            elif isinstance(m, MeasuredAction) and m.end:
                seen["ends"].add(m.origin_ns)
            return seen["raw"] == n and seen["last"] in seen["ends"]

        got = collect(probe, complete, timeout_s=120.0)
    actions = [m for m in got if isinstance(m, MeasuredAction)]
    raw = [m for m in got if isinstance(m, SipPuffSample)]
    assert [r.pressure for r in raw] == [row.pressure + 0.0 for row in read_joy(recording(argallab_pack, subject))]
    bands, ends = bands_and_ends(actions)
    live = labels_agreement(argallab_pack, subject, bands, ends)
    assert live.after.logged == live.after.agreed and live.after.percent == 100.0
    assert live == subject_agreement(argallab_pack, subject)  # the same as offline, down to the last pairing slip of the before-stream
