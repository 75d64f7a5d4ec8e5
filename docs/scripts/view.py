"""The screenshot of ``auvtrack view`` in the README and docs/live.md (docs/images/view.png).

The BlueROV2 Heavy survey (``auvtrack run bluerov2_survey``) drawn by ``auvtrack view``, opened in
headless Chromium (Debian's chromium and chromium-driver, driven by selenium) with its slider at
80 % of the run.  Give a results file to skip the run:

Run: python docs/scripts/view.py [RESULT.nc]          (about 4 minutes on 2 cores with the run)
"""

import sys
import tempfile
import time
from pathlib import Path

from auvtrack.cli.main import main

DOCS = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(DOCS.parent / "tests"))
from browser import PLOT_READY, start_browser, wait_for  # noqa: E402


def shoot(result: Path, out: Path) -> None:
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    page = result.with_name("view.html")
    assert main(["view", str(result), "--out", str(page)]) == 0
    driver = start_browser(1400, 900)
    try:
        driver.get(page.as_uri())
        wait_for(driver, PLOT_READY, what="the view")
        rail = driver.find_element(By.CSS_SELECTOR, "rect.slider-rail-rect")
        ActionChains(driver).move_to_element_with_offset(rail, int(0.3 * rail.size["width"]), 0).click().perform()
        wait_for(driver, "return document.getElementById('view').dataset.frame !== '0';", what="the slider")
        driver.execute_script("window.scrollTo(0, 0);")
        time.sleep(1.0)
        driver.save_screenshot(str(out))
    finally:
        driver.quit()
    print(f"wrote {out}")


if __name__ == "__main__":
    target = DOCS / "images" / "view.png"
    if len(sys.argv) > 1:
        shoot(Path(sys.argv[1]), target)
    else:
        with tempfile.TemporaryDirectory() as tmp:
            assert main(["run", "bluerov2_survey", "--out", f"{tmp}/survey", "--no-figures"]) == 0
            shoot(Path(tmp) / "survey" / "result.nc", target)
