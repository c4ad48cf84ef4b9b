"""Calibration of a joystick and a head array as of a sip-and-puff: the plugin's recipe, phases 1 and 2, the review, the store, model fit."""

from __future__ import annotations

import itertools
from pathlib import Path

import msgspec
import numpy as np
import pytest

from teleassist.cli import main
from teleassist.model.store import ModelStore
from teleassist.plugins import interface_mappings, load_interface, step_after_due
from teleassist.schemas import CalibrationPrompt, CalibrationResponse
from teleassist.services.study import requests
from teleassist.services.study.config import StudyConfig
from teleassist.services.study.core import NS, Session
from teleassist.services.study.factory import build_environment

T0 = 1_800_000_000 * NS
_n = itertools.count()


def nonce() -> str:
    return f"cal{next(_n):08d}"


def calibrate(tmp_path: Path, interface: str) -> tuple[Session, list[object], int]:
    """Phase 1 answered correctly; phase 2 answered by the plugin's generative model (impairment 0.4) through its discretiser."""
    cfg = msgspec.convert(
        {
            "state_dir": str(tmp_path / "state"),
            "model_store": str(tmp_path / "models"),
            "phase1_blocks": 1,
            "phase2_repeats": 3,
            "pause_s": 0.5,
        },
        StudyConfig,
    )
    env = build_environment(cfg, interface, bus_session="test")
    s, messages = Session.create(
        env, requests.CreateParticipant(participant="P01", interface=interface, nonce=nonce()), index=0, instance=interface, now_ns=T0
    )
    messages = list(messages)
    now = T0

    def until_prompt() -> None:
        nonlocal now
        while s.state.open is None:
            now = max(now, s.deadline())
            messages.extend(s.tick(now))

    messages += s.handle(requests.Advance(step="phase1"), now)
    f = s.env.mapping
    while s.state.stage == "phase1":
        until_prompt()
        p = s.state.open.prompt
        now += int(0.8 * NS)
        messages += s.handle(requests.Answer(prompt_id=p.prompt_id, response=f.phi(p.mode, p.target), rt_s=0.8, nonce=nonce()), now)
    messages += s.handle(requests.Advance(step="phase2"), now)
    plugin = load_interface(interface)
    disc, person = plugin.discretiser(instance=interface), plugin.generative(instance=interface, impairment=0.4)
    rng, asked = np.random.default_rng(0), 0
    while s.state.stage == "phase2":
        until_prompt()
        p = s.state.open
        asked += 1
        for x in person.attempt(p.prompt.target, t0_ns=p.shown_ns + int(0.3 * NS), hold_s=None, rng=rng):
            for m in step_after_due(disc, x):
                messages += s.on_measured(m)
        now = s.deadline()
        messages += s.tick(now)
    return s, messages, asked


@pytest.mark.parametrize("interface", ["joystick", "head_array"])
def test_the_study_calibrates_reviews_and_stores_a_model_for_every_interface(tmp_path: Path, interface: str) -> None:
    s, messages, asked = calibrate(tmp_path, interface)
    spec = load_interface(interface).spec
    shown = [m for m in messages if isinstance(m, CalibrationPrompt) and m.kind == "show" and m.phase == 2]
    assert {p.target for p in shown} == set(spec.actions) and len(shown) == asked >= 3 * len(spec.actions)  # the plugin's recipe
    view = s.review_view()
    assert view["ok"] and len(view["p_um_given_ui"]) == len(spec.actions) and view["proficiency"]["passed"]
    (announcement,) = s.handle(requests.SaveModel(nonce=nonce()), T0)
    assert announcement.interface == interface
    model = ModelStore(tmp_path / "models").load("P01", interface, mappings=interface_mappings())
    assert model.mapping.interface == spec and np.diag(model.p_um_given_ui).min() > 0.3


@pytest.mark.parametrize("interface", ["joystick", "head_array"])
def test_model_fit_messages_and_model_show_work_for_every_interface(
    tmp_path: Path, interface: str, capsys: pytest.CaptureFixture[str]
) -> None:
    _, messages, _ = calibrate(tmp_path, interface)
    lines = [msgspec.json.encode(m) for m in messages if isinstance(m, CalibrationPrompt | CalibrationResponse)]
    (tmp_path / "cal.jsonl").write_bytes(b"\n".join(lines) + b"\n")
    store = str(tmp_path / "fitted")
    argv = ["model", "fit", "messages", str(tmp_path / "cal.jsonl"), "--interface", interface, "--participant", "P09", "--store", store]
    assert main(argv) == 0
    assert "proficient" in capsys.readouterr().out
    assert main(["model", "show", f"P09/{interface}", "--store", store]) == 0
    assert f"participant P09, interface {interface}, task point_robot" in capsys.readouterr().out
    assert main(["model", "list", "--store", store]) == 0
    assert capsys.readouterr().out.splitlines()[1].split()[:2] == ["P09", interface]


def test_model_synth_makes_any_interfaces_own_model(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    store = str(tmp_path / "m")
    argv = ["model", "synth", "paper", "--eta-ui", "0.1", "--eta-um", "0.6", "--interface", "joystick", "--distortion", "interface"]
    assert main([*argv, "--attempts", "60", "--participant", "S1", "--store", store]) == 0
    model = ModelStore(Path(store)).load("S1", "joystick", mappings=interface_mappings())
    assert model.metadata.method == "synthetic:paper+interface:joystick" and model.p_um_given_ui.shape == (6, 6)
    assert main([*argv, "--attempts", "3", "--participant", "S1", "--store", store]) == 2
    assert "model synth: Expected `int` >= 10" in capsys.readouterr().err
