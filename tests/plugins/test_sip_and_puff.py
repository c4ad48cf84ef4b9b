"""Sip-and-puff discretiser: the study's bands and edges, per-polarity thresholds, units, ramp windows, blows, saturation, bad input."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from teleassist.errors import ConfigError
from teleassist.plugins import SipPuffSample, load_interface, play
from teleassist.plugins.sip_and_puff import SipPuffConfig, SipPuffDiscretiser, Thresholds, band

MS = 1_000_000
PLUGIN = load_interface("sip_and_puff")
STUDY = SipPuffConfig()


def sample(v: float, ms: float = 0.0, buttons: list[int] | None = None) -> SipPuffSample:
    side = [1, 0] if v < 0 else [0, 1]
    return SipPuffSample(interface="snp", pressure=v, buttons=side if buttons is None else buttons, origin_ns=int(ms * MS) + 1)


def release(ms: float = 0.0) -> SipPuffSample:
    return sample(0.0, ms, buttons=[0, 0])


def disc(**config: object) -> SipPuffDiscretiser:
    return PLUGIN.discretiser(config=PLUGIN.config(config), instance="snp")


def actions(d: SipPuffDiscretiser, samples: list[SipPuffSample]) -> list[str]:
    return [a.action for p in play(samples, d) for a in p.actions]


@pytest.mark.parametrize(
    ("v", "label"),
    [
        (0.0, "Zero Band"),
        (-0.0, "Zero Band"),
        (0.0019999, "Zero Band"),
        (-0.0019999, "Zero Band"),
        (0.002, "Soft Sip"),
        (-0.002, "Soft Puff"),
        (0.3, "Soft Sip"),
        (-0.3, "Soft Puff"),
        (0.3000001, "Soft-Hard Sip Deadband"),
        (-0.5, "Soft-Hard Puff Deadband"),
        (0.5, "Soft-Hard Sip Deadband"),
        (0.5000001, "Hard Sip"),
        (-1.0, "Hard Puff"),
        (1.0, "Hard Sip"),
    ],
)
def test_study_bands_and_their_edges(v: float, label: str) -> None:
    """Zero < 0.002 <= soft <= 0.3 < deadband <= 0.5 < hard (domain notes §3)."""
    assert band(v, STUDY.sip, STUDY.puff) == label


def test_defaults_are_the_2020_study_bands() -> None:
    assert STUDY.sip == STUDY.puff == Thresholds(deadband=0.002, soft=0.3, hard=0.5)
    assert (STUDY.ramp_up_ms, STUDY.ramp_down_ms, STUDY.paradigm, STUDY.lock_after_switch) == (0.0, 0.0, "momentary", False)


def test_thresholds_per_polarity() -> None:
    d = disc(sip={"deadband": 0.05, "soft": 0.2, "hard": 0.3}, puff={"deadband": 0.002, "soft": 0.4, "hard": 0.6})
    labels = [p.label for p in play([sample(0.04), sample(0.25), sample(0.35), sample(-0.35), sample(-0.55), sample(-0.7)], d)]
    assert labels == ["Zero Band", "Soft-Hard Sip Deadband", "Hard Sip", "Soft Puff", "Soft-Hard Puff Deadband", "Hard Puff"]


def test_thresholds_in_kpa_with_a_full_scale() -> None:
    cfg = PLUGIN.config(
        {
            "unit": "kPa",
            "full_scale": 4.0,
            "sip": {"deadband": 0.1, "soft": 1.0, "hard": 2.0},
            "puff": {"deadband": 0.1, "soft": 1.0, "hard": 2.0},
        }
    )
    sip, _puff, saturation = cfg.normalised()
    assert (sip.deadband, sip.soft, sip.hard, saturation) == (0.025, 0.25, 0.5, 1.0)
    d = PLUGIN.discretiser(config=cfg, instance="snp")
    assert [p.label for p in play([sample(0.2), sample(0.3), sample(0.6)], d)] == ["Soft Sip", "Soft-Hard Sip Deadband", "Hard Sip"]


@pytest.mark.parametrize(
    ("config", "message"),
    [
        ({"unit": "cmH2O"}, "unit cmH2O needs full_scale"),
        ({"unit": "kPa", "full_scale": 1.0, "sip": {"hard": 2.0}}, "sip.hard = 2.0 kPa is above the full scale 1.0 kPa"),
        ({"ramp_up_ms": 9000}, "Expected `float` <= 5000.0 - at `$.ramp_up_ms`"),
        ({"sip": {"deadband": -0.1}}, "Expected `float` >= 0.0 - at `$.sip.deadband`"),
    ],
)
def test_bad_configuration_is_one_clear_error(config: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=r"^interface 'sip_and_puff' configuration: ") as err:
        PLUGIN.config(config)
    assert message in str(err.value)


def test_a_blow_is_one_event_and_its_release_ends_it_like_the_study() -> None:
    d = disc()
    out = [a for p in play([sample(-0.1, 0), sample(-0.2, 4), release(8), sample(0.1, 20), release(24)], d) for a in p.actions]
    assert [(a.label, a.action, a.event_id, a.end) for a in out] == [
        ("Soft Puff", "Soft Puff", 1, False),
        ("Soft Puff", "Soft Puff", 1, False),
        ("Zero Band", "", 1, False),
        ("input stopped", "", 1, True),
        ("Soft Sip", "Soft Sip", 2, False),
        ("Zero Band", "", 2, False),
        ("input stopped", "", 2, True),
    ]
    assert out[1].magnitude == pytest.approx(0.2) and out[0].origin_ns == 1


def test_a_hard_blow_passes_the_soft_band_without_ramp_windows() -> None:
    up = [sample(v / 100, i * 4) for i, v in enumerate(range(1, 80, 5))]
    assert list(dict.fromkeys(a for a in actions(disc(), up) if a)) == ["Soft Sip", "Hard Sip"]


def test_ramp_up_holds_a_soft_reading_back_until_it_persists() -> None:
    d = disc(ramp_up_ms=100.0)
    assert actions(d, [sample(-0.1, 0), sample(-0.12, 40)]) == ["", ""]
    assert d.deadline() == 1 + 100 * MS
    assert d.tick(t_ns=50 * MS) == []
    fired = d.tick(t_ns=100 * MS + 1)
    assert [(a.action, a.event_id, a.origin_ns) for a in fired] == [("Soft Puff", 1, 40 * MS + 1)]
    assert actions(d, [sample(-0.13, 120)]) == ["Soft Puff"]


def test_ramp_up_drops_the_pass_to_a_hard_blow_and_play_delivers_ticks() -> None:
    d = disc(ramp_up_ms=100.0)
    stream = [sample(0.1, 0), sample(0.25, 30), sample(0.4, 60), sample(0.7, 90), sample(0.7, 300), release(310)]
    assert [a for a in actions(d, stream) if a] == ["Hard Sip", "Hard Sip"]
    d = disc(ramp_up_ms=100.0)
    assert [a for a in actions(d, [sample(0.1, 0), sample(0.1, 250), release(260)]) if a] == ["Soft Sip", "Soft Sip"]


def test_ramp_down_hides_the_way_down_from_a_hard_blow() -> None:
    stream = [sample(-0.7, 0), sample(-0.4, 20), sample(-0.2, 40), sample(-0.1, 60), release(70)]
    assert [a for a in actions(disc(), stream) if a] == ["Hard Puff", "Soft Puff", "Soft Puff"]
    assert [a for a in actions(disc(ramp_down_ms=200.0), stream) if a] == ["Hard Puff"]
    d = disc(ramp_down_ms=50.0)  # a soft puff held after the window: released by the tick at 50 ms, then the next sample
    out = [a for p in play([*stream[:3], sample(-0.2, 120)], d) for a in p.actions if a.action]
    assert [(a.action, a.origin_ns) for a in out] == [("Hard Puff", 1), ("Soft Puff", 40 * MS + 1), ("Soft Puff", 120 * MS + 1)]


def test_end_of_blow_without_release_events() -> None:
    """A source without buttons: the Zero Band ends the blow, or end_idle_ms of it does."""
    d = disc()
    out = [a for p in play([sample(0.1, 0, []), sample(0.0, 4, [])], d) for a in p.actions]
    assert [(a.label, a.end) for a in out] == [("Soft Sip", False), ("input stopped", True)]
    d = disc(end_idle_ms=100.0)
    out = [a for p in play([sample(0.1, 0, []), sample(0.0, 4, []), sample(0.0, 50, [])], d) for a in p.actions]
    assert not any(a.end for a in out)
    assert d.deadline() == 4 * MS + 1 + 100 * MS
    assert [(a.label, a.end) for a in d.tick(t_ns=200 * MS)] == [("input stopped", True)]


def test_saturation_flag() -> None:
    out = [p.actions[-1] for p in play([sample(-0.98), sample(-1.0), sample(1.0)], disc(saturation=0.99))]
    assert [a.saturated for a in out] == [False, True, True]
    assert [p.actions[-1].saturated for p in play([sample(0.99), sample(1.0)], disc())] == [False, True]


def test_a_polarity_can_be_disabled() -> None:
    assert actions(disc(sip_enabled=False), [sample(0.1), sample(0.7), sample(-0.1)]) == ["", "", "Soft Puff"]


def test_lock_after_switch_silences_the_rest_of_the_blow() -> None:
    stream = [sample(-0.7, 0), sample(-0.2, 10), release(20), sample(-0.2, 30)]
    assert actions(disc(lock_after_switch=True), stream) == ["Hard Puff", "", "", "", "Soft Puff"]


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1.5, -7.0, "0.1", None])
def test_garbage_handed_directly_never_moves_and_stops_an_open_blow(bad: object) -> None:
    d = disc()
    d.step(sample(-0.1))
    garbage = SipPuffSample(interface="snp", pressure=bad, buttons=[1, 0])  # type: ignore[arg-type]  # Structs do not validate at init
    out = d.step(garbage)
    assert [(a.action, a.label, a.end) for a in out] == [("", "invalid", True)]
    assert d.rejected == 1
    assert d.step(SipPuffSample(interface="snp", pressure=0.1, buttons=[2, 0]))[0].action == ""  # a button value out of range too
    assert d.rejected == 2


def test_wrong_message_type_is_rejected() -> None:
    from teleassist.plugins import JoystickSample

    d = disc()
    assert [(a.action, a.label) for a in d.step(JoystickSample(interface="snp", axes=[-0.2, 0.0]))] == [("", "invalid")]
    assert d.rejected == 1


STUDY_BANDS = (
    # The 2020 study's band table on the normalised pressure p (sip > 0), with the edges as the module documents them:
    # (label, lower bound, lower inclusive, upper bound, upper inclusive). An independent oracle for band().
    ("Hard Puff", -1.0, True, -0.5, False),
    ("Soft-Hard Puff Deadband", -0.5, True, -0.3, False),
    ("Soft Puff", -0.3, True, -0.002, True),
    ("Zero Band", -0.002, False, 0.002, False),
    ("Soft Sip", 0.002, True, 0.3, True),
    ("Soft-Hard Sip Deadband", 0.3, False, 0.5, True),
    ("Hard Sip", 0.5, False, 1.0, True),
)


def study_band(v: float) -> str:
    (label,) = [name for name, lo, lo_in, hi, hi_in in STUDY_BANDS if (lo <= v if lo_in else lo < v) and (v <= hi if hi_in else v < hi)]
    return label


@given(
    st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.none(), st.integers(-3, 3), st.floats(-1.0, 1.0)), max_size=40)
)
def test_any_value_stream_yields_only_phi_or_nothing_and_garbage_never_moves(values: list) -> None:
    d = disc()
    in_blow = waiting = False
    for i, v in enumerate(values):
        out = d.step(SipPuffSample(interface="snp", pressure=v, buttons=[0, 1], origin_ns=i + 1))  # type: ignore[arg-type]
        valid = isinstance(v, (int, float)) and math.isfinite(v) and -1.0 <= v <= 1.0
        assert all(a.action in ("", "Hard Puff", "Hard Sip", "Soft Puff", "Soft Sip") for a in out)
        if not valid:
            assert [a.action for a in out] == [""]
            waiting, in_blow = waiting or in_blow, False
            continue
        label = study_band(float(v))
        if waiting and label != "Zero Band":  # a blow cut by garbage: the rest of it waits for neutral
            assert [(a.action, a.label) for a in out] == [("", "waiting for neutral")]
            continue
        in_blow, waiting = not waiting, False  # the Zero Band that ends the wait opens nothing; any other sample is in a blow
        (a,) = out
        assert a.label == label
        assert a.action == (label if label in ("Hard Puff", "Hard Sip", "Soft Puff", "Soft Sip") else "")


def test_garbage_mid_blow_never_opens_a_second_event_of_the_same_blow() -> None:
    """The reported hazard: a NaN in the middle of a hard puff ended the event and the rest of the blow switched mode again."""
    snp = load_interface("sip_and_puff")
    d, motion = snp.discretiser(), snp.motion()
    stream = [
        sample(-0.2, 0),
        sample(-0.6, 4),
        sample(-0.8, 8),
        sample(math.nan, 12),
        sample(-0.8, 16),
        sample(-0.6, 20),
        sample(-0.2, 24),
        release(28),
    ]
    from teleassist.plugins import command_of

    switches = [m.event_id for p in play(stream, d) for m in p.actions if motion.step(command_of(m), t_ns=m.origin_ns).switch]
    assert switches == [1]
    assert next(a.action for a in d.step(sample(-0.7, 40)) + d.step(release(44))) == "Hard Puff"  # the next blow works
    d.step(sample(-0.2, 50))
    d.reset(t_ns=54)  # a reset mid-blow arms the same interlock ...
    assert [(a.action, a.label) for a in d.step(sample(-0.2, 58))] == [("", "waiting for neutral")]
    assert [a.label for a in d.step(sample(0.001, 62))] == ["Zero Band"]  # ... which the Zero Band clears
    assert [a.action for a in d.step(sample(-0.2, 66))] == ["Soft Puff"]


def test_a_device_lost_and_back_mid_blow_waits_for_neutral() -> None:
    snp = load_interface("sip_and_puff")
    d = disc()
    from teleassist.plugins import DeviceState

    assert [a.action for a in d.step(sample(-0.7, 0))] == ["Hard Puff"]
    lost = snp.from_device(DeviceState(device="breeze", t_ns=4 * MS, connected=False))
    assert [a.end for a in d.step(lost)] == [False, True] and d.reset(
        t_ns=4 * MS
    ) == []  # the loss reads as a release; the reset arms the interlock
    assert [(a.action, a.label) for a in d.step(sample(-0.7, 8))] == [("", "waiting for neutral")]  # back, still blowing: nothing
    d.step(release(12))
    assert [a.action for a in d.step(sample(-0.7, 16))] == ["Hard Puff"]


def test_reset_ends_an_open_blow_once() -> None:
    d = disc()
    d.step(sample(-0.2))
    assert [(a.label, a.end) for a in d.reset(t_ns=5)] == [("reset", True)]
    assert d.reset(t_ns=6) == []
