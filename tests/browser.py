"""Headless Chromium for the page tests: Debian's ``chromium`` and ``chromium-driver``, driven by selenium.

Where the browser is absent the tests skip with a reason naming the packages, unless
``AUVTRACK_REQUIRE_BROWSER=1`` (set by .ci/run, which installs them): then its absence fails.
"""

from __future__ import annotations

import io
import os
import shutil
import time

import numpy as np
import pytest

CHROMIUM = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser"), "/usr/bin/chromium")
                 if p and os.path.exists(p)), None)
CHROMEDRIVER = next((p for p in (shutil.which("chromedriver"), "/usr/bin/chromedriver") if p and os.path.exists(p)),
                    None)


def _missing() -> str | None:
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed (the 'test' extra)"
    if CHROMIUM is None or CHROMEDRIVER is None:
        return "headless Chromium is not installed (Debian: apt-get install chromium chromium-driver)"
    return None


def start_browser(width: int = 1400, height: int = 900):
    """A headless Chromium driver, or a skip (a failure under AUVTRACK_REQUIRE_BROWSER=1)."""
    why = _missing()
    if why is not None:
        if os.environ.get("AUVTRACK_REQUIRE_BROWSER") == "1":
            pytest.fail(f"AUVTRACK_REQUIRE_BROWSER=1 but {why}")
        pytest.skip(why)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
                f"--window-size={width},{height}", "--no-first-run", "--disable-extensions"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    driver.set_script_timeout(120)            # a shared machine renders WebGL in software: slowly
    driver.set_page_load_timeout(180)
    return driver


def wait_for(driver, script: str, timeout: float = 180.0, what: str = "the page"):
    """Poll ``script`` (JavaScript returning a value) until it is truthy; its value.  A page too busy to answer
    (a script timeout) is asked again until ``timeout``."""
    from selenium.common.exceptions import TimeoutException

    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            value = driver.execute_script(script)
        except TimeoutException:
            continue
        if value:
            return value
        time.sleep(0.2)
    raise AssertionError(f"{what}: not ready after {timeout:g} s ({script})")


PLOT_READY = "var g = document.getElementById('view'); return !!(g && g._fullLayout && g.data && g.data.length);"


def console_errors(driver) -> list[str]:
    """The page's console messages of level SEVERE (errors, uncaught exceptions)."""
    return [entry["message"] for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]


def screenshot(driver) -> np.ndarray:
    """The window as an (h, w, 3) uint8 array."""
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(driver.get_screenshot_as_png())).convert("RGB"))


def drawn_fraction(image: np.ndarray) -> float:
    """The fraction of pixels that differ from the most common colour (the background)."""
    flat = image.reshape(-1, 3)
    colours, counts = np.unique(flat, axis=0, return_counts=True)
    return 1.0 - counts.max() / len(flat)
