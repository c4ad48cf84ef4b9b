"""The participant display renders what the bus says: trial geometry, robot pose, mode, timer and the assistance cue.

The test publishes the messages the simulator and the policy publish
(TrialEvent, RobotState, AssistanceDecision) and reads the page back in
headless Chromium: text, and canvas pixels where the robot and the goal
must be drawn.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from teleassist.bus import BusConfig, Node
from teleassist.schemas import AssistanceDecision, RobotState, Stream, TrialEvent
from teleassist.task.trial import make_trial

from .browser import chrome, require_browser, screenshot, shots_dir
from .conftest import SMALL, StudyProcess, deployment

pytestmark = pytest.mark.slow
require_browser()
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402


def test_the_display_draws_the_trial_the_robot_its_mode_timer_and_cue(tmp_path: Path, bus: BusConfig, session_id: str) -> None:
    table = {**SMALL, "state_dir": str(tmp_path / "state"), "model_store": str(tmp_path / "models"), "cue": "visual"}
    study = StudyProcess(deployment(tmp_path, session_id, bus, {"study": table})).start()
    driver = chrome(tmp_path / "profile")
    try:
        status, _ = study.post({"type": "create_participant", "participant": "P09", "interface": "sip_and_puff", "nonce": "view00001"})
        assert status == 200
        driver.get(study.url + "participant")
        wait = WebDriverWait(driver, 10, poll_frequency=0.05)
        wait.until(lambda d: d.find_element(By.ID, "wait-title").text == "Please wait")
        trial = make_trial(turns=3, corner="bottom_right", direction="x", start_mode="t", turn_corner=2)
        with Node(service="simulator", instance="sim-view", session=session_id, bus=bus) as node:
            events = node.publisher(Stream.TRIAL, "simulator")
            states = node.publisher(Stream.STATE, "simulator")
            decisions = node.publisher(Stream.DECISION, "sip_and_puff")
            assert events.wait_matched(5) and states.wait_matched(5) and decisions.wait_matched(5)
            events.publish(
                TrialEvent(kind="start", trial_id="view.1", participant="P09", condition="filter", block=0, config=trial.to_json())
            )
            x, y = trial.waypoints[1][0], trial.waypoints[1][1] + 2.5  # halfway up the second segment
            states.publish(RobotState(trial_id="view.1", x=x, y=y, theta=0.0, mode="y", elapsed_s=12.34, moving=True))
            wait.until(lambda d: d.find_element(By.ID, "mode-value").text == "Y")
            assert not driver.find_element(By.ID, "wait").is_displayed(), "a running trial shows the world"
            assert driver.find_element(By.ID, "elapsed").text == "12.3" and driver.find_element(By.ID, "limit").text == "50"
            robot = driver.execute_script(f"return window.studyView.pixel({x}, {y})")
            gx, gy = trial.goal
            goal = driver.execute_script(f"return window.studyView.pixel({gx}, {gy})")
            corner = driver.execute_script("return window.studyView.pixel({:f}, {:f})".format(*trial.waypoints[2]))
            assert robot[:3] == [249, 115, 22], "the robot (orange) is drawn at its position"
            assert goal[1] > goal[0] and goal[1] > 100, "the goal pose is drawn in green"
            assert corner[0] > 150 and corner[2] > 150 and corner[1] < corner[0], "the turn corner is violet"
            decisions.publish(
                AssistanceDecision(
                    interface="sip_and_puff",
                    event_id=4,
                    policy="filter",
                    epsilon=0.9,
                    measured="Hard Puff",
                    inferred="Soft Puff",
                    entropy=0.3,
                    outcome="filtered",
                    output="",
                )
            )
            wait.until(lambda d: d.find_element(By.ID, "cue").text == "Command blocked")
            screenshot(driver, shots_dir(tmp_path) / "participant-trial.png")
            decisions.publish(
                AssistanceDecision(
                    interface="sip_and_puff", event_id=4, policy="filter", epsilon=0.9, measured="Hard Puff", outcome="filtered", output=""
                )
            )
            decisions.publish(
                AssistanceDecision(
                    interface="sip_and_puff",
                    event_id=5,
                    policy="corrective",
                    epsilon=0.9,
                    measured="Hard Puff",
                    inferred="Soft Puff",
                    outcome="corrected",
                    output="Soft Puff",
                )
            )
            wait.until(lambda d: d.find_element(By.ID, "cue").text == "Corrected to Soft Puff")
            states.publish(RobotState(trial_id="view.1", x=gx, y=gy, theta=math.pi / 2, mode="t", elapsed_s=30.0))
            wait.until(lambda d: d.find_element(By.ID, "mode-value").text == "θ")
            events.publish(TrialEvent(kind="end", trial_id="view.1", participant="P09", time_s=30.0, success=True))
            wait.until(lambda d: d.find_element(By.ID, "wait").is_displayed())
    finally:
        driver.quit()
        study.stop()
