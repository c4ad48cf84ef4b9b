"""Blows for intent inference: the real discretiser delimits them, the prompt windows label them, features are causal."""

from __future__ import annotations

import csv
import gzip

import numpy as np
import pytest
from intent_data import COMMANDS, recording

from teleassist.model.intent.blows import BlowBoundary, Prompt, count, label, labelled_blows, segment
from teleassist.model.intent.features import DT_CAP_S, EXTRACTORS, blow_features, extractor
from teleassist.plugins import load_interface, sample_time
from teleassist.plugins.sip_and_puff import SipPuffConfig, band
from teleassist.schemas import HeadArraySample, JoystickSample, MeasuredAction, SipPuffSample


def _discretiser():
    return load_interface("sip_and_puff").discretiser()


def test_each_blow_ends_at_a_release_and_takes_the_prompt_it_starts_in() -> None:
    rec = recording("p1", 8, seed=1)
    blows = labelled_blows(rec, _discretiser())
    releases = sum(1 for s in rec.samples if not any(s.buttons))
    assert len(blows) == releases
    for b in blows:
        assert not any(b.samples[-1].buttons)  # the release sample is the blow's last
        assert all(any(s.buttons) for s in b.samples[:-1])
    assert blows[0].label is None  # the stray blow before the first prompt
    assert [b.label for b in blows[1:]] == [COMMANDS[n % 4] for n in range(8)]
    assert [b.prompt for b in blows[1:]] == list(range(8))
    c = count("p1", blows)
    assert (c.labelled, c.unlabelled) == (8, 1)
    assert c.per_command == {cmd: 2 for cmd in COMMANDS}


def test_a_blow_starting_after_its_window_is_unlabelled() -> None:
    rec = recording("p1", 2, seed=2, stray=False)
    blows = segment(rec, _discretiser())
    late = [Prompt(p.command, p.t_s, p.t_s + 0.1, p.index) for p in rec.prompts]  # windows close before the blows start
    assert all(b.label is None for b in label(blows, late))


def test_a_fault_mid_blow_ends_it_and_the_rest_of_that_blow_is_in_no_blow() -> None:
    d = _discretiser()
    b = BlowBoundary()

    def s(v: float, buttons: list[int], ms: int) -> SipPuffSample:
        return SipPuffSample(interface="sip_and_puff", pressure=v, buttons=buttons, origin_ns=ms * 1_000_000)

    places = [b.feed(d.step(x)) for x in (s(0.1, [0, 1], 1), s(0.12, [0, 1], 2), s(float("nan"), [0, 1], 3), s(0.1, [0, 1], 4))]
    assert places[0].event == 1 and places[0].opened
    assert places[1].event == 1 and not places[1].opened
    assert places[2].event is None and places[2].closed == 1  # the bad sample only carried the end
    assert places[3].event is None  # waiting for neutral: not a new blow
    assert b.feed(d.step(s(0.0, [0, 0], 5))).event is None
    assert b.feed(d.step(s(0.1, [0, 1], 6))).opened


def test_an_end_fired_by_the_clock_closes_the_old_blow_before_the_next_opens() -> None:
    b = BlowBoundary()
    act = lambda eid, end=False: MeasuredAction(interface="x", action="", event_id=eid, end=end)  # noqa: E731
    assert b.feed([act(1)]).opened
    place = b.feed([act(1, end=True), act(2)])
    assert (place.event, place.opened, place.ended, place.closed) == (2, True, False, 1)


def test_sip_and_puff_features_are_causal_and_name_the_discretisers_band() -> None:
    rec = recording("p1", 4, seed=3, stray=False)
    blow = labelled_blows(rec, _discretiser())[1]
    ex = extractor("sip_and_puff")
    x = blow_features(ex, blow.samples)
    names = list(ex.names)
    cfg = SipPuffConfig()
    sip, puff, _ = cfg.normalised()
    for row, s in zip(x, blow.samples):
        assert row[names.index("pressure")] == s.pressure
        assert row[names.index(f"band:{band(s.pressure, sip, puff)}")] == 1.0
        assert row[[n.startswith("band:") for n in names]].sum() == 1.0
    assert x[0, names.index("dt_s")] == 0.0 and x[0, names.index("t_s")] == 0.0
    assert np.all(np.diff(x[:, names.index("t_s")]) >= 0)
    assert np.all(x[:, names.index("dt_s")] <= DT_CAP_S)
    assert x[-1, names.index("released")] == 1.0 and x[:-1, names.index("released")].sum() == 0
    for n in range(1, len(blow.samples)):  # a prefix gives the same rows: nothing looks ahead
        assert np.array_equal(blow_features(ex, blow.samples[:n]), x[:n])


def test_every_interface_has_an_extractor_and_unknown_ones_are_named() -> None:
    assert set(EXTRACTORS) >= {"sip_and_puff", "joystick", "head_array"}
    js = extractor("joystick", {"axes": 2, "buttons": 1})
    row = js.step(JoystickSample(interface="joystick", axes=[0.6, 0.8], buttons=[1, 1], origin_ns=5))
    assert dict(zip(js.names, row))["radius"] == pytest.approx(1.0) and dict(zip(js.names, row))["button0"] == 1.0
    ha = extractor("head_array")
    row = ha.step(HeadArraySample(interface="head_array", pads=[0.5, 0.0, 1.0], switch=True, origin_ns=5))
    assert dict(zip(ha.names, row))["pad_right"] == 1.0 and dict(zip(ha.names, row))["switch"] == 1.0
    with pytest.raises(ValueError, match="no intent features for interface 'chin'; known: head_array, joystick, sip_and_puff"):
        extractor("chin")


@pytest.mark.fixtures
def test_the_study_recordings_give_one_blow_per_logged_end_of_blow(argallab_pack) -> None:
    from teleassist.studies.argallab2020.phase2 import calibration_blows, participants

    cal = argallab_pack / "calibration"
    data, files = calibration_blows(cal)
    assert set(data) == set(participants(cal)) and data
    for sid, blows in data.items():
        with gzip.open(cal / sid / "p_um_given_ui" / "_joy_sip_puff.csv.gz", "rt") as f:
            rows = list(csv.DictReader(f))
        logged = sum(1 for r in rows if r["frame_id"] == '"input stopped"')
        since = float(rows[0]["rosbagTimestamp"])  # the study's label stream may start after the raw one

        def end_s(b) -> float:
            return b.t_s + (sample_time(b.samples[-1]) - sample_time(b.samples[0])) * 1e-9

        closed = [b for b in blows if not any(b.samples[-1].buttons) and end_s(b) >= since]  # ended by a release
        assert len(closed) == logged
        labelled = [b for b in blows if b.label]
        assert {b.label for b in labelled} == set(COMMANDS)
        assert {b.prompt for b in labelled} <= set(range(60))
    assert all(len(h) == 64 for h in files.values())
