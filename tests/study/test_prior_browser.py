"""In headless Chromium: phase 2 with the population prior from the console, the stopping rule on screen, the partial model, and the freeze.

Phase 1 is answered through the API (the console flow of phase 1 is covered
by test_browser); phase 2's samples are measured actions published on the
bus as the adapter would. The console then shows the stopping rule after
every prompt, ends phase 2 on the experimenter's click, the review page says
"Partial calibration", and in the evaluation the console's freeze button
publishes an AdaptationControl for the inference service.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from teleassist.bus import BusConfig, Node
from teleassist.model.noise import synthetic_model
from teleassist.model.store import ModelStore
from teleassist.model.user_model import ModelMetadata, UserModel
from teleassist.model.vocabulary import SNP_POINT_ROBOT
from teleassist.schemas import AdaptationControl, MeasuredAction, Stream

from .browser import chrome, require_browser, screenshot, shots_dir
from .conftest import SMALL, StudyProcess, Watcher, deployment

pytestmark = pytest.mark.slow
require_browser()
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402


def _pool(store: Path) -> None:
    for k in range(2):
        m = synthetic_model("paper", 0.05, 0.2, seed=k, participant=f"Q{k}", mapping=SNP_POINT_ROBOT)
        meta = ModelMetadata(method="time-weighted", smoothing=0.01, prompts=dict.fromkeys(SNP_POINT_ROBOT.interface.actions, 15))
        ModelStore(store).save(UserModel(m.participant, m.mapping, m.p_ui_given_a, m.p_um_given_ui, meta))


def _until(study: StudyProcess, predicate, timeout_s: float = 20.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        s = study.get("/api/state")["session"]
        if predicate(s):
            return s
        time.sleep(0.05)
    raise AssertionError(f"the session did not get there in {timeout_s} s: {study.get('/api/state')['session']}")


def test_phase2_with_the_prior_shows_the_stopping_rule_and_ends_in_a_partial_model(tmp_path: Path, bus: BusConfig, session_id: str) -> None:
    _pool(tmp_path / "models")
    table = {
        **SMALL,
        "state_dir": str(tmp_path / "state"),
        "model_store": str(tmp_path / "models"),
        "prior": "store",
        "prior_prompts": 1,
        "phase2_repeats": 6,
        "phase2_window_s": 1.0,
    }
    study = StudyProcess(deployment(tmp_path, session_id, bus, {"study": table})).start()
    driver = chrome(tmp_path / "profile")
    shots = shots_dir(tmp_path)
    n = 0

    def post(body: dict) -> None:
        nonlocal n
        n += 1
        status, reply = study.post(
            {**body, "nonce": f"prior{n:05d}"} if body["type"] in ("answer", "save_model", "create_participant") else body
        )
        assert status == 200, reply

    def text(element_id: str) -> str:
        """The element's text, read in one script call (the console re-renders on every state push, so a held element goes stale)."""
        return driver.execute_script(f"const e = document.getElementById('{element_id}'); return e ? e.textContent : '';")

    def click(element_id: str) -> None:
        driver.execute_script(f"document.getElementById('{element_id}').click();")

    try:
        with (
            Node(service="adapter", instance="test-adapter", session=session_id, bus=bus) as node,
            Node(service="watcher", session=session_id, bus=bus) as watching,
        ):
            watcher = Watcher(watching)
            measured = node.publisher(Stream.MEASURED, "sip_and_puff")
            assert measured.wait_matched(10)
            post({"type": "create_participant", "participant": "P05", "interface": "sip_and_puff"})
            post({"type": "advance", "step": "phase1"})
            while True:  # phase 1 through the API: the right answer to every prompt
                s = _until(study, lambda s: s["prompt"] is not None or s["stage"] == "phase1_done")
                if s["stage"] == "phase1_done":
                    break
                p = s["prompt"]
                post({"type": "answer", "prompt_id": p["prompt_id"], "response": SNP_POINT_ROBOT.phi(p["mode"], p["target"]), "rt_s": 0.5})
                _until(study, lambda s, pid=p["prompt_id"]: s["prompt"] is None or s["prompt"]["prompt_id"] != pid)
            driver.get(study.url)
            wait = WebDriverWait(driver, 15, poll_frequency=0.05)
            wait.until(lambda d: text("begin-phase2-prior"))
            click("begin-phase2-prior")
            event = 0
            while True:  # phase 2: blow the prompted command once in each window, as measured by the adapter
                s = _until(study, lambda s: s["prompt"] is not None or s["stage"] == "review")
                if s["stage"] == "review":
                    break
                p, event = s["prompt"], event + 1
                for _ in range(3):
                    t = time.time_ns()
                    measured.publish(
                        MeasuredAction(interface="sip_and_puff", action=p["target"], label=p["target"], event_id=event, magnitude=0.3),
                        origin_ns=t,
                    )
                    time.sleep(0.02)
                wait.until(lambda d: text("stopping"))
                if event == 4:
                    screenshot(driver, shots / "console-phase2-prior.png")
                    rule = text("stopping")
                    assert "expected change" in rule and "Soft Puff" in rule
                if event == 6:
                    click("stop-phase2")  # the experimenter ends it: the prompt on screen finishes
                _until(study, lambda s, pid=p["prompt_id"]: s["prompt"] is None or s["prompt"]["prompt_id"] != pid)
            wait.until(lambda d: text("partial"))
            screenshot(driver, shots / "console-review-partial.png")
            driver.get(study.url + "review")
            wait.until(lambda d: "Partial calibration" in text("calibration"))
            assert "prior of 2 model(s)" in text("calibration")
            screenshot(driver, shots / "review-partial.png", full=True)
            post({"type": "save_model"})
            post({"type": "advance", "step": "evaluation"})
            driver.get(study.url)
            wait.until(lambda d: text("adaptation") == "Freeze adaptation")
            click("adaptation")
            wait.until(lambda d: text("adaptation") == "Resume adaptation")
            watcher.wait(lambda ms: any(isinstance(m, AdaptationControl) for m in ms), what="the freeze")
            [control] = watcher.messages(AdaptationControl)
            assert (control.participant, control.interface, control.frozen) == ("P05", "sip_and_puff", True)
            assert "control/adaptation" in " ".join(watcher.keys())
            saved = ModelStore(tmp_path / "models").load("P05", "sip_and_puff")
            assert saved.metadata.calibration == "partial"
    finally:
        driver.quit()
        study.stop()
