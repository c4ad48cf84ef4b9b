"""Headless Chromium for the study's browser tests: the system Chromium and chromedriver, driven by selenium."""

from __future__ import annotations

import base64
import os
import shutil
from pathlib import Path
from typing import Any

import pytest

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
DRIVER = shutil.which("chromedriver")
MISSING = "Chromium or chromedriver not found: install the Debian packages 'chromium' and 'chromium-driver' (.ci/run does) to run the browser tests"


def require_browser() -> Any:
    """The selenium webdriver module, or a module-level skip that says what is missing."""
    if not (CHROMIUM and DRIVER):
        pytest.skip(MISSING, allow_module_level=True)
    return pytest.importorskip("selenium.webdriver", reason="selenium is not installed (pip install -e '.[test]')")


def chrome(profile: Path, *, size: str = "1280,900") -> Any:
    """A new headless Chromium with an empty profile, no network chatter and (as root) no sandbox."""
    from selenium import webdriver

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for flag in (
        "--headless=new",
        "--disable-gpu",
        "--disable-quic",
        "--no-first-run",
        "--disable-background-networking",
        "--disable-component-update",
        "--disable-sync",
        f"--window-size={size}",
        f"--user-data-dir={profile}",
    ):
        opts.add_argument(flag)
    opts.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    if os.geteuid() == 0:
        opts.add_argument("--no-sandbox")  # Chromium refuses to run as root with its sandbox
    return webdriver.Chrome(options=opts, service=webdriver.ChromeService(executable_path=DRIVER))


def screenshot(driver: Any, path: Path, *, full: bool = False) -> Path:
    """A PNG of the page; ``full`` captures the whole page, not only the viewport (through CDP)."""
    if full:
        size = driver.execute_cdp_cmd("Page.getLayoutMetrics", {})["cssContentSize"]
        clip = {"x": 0, "y": 0, "width": size["width"], "height": min(size["height"], 2400), "scale": 1}
        data = driver.execute_cdp_cmd("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True, "clip": clip})["data"]
        path.write_bytes(base64.b64decode(data))
    else:
        driver.save_screenshot(str(path))
    assert path.stat().st_size > 5000, f"{path} looks empty"
    return path


def shots_dir(tmp: Path) -> Path:
    """Where screenshots go: ``$TELEASSIST_SCREENSHOTS`` (e.g. docs/screenshots) or the test's temporary folder."""
    folder = Path(os.environ.get("TELEASSIST_SCREENSHOTS") or tmp / "screenshots")
    folder.mkdir(parents=True, exist_ok=True)
    return folder
