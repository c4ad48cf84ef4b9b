"""Synthesised sip-and-puff blows: they threshold back to their φm, pass through the soft band when hard, and end properly."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from teleassist.model.vocabulary import SIP_AND_PUFF, InterfaceSpec
from teleassist.schemas import Stream, decoder, encode
from teleassist.synthetic.pressure import BlowShape, SipPuffDevice, blow_trace
from teleassist.task import NO_INPUT, PointRobot, RobotInput, make_trial


def band(p: float) -> str:
    """The 2020 study's thresholds (fixture README §2), written out independently of the synthesiser."""
    side = "Sip" if p > 0 else "Puff"
    m = abs(p)
    if m < 0.002:
        return "Zero Band"
    if m <= 0.3:
        return f"Soft {side}"
    if m <= 0.5:
        return f"Soft-Hard {side} Deadband"
    return f"Hard {side}"


def runs(labels: list[str]) -> list[str]:
    return [x for i, x in enumerate(labels) if i == 0 or labels[i - 1] != x]


@settings(max_examples=80, deadline=None)
@given(phi=st.sampled_from(SIP_AND_PUFF.actions), seed=st.integers(0, 2**32 - 1))
def test_a_blow_thresholds_back_to_its_measured_action(phi: str, seed: int) -> None:
    trace = blow_trace(phi, np.random.default_rng(seed))
    labels = [band(p) for p in trace.pressure]
    side = phi.split()[1]
    commands = [x for x in labels if x != "Zero Band"]
    assert commands, "a blow carries a command"
    if phi.startswith("Soft"):
        assert set(commands) == {phi}
    else:
        # up through soft and deadband to hard, and back down the same way
        assert runs(commands) == [f"Soft {side}", f"Soft-Hard {side} Deadband", phi, f"Soft-Hard {side} Deadband", f"Soft {side}"]
    assert all((p <= 0) if side == "Puff" else (p >= 0) for p in trace.pressure)
    # the device's framing: button closes at zero, samples only on change, zero then "input stopped"
    assert trace.pressure[0] == 0 and trace.pressure[-2] == 0 and trace.pressure[-1] == 0
    assert trace.buttons[:-1].tolist() == [[1, 0] if side == "Puff" else [0, 1]] * (len(trace.t_s) - 1)
    assert trace.buttons[-1].tolist() == [0, 0]
    assert np.all(np.diff(trace.pressure[:-1]) != 0)
    assert np.all(np.diff(trace.t_s) > 0) and np.all(np.abs(trace.pressure) <= 1)
    polls = trace.t_s[:-1] * 500
    assert np.allclose(polls, np.round(polls), atol=1e-6)


def test_hold_time_override_and_seeded_reproducibility() -> None:
    a = blow_trace("Soft Sip", np.random.default_rng(5), hold_s=2.0)
    b = blow_trace(3, np.random.default_rng(5), hold_s=2.0)  # index 3 is Soft Sip in canonical order
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert a.t_s[-1] >= 2.0
    with pytest.raises(ValueError, match="hold_s"):
        blow_trace("Soft Sip", np.random.default_rng(5), hold_s=-1.0)


def test_samples_are_valid_bus_messages() -> None:
    trace = blow_trace("Hard Puff", np.random.default_rng(1))
    samples = trace.samples("snp0", t0_ns=1_700_000_000_000_000_000, device="breeze-0")
    dec = decoder(Stream.RAW)
    back = [dec.decode(encode(s)) for s in samples]
    assert back == samples
    assert [s.t_ns for s in back] == sorted(s.t_ns for s in back) and back[0].origin_ns == back[0].t_ns
    assert back[-1].buttons == [0, 0] and back[0].interface == "snp0"


def test_device_levels_and_validation() -> None:
    device = SipPuffDevice()
    assert device.levels[0] == 0 and device.levels[-1] == 1.0 and len(device.levels) == 94
    assert device.levels[1] < 0.002 < device.levels[2]  # the lowest level reads as zero band
    assert device.levels[device.quantise(0.25)] == pytest.approx(0.25, abs=device.level_step / 2)
    with pytest.raises(ValueError):
        SipPuffDevice(level_step=0.02)
    with pytest.raises(ValueError):
        BlowShape(level=(0.3, 0.2), saturate=0.0, rise_rate=(1, 2), fall_rate=(1, 2), hold_s=(0, 1))
    with pytest.raises(ValueError, match="not a sip-and-puff action"):
        blow_trace("Left", np.random.default_rng(0), interface=InterfaceSpec("joystick", ("Hard Puff", "Left")))


def test_a_hard_puff_trace_switches_the_robot_once_and_its_soft_passes_move_it_only_before_the_switch() -> None:
    """Thresholding a synthesised hard puff and holding each label until the next sample, like an adapter and simulator do."""
    robot = PointRobot(make_trial(turns=1, start_mode="y"))  # x first, towards -x; Hard Puff switches y -> t
    trace = blow_trace("Hard Puff", np.random.default_rng(4))
    s = robot.reset()
    held, switched_at = NO_INPUT, None
    for i, (t, p) in enumerate(zip(trace.t_s, trace.pressure)):
        end = i == len(trace.t_s) - 1
        label = band(p)
        held = SIP_AND_PUFF.index(label) if label in SIP_AND_PUFF.actions else NO_INPUT
        next_t = trace.t_s[i + 1] if not end else t + 0.01
        while s.elapsed_s < next_t:
            s = robot.step(s, RobotInput(held, event_id=1, end=end))
            if s.mode_switches and switched_at is None:
                switched_at = (s.x, s.y)
    assert s.mode_switches == 1 and s.locked_event == -1
    assert (s.x, s.y) == switched_at  # the ramp down through the soft band did not move it
    assert s.y == robot.trial.start[1]
