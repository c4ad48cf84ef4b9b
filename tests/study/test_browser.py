"""End to end in real headless Chromium: a short session from the experimenter console and the participant display.

The steps run in order on one session (module-scoped): create the participant
(after a refused id), phase 1 answered with keys 1-4, phase 2 with held keys
through the keyboard emulation, the model review and save, then one evaluation
block of two trials with the NASA-TLX, and finally ``teleassist analyze`` on the
lake. The last two need the live pipeline (adapter, inference, policy,
simulator) and the logger with the analysis package; where they are not
installed those steps skip and say so. Without Chromium and chromedriver every
step skips with the reason.

Screenshots go to ``$TELEASSIST_SCREENSHOTS`` (e.g. ``docs/screenshots``) when
set, else to the test's temporary folder.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Iterator
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import pytest
from ports import free_port

from teleassist.bus import BusConfig, Node, wait_until
from teleassist.runtime.service import service_classes
from teleassist.schemas import CalibrationResponse, MeasuredAction, QuestionnaireResponse, SipPuffSample, Stream, UserModelAnnouncement

from .browser import chrome, require_browser, screenshot, shots_dir
from .conftest import SMALL, StudyProcess, Watcher, deployment

pytestmark = pytest.mark.slow

PIPELINE_KINDS = {"adapter", "inference", "policy", "simulator"}
PIPELINE = set(service_classes()) >= PIPELINE_KINDS
LOGGER = "logger" in service_classes()
LAKE_MISSING = [
    what
    for what, there in (
        ("the logger service (branch 'lake')", "logger" in service_classes()),
        ("the analyze command (branch 'analysis')", any(ep.name == "analyze" for ep in entry_points(group="teleassist.commands"))),
    )
    if not there
]
KEYS = {"Hard Puff": "1", "Hard Sip": "2", "Soft Puff": "3", "Soft Sip": "4"}

webdriver = require_browser()
from selenium.webdriver.common.action_chains import ActionChains  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402


class Run:
    """The shared session: processes, browser windows, watcher, and what each step established."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.shots = shots_dir(tmp)
        self.done: set[str] = set()
        self.procs: list[subprocess.Popen[str]] = []

    def shot(self, name: str, *, full: bool = False) -> Path:
        return screenshot(self.driver, self.shots / f"{name}.png", full=full)

    def window(self, name: str) -> None:
        self.driver.switch_to.window(self.handles[name])

    def wait(self, predicate: Any, timeout_s: float = 15.0) -> Any:
        return WebDriverWait(self.driver, timeout_s, poll_frequency=0.05).until(lambda d: predicate())

    def text(self, css: str) -> str:
        return self.driver.find_element(By.CSS_SELECTOR, css).text


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Run]:
    tmp = tmp_path_factory.mktemp("browser")
    r = Run(tmp)
    r.session_id = "e2e" + str(os.getpid())
    r.bus = BusConfig(rendezvous=f"tcp/127.0.0.1:{free_port()}")
    table = {**SMALL, "state_dir": str(tmp / "state"), "model_store": str(tmp / "models"), "time_limit_s": 6.0, "cue": "visual"}
    services: dict[str, dict[str, Any]] = {"study": table}
    if LOGGER:
        services["logger"] = {"rotate_s": 1.0, "metrics_port": -1}
    if PIPELINE:  # the page's keys through the adapter; the simulator runs the trials the console asks for
        # Chromium, the study app and five services share two cores here: the page's key samples can be a few hundred
        # ms old before they reach the robot, which the default 0.25 s freshness limit (right for a lab PC) would shed
        # as a stop. This test is about the study's flow; tests/services test the freshness rule.
        age = {"max_input_age_s": 2.0}
        services |= {
            "adapter": {"interface": "sip_and_puff", "source": "bus", "metrics_port": -1},
            "inference": {"participant": "P01", "store": str(tmp / "models"), "metrics_port": -1, **age},
            "policy": {"metrics_port": -1, **age},
            "simulator": {
                "clock": "wall",
                "participant": "P01",
                "inter_trial_s": 0.3,
                "metrics_port": -1,
                "schedule": {"trials": "study"},
                **age,
            },
        }
    r.config = deployment(tmp, r.session_id, r.bus, services)
    with Node(service="e2e", session=r.session_id, bus=r.bus) as node:
        r.node = node
        r.watcher = Watcher(node)
        kinds = (["logger"] if LOGGER else []) + (["adapter", "inference", "policy", "simulator"] if PIPELINE else [])
        for kind in kinds:  # the logger first, so it records the session from its start
            proc = subprocess.Popen(
                [sys.executable, "-m", "teleassist", "run", kind, "--config", str(r.config)],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.STDOUT,
            )
            r.procs.append(proc)
            setattr(r, kind, proc)
            assert wait_until(lambda: any(f"/alive/{kind}/" in k for k in node.alive()), 30), f"the {kind} service did not come up"
        r.study = StudyProcess(r.config).start()
        r.driver = chrome(tmp / "profile")
        try:
            r.driver.get(r.study.url)
            r.handles = {"console": r.driver.current_window_handle}
            r.driver.switch_to.new_window("window")
            r.driver.get(r.study.url + "participant")
            r.handles["participant"] = r.driver.current_window_handle
            yield r
        finally:
            r.driver.quit()
            r.study.stop()
            for p in r.procs:
                if p.poll() is None:
                    p.terminate()
                    p.wait(15)


def console_click(run: Run, element_id: str) -> None:
    run.window("console")
    run.wait(lambda: run.driver.find_elements(By.ID, element_id) and run.driver.find_element(By.ID, element_id).is_enabled())
    run.driver.find_element(By.ID, element_id).click()


def test_1_create_a_participant_from_the_console(run: Run) -> None:
    run.window("console")
    field = run.driver.find_element(By.ID, "pid")
    field.send_keys("Jane Doe")
    run.driver.find_element(By.ID, "create-btn").click()
    run.wait(lambda: "never a name" in run.text("#toasts"))
    assert run.study.session() is None and not (run.tmp / "state" / "Jane Doe.json").exists()
    field.clear()
    field.send_keys("P01")
    run.driver.find_element(By.ID, "create-btn").click()
    run.wait(lambda: run.text("#s-participant") == "P01")
    assert "sip_and_puff" in run.text("#s-interface") and "New session" in run.text("#steps")
    run.done.add("created")


def test_1b_console_shows_service_health(run: Run) -> None:
    run.window("console")
    run.wait(lambda: "Not running" in run.text("#missing") or "All services running" in run.text("#missing"))
    text = run.text("#missing")
    assert ("simulator" in text) != PIPELINE or "All services" in text
    assert "study" in run.text("#health")
    assert ("logger" in run.text("#health")) == LOGGER and ("logger" in text) != LOGGER


def test_2_phase1_answered_on_the_participant_display(run: Run) -> None:
    assert "created" in run.done
    console_click(run, "begin-phase1")
    run.window("participant")
    f = {
        ("x", "move_p"): "Soft Puff",
        ("x", "move_n"): "Soft Sip",
        ("y", "move_p"): "Soft Puff",
        ("y", "move_n"): "Soft Sip",
        ("t", "move_p"): "Soft Sip",
        ("t", "move_n"): "Soft Puff",
    }
    answered: list[int] = []
    while len(answered) < 12:
        s = run.study.wait_for(
            lambda s: s["stage"] != "phase1" or (s["prompt"] and s["prompt"]["prompt_id"] not in answered), what="the next prompt"
        )
        if s["stage"] != "phase1":
            break
        p = s["prompt"]
        run.wait(
            lambda: (
                f"mode {({'x': 'X', 'y': 'Y', 't': 'θ'})[p['mode']]}"
                in (run.driver.find_element(By.ID, "picture").get_attribute("aria-label") or "")
            )
        )
        label = run.driver.find_element(By.ID, "picture").get_attribute("aria-label")
        expect = {
            "move_p": ("right", "up", "counter-clockwise"),
            "move_n": ("left", "down", "clockwise"),
            "mode_r": ("switch mode clockwise",) * 3,
            "mode_l": ("switch mode counter-clockwise",) * 3,
        }[p["target"]]["xyt".index(p["mode"])]
        assert expect in label, (p, label)
        if not answered:
            run.shot("participant-phase1")
        phi = {"mode_r": "Hard Puff", "mode_l": "Hard Sip"}.get(p["target"]) or f[(p["mode"], p["target"])]
        ActionChains(run.driver).send_keys(KEYS[phi]).perform()
        answered.append(p["prompt_id"])
    s = run.study.wait_for(lambda s: s["stage"] == "phase1_done", what="the proficiency check")
    assert s["phase1_check"]["passed"]
    responses = run.watcher.wait(lambda m: sum(isinstance(x, CalibrationResponse) for x in m) >= 12, what="12 phase 1 answers")
    assert sorted(r.prompt_id for r in responses if isinstance(r, CalibrationResponse)) == sorted(answered)
    run.window("console")
    run.wait(lambda: "Proficient" in run.text("#s-body"))
    run.done.add("phase1")


def test_3_phase2_with_held_keys(run: Run) -> None:
    assert "phase1" in run.done
    console_click(run, "begin-phase2")
    run.window("participant")
    measured = run.node.publisher(Stream.MEASURED, "sip_and_puff") if not PIPELINE else None
    done: set[int] = set()
    first = True
    while True:
        s = run.study.wait_for(
            lambda s: s["stage"] != "phase2" or (s["prompt"] and s["prompt"]["prompt_id"] not in done), what="the next command"
        )
        if s["stage"] != "phase2":
            break
        p = s["prompt"]
        run.wait(lambda: run.text("#p2-command") == p["target"])
        if first:
            run.shot("participant-phase2")
            first = False
        raw_before = len(run.watcher.messages(SipPuffSample))
        key = KEYS[p["target"]]
        ActionChains(run.driver).key_down(key).pause(0.6).key_up(key).perform()
        run.watcher.wait(
            lambda m: len([x for x in m if isinstance(x, SipPuffSample)]) > raw_before + 5, what="raw samples from the page keys"
        )
        if measured is not None:
            # No adapter installed: publish the measured actions an adapter makes of this blow, as a device test rig would.
            for _ in range(3):
                measured.publish(
                    MeasuredAction(interface="sip_and_puff", action=p["target"], label=p["target"], event_id=p["prompt_id"] + 1),
                    origin_ns=time.time_ns(),
                )
        done.add(p["prompt_id"])
    assert s["stage"] == "review"
    labelled = [m for m in run.watcher.messages(CalibrationResponse) if m.phase == 2]
    assert {m.response for m in labelled} >= set(KEYS), "every command was measured in its window"
    run.done.add("phase2")
    if measured is not None:
        print(
            "phase 2: the adapter service is not installed; the test published the measured actions (raw samples came from the page keys)"
        )


def test_4_review_and_save_the_model(run: Run) -> None:
    assert "phase2" in run.done
    run.window("console")
    run.wait(lambda: run.driver.find_elements(By.ID, "open-review"))
    run.driver.switch_to.new_window("window")
    run.handles["review"] = run.driver.current_window_handle
    run.driver.get(run.study.url + "review")
    run.wait(
        lambda: (
            len(run.driver.find_elements(By.CSS_SELECTOR, "#ui-maps svg")) == 3
            and run.driver.find_elements(By.CSS_SELECTOR, "#um-maps svg")
        )
    )
    assert "Proficient" in run.text("#prof") and "P01" in run.text("#who")
    cells = run.driver.find_elements(By.CSS_SELECTOR, "#ui-maps svg text")
    assert any(c.text == "0.97" for c in cells), "the true mapping dominates each row"
    run.shot("model-review", full=True)
    run.driver.find_element(By.ID, "save").click()
    run.wait(lambda: "Saved as P01/sip_and_puff/1" in run.text("#saved"))
    (ann,) = run.watcher.wait(
        lambda m: any(isinstance(x, UserModelAnnouncement) for x in m), what="the model announcement"
    ) and run.watcher.messages(UserModelAnnouncement)
    assert ann.participant == "P01" and (run.tmp / "models" / "P01" / "sip_and_puff" / "v0001.json").is_file()
    run.window("console")
    run.wait(lambda: "Saved as" in run.text("#s-body"))
    run.driver.execute_script("window.scrollTo(0, 0)")
    run.shot("console-review", full=True)
    run.done.add("model")


def test_5_one_evaluation_block_and_its_tlx(run: Run) -> None:
    """Two trials run by the simulator, driven from the page's keys through adapter, inference and policy; then the TLX."""
    assert "model" in run.done
    if not PIPELINE:
        pytest.skip(
            f"evaluation block skipped: the pipeline services {', '.join(sorted(PIPELINE_KINDS - set(service_classes())))} are not installed"
        )
    console_click(run, "begin-evaluation")
    console_click(run, "start-block")
    condition = run.study.session()["condition"]
    run.window("participant")
    first = run.study.wait_for(lambda s: s["running"] != "", what="the first trial to be sent")["running"]
    run.wait(lambda: not run.driver.find_element(By.ID, "wait").is_displayed() and run.text("#mode-value") in ("X", "Y", "θ"), 15)
    start_mode = run.text("#mode-value")
    ActionChains(run.driver).key_down("1").pause(0.4).key_up("1").perform()  # a hard puff: switch mode clockwise
    run.wait(lambda: run.text("#mode-value") != start_mode, 5)
    before = run.driver.execute_script("return window.studyView && document.getElementById('elapsed').textContent")
    ActionChains(run.driver).key_down("3").pause(1.0).key_up("3").perform()  # a soft puff held: motion along the new mode
    assert float(run.text("#elapsed")) > float(before), "the trial timer runs"
    run.shot("participant-trial")
    commands = run.study.wait_for(lambda s: len(s["results"]) >= 1, timeout_s=20, what="the first trial's end")
    assert commands["results"][0]["trial_id"] == first
    s = run.study.wait_for(lambda s: s["stage"] == "tlx", timeout_s=25, what="the end of the block")
    assert [r["condition"] for r in s["results"]] == [condition, condition] and len({r["trial_id"] for r in s["results"]}) == 2
    trial_events = [m for m in run.watcher.messages() if type(m).__name__ == "TrialControl"]
    assert [m.action for m in trial_events] == ["start", "start"]
    # the NASA-TLX for the block, one scale left blank
    run.wait(lambda: run.driver.find_elements(By.CSS_SELECTOR, "fieldset[data-item]"))
    for item, value in {"mental": 40, "physical": 15, "temporal": 30, "performance": 25, "effort": 45}.items():
        run.driver.find_element(By.CSS_SELECTOR, f'input[name="tlx-{item}"][value="{value}"]').find_element(By.XPATH, "..").click()
    run.driver.find_element(By.ID, "q-submit").click()
    (tlx,) = run.watcher.wait(lambda m: any(isinstance(x, QuestionnaireResponse) for x in m), what="the TLX") and run.watcher.messages(
        QuestionnaireResponse
    )
    assert tlx.values == [40.0, 15.0, 30.0, 25.0, 45.0, None] and tlx.block == 0 and tlx.condition == condition
    run.study.wait_for(lambda s: s["stage"] == "evaluation" and s["block"] == 1, what="the next block")
    run.done.add("tlx")


def test_6_the_session_landed_in_the_lake(run: Run) -> None:
    """Calibration, the model announcement and the session events are in the lake, recorded by the logger from the bus."""
    assert "model" in run.done
    if not LOGGER:
        pytest.skip("lake check skipped: the logger service is not installed")
    from teleassist.analysis.views import connect

    run.study.stop()  # the session's last messages are out; the logger lands what it holds when it stops
    run.logger.terminate()
    assert run.logger.wait(30) == 0
    con = connect(run.tmp / "lake")
    q = lambda sql: con.execute(sql, [run.session_id]).fetchall()  # noqa: E731
    counts = dict(q("select type, count(*) from calibration where session = ? and participant = 'P01' group by type"))
    prompts = [m for m in run.watcher.messages() if type(m).__name__ == "CalibrationPrompt"]
    responses = [m for m in run.watcher.messages(CalibrationResponse)]
    assert counts == {"calibration_prompt": len(prompts), "calibration_response": len(responses)}
    assert q("select participant, interface, version from user_models where session = ?") == [("P01", "sip_and_puff", "1")]
    assert [k for (k,) in q("select kind from session_events where session = ? order by t_ns")][:1] == ["start"]
    assert q("select count(*) from raw_samples where session = ? and interface = 'sip_and_puff'")[0][0] == len(
        run.watcher.messages(SipPuffSample)
    )
    run.done.add("lake")


def test_7_analyze_finds_the_session_in_the_lake(run: Run) -> None:
    if LAKE_MISSING:
        pytest.skip(f"teleassist analyze skipped: {' and '.join(LAKE_MISSING)} not installed yet")
    if not PIPELINE:
        pytest.skip("teleassist analyze skipped: it needs the evaluation block's trials and TLX, which need the pipeline services")
    assert {"tlx", "lake"} <= run.done
    out = run.tmp / "analysis"
    done = subprocess.run(
        [sys.executable, "-m", "teleassist", "analyze", "--lake", str(run.tmp / "lake"), "--out", str(out), "--no-figures"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 0, done.stderr
    import csv

    trials = [r for r in csv.DictReader((out / "trials.csv").open()) if r["participant"] == "P01"]
    results = run.watcher.messages(QuestionnaireResponse)
    assert len(trials) == 2 and {r["block"] for r in trials} == {"0"} and {r["condition"] for r in trials} == {results[0].condition}
    tlx = [r for r in csv.DictReader((out / "tlx.csv").open()) if r["participant"] == "P01"]
    assert len(tlx) == 1 and tlx[0]["condition"] == results[0].condition
