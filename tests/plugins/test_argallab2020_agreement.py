"""The study's raw calibration recordings played through the sip-and-puff adapter reproduce the labels it logged."""

from __future__ import annotations

import pytest

from teleassist.cli import main
from teleassist.studies.argallab2020 import fixture_pack
from teleassist.studies.argallab2020.agreement import subject_agreement
from teleassist.studies.argallab2020.raw import read_joy, recording, subjects

PACK = fixture_pack()
BANDS = ["Hard Puff", "Soft-Hard Puff Deadband", "Soft Puff", "Zero Band", "Soft Sip", "Soft-Hard Sip Deadband", "Hard Sip"]
"""The study's bands in pressure order."""
pytestmark = [pytest.mark.fixtures, pytest.mark.skipif(PACK is None, reason="argallab-2020 fixture pack absent")]


@pytest.fixture(scope="module", params=["002", "003"])
def result(request: pytest.FixtureRequest):  # type: ignore[no-untyped-def]
    assert PACK is not None
    return subject_agreement(PACK, request.param)


def test_the_pack_has_the_two_recorded_subjects() -> None:
    assert PACK is not None and subjects(PACK) == ["002", "003"]


def test_every_acted_on_label_and_every_end_of_blow_is_reproduced(result) -> None:  # type: ignore[no-untyped-def]
    """/joy_sip_puff carries each sample's pressure, so each row pairs with one raw message: all must agree."""
    a = result.after
    assert a.logged == a.paired == a.agreed and a.mismatches == ()
    assert a.percent == 100.0


def test_the_mapping_nodes_labels_agree_but_for_recording_gaps(result) -> None:  # type: ignore[no-untyped-def]
    """/joy_sip_puff_before has no pressure; pairing by receive time slips where the recording dropped a row."""
    b = result.before
    assert b.paired == b.logged and b.percent > 99.9
    assert len(b.mismatches) <= result.recording_gaps
    assert b.slips >= len(b.mismatches) - 1
    # each disagreement is between neighbouring bands, at a transition: a pairing offset, not a threshold difference
    assert all(abs(BANDS.index(m.logged) - BANDS.index(m.ours)) == 1 for m in b.mismatches)


def test_no_raw_sample_lies_on_a_band_edge(result) -> None:  # type: ignore[no-untyped-def]
    """So the inclusive/exclusive choice at 0.002, 0.3 and 0.5 cannot change a label in this data."""
    assert result.on_boundary == 0
    assert PACK is not None
    values = {abs(r.pressure) for r in read_joy(recording(PACK, result.subject))}
    assert min(v for v in values if v > 0) < 0.002 < min(v for v in values if v >= 0.002)


def test_the_cli_prints_the_agreement(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["verify-labels"]) == 0
    last = capsys.readouterr().out.splitlines()[-1]
    assert last.startswith("agreement: after 22246 of 22246 labels (100.000%), before ")


def test_a_different_threshold_changes_the_agreement() -> None:
    """The comparison is real: moving the soft/hard edge breaks it."""
    assert PACK is not None
    r = subject_agreement(PACK, "002", config={"sip": {"hard": 0.45}, "puff": {"hard": 0.45}})
    assert r.after.percent < 99.0
