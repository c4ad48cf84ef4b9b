"""The questionnaires in the browser: the last block's NASA-TLX with a blank, then the post-session ranking and statements.

The session is brought to the last block's TLX by the protocol core itself
(as test_session does) and written to the state folder; the service resumes
it on start, and the participant fills everything in headless Chromium.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from teleassist.bus import BusConfig, Node
from teleassist.schemas import QuestionnaireResponse, SessionEvent
from teleassist.services.study import requests

from .browser import chrome, require_browser, screenshot, shots_dir
from .conftest import SMALL, StudyProcess, Watcher, deployment
from .test_session import finish_block, nonce, start_evaluation

pytestmark = pytest.mark.slow
require_browser()
from selenium.common.exceptions import StaleElementReferenceException  # noqa: E402
from selenium.webdriver.common.by import By  # noqa: E402
from selenium.webdriver.support.ui import Select, WebDriverWait  # noqa: E402


def at_last_tlx(tmp_path: Path) -> None:
    """A session of P01 waiting for the NASA-TLX of its last block, on disk and marked active."""
    s, clock = start_evaluation(tmp_path)
    for block in range(len(s.state.blocks)):
        s.handle(requests.Advance(step="block"), clock.now)
        finish_block(s, clock)
        if block < len(s.state.blocks) - 1:
            s.handle(requests.Submit(instrument="nasa_tlx", block=block, values=[20.0] * 6, nonce=nonce()), clock.now)
    assert s.state.stage == "tlx" and s.state.block == len(s.state.blocks) - 1
    s.env.store.save(s.state)
    (tmp_path / "state" / "active").write_text("P01\n")


def test_tlx_ranking_and_statements_in_the_browser(tmp_path: Path, bus: BusConfig, session_id: str) -> None:
    at_last_tlx(tmp_path)
    table = {**SMALL, "state_dir": str(tmp_path / "state"), "model_store": str(tmp_path / "models"), "tlx_weights": True}
    with Node(service="watcher", session=session_id, bus=bus) as node:
        watcher = Watcher(node)
        study = StudyProcess(deployment(tmp_path, session_id, bus, {"study": table})).start()
        driver = chrome(tmp_path / "profile", size="1280,1000")
        try:
            watcher.wait(lambda m: any(isinstance(x, SessionEvent) and x.kind == "resume" for x in m), what="the resumed session")
            driver.get(study.url + "participant")
            wait = WebDriverWait(driver, 10, poll_frequency=0.05, ignored_exceptions=(StaleElementReferenceException,))
            wait.until(lambda d: d.find_elements(By.CSS_SELECTOR, "fieldset[data-item]"))
            assert "How was block 3?" in driver.find_element(By.CSS_SELECTOR, "#q-form h1").text
            items = driver.find_elements(By.CSS_SELECTOR, "fieldset[data-item]")
            assert [i.get_attribute("data-item") for i in items] == [
                "mental",
                "physical",
                "temporal",
                "performance",
                "effort",
                "frustration",
            ]
            chosen = {"mental": 55, "physical": 20, "temporal": 0, "performance": 100, "effort": 35}  # frustration left blank
            for item, value in chosen.items():
                driver.find_element(By.CSS_SELECTOR, f'input[name="tlx-{item}"][value="{value}"]').find_element(By.XPATH, "..").click()
            screenshot(driver, shots_dir(tmp_path) / "participant-tlx.png")
            driver.find_element(By.ID, "q-submit").click()
            msgs = watcher.wait(lambda m: any(isinstance(x, QuestionnaireResponse) for x in m), what="the TLX")
            (tlx,) = [m for m in msgs if isinstance(m, QuestionnaireResponse)]
            assert tlx.instrument == "nasa_tlx" and tlx.block == 2 and tlx.participant == "P01"
            assert tlx.values == [55.0, 20.0, 0.0, 100.0, 35.0, None], "a blank stays None, 0 stays 0"
            # the 15 pairwise comparisons of the weighted TLX (asked once, after the last block)
            wait.until(lambda d: "Which mattered more" in d.find_element(By.CSS_SELECTOR, "#q-form h1").text)
            for i in range(15):
                options = driver.find_elements(By.CSS_SELECTOR, f'input[name="pair-{i}"]')
                options[i % 2].find_element(By.XPATH, "..").click()
            driver.find_element(By.ID, "q-submit").click()
            # the ranking: every condition once per question; a repeated condition is refused on the page
            wait.until(lambda d: "Rank the three conditions" in d.find_element(By.CSS_SELECTOR, "#q-form h1").text)
            order = ["corrective", "filter", "none"]
            for item in ("preference", "intuitiveness", "helpfulness", "difficulty"):
                for rank, condition in enumerate(order if item != "difficulty" else order[::-1]):
                    Select(driver.find_element(By.NAME, f"rank-{item}-{rank}")).select_by_value(condition)
            Select(driver.find_element(By.NAME, "rank-preference-1")).select_by_value("corrective")
            driver.find_element(By.ID, "q-submit").click()
            wait.until(lambda d: "exactly once" in d.find_element(By.ID, "toasts").text)
            assert study.session()["stage"] == "post" and "ranking" not in study.session()["submitted"]
            Select(driver.find_element(By.NAME, "rank-preference-1")).select_by_value("filter")
            wait.until(lambda d: d.find_element(By.ID, "q-submit").is_enabled())
            driver.find_element(By.ID, "q-submit").click()
            wait.until(lambda d: "How much do you agree?" in d.find_element(By.CSS_SELECTOR, "#q-form h1").text)
            radios = driver.find_elements(By.CSS_SELECTOR, 'input[type="radio"][value="6"]')
            assert len(radios) == 15, "5 statements for each of the 3 conditions"
            names = [r.get_attribute("name") for r in radios]
            for name in names[1:]:
                driver.find_element(By.CSS_SELECTOR, f'input[name="{name}"][value="6"]').find_element(By.XPATH, "..").click()
            driver.find_element(By.ID, "q-submit").click()
            wait.until(lambda d: d.find_element(By.ID, "wait-title").text == "Thank you!")
            msgs = watcher.wait(lambda m: any(isinstance(x, SessionEvent) and x.kind == "end" for x in m), what="the end of the session")
            answers = {m.instrument: m for m in msgs if isinstance(m, QuestionnaireResponse)}
            assert answers["ranking"].answers == ["corrective>filter>none"] * 3 + ["none>filter>corrective"]
            assert answers["likert"].values == [None] + [6.0] * 14 and answers["likert"].items[0] == "none:efficient"
            assert sum(isinstance(m, QuestionnaireResponse) for m in msgs) == 4
            weights = answers["nasa_tlx_weights"]
            assert weights.items[0] == "mental|physical" and weights.answers[:2] == ["mental", "temporal"] and len(weights.answers) == 15
        finally:
            driver.quit()
            study.stop()
