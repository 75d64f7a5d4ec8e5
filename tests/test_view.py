"""``auvtrack view``: one self-contained HTML page of a run, checked in headless Chromium.

The page's vehicle is checked against the run's own file: at the slider's frame k it is
drawn at eta(k), read back with the result loader, and its body x axis points along the
heading that the rotation matrix gives (yaw 90 deg: east).
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest
from browser import PLOT_READY, console_errors, drawn_fraction, screenshot, start_browser, wait_for

pytest.importorskip("plotly")

SCENARIO = """
name = "view test"
[vehicle]
name = "paper-auv"
[mission]
waypoints = [[0.0, 0.0, 2.0, 0.0], [8.0, 0.0, 2.0, 1.0], [14.0, 6.0, 4.0, 1.0], [20.0, 6.0, 4.0, 0.0]]
[controller]
T = 0.1
pd_eigenvalues = 0.9
law = "sampled"
[controller.observer]
order = 4
eigenvalues = 0.9
[plant]
kind = "rk4"
"""


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    from auvtrack.cli.main import main

    folder = tmp_path_factory.mktemp("view")
    scenario = folder / "view.toml"
    scenario.write_text(SCENARIO, encoding="utf-8")
    assert main(["run", str(scenario), "--out", str(folder / "run"), "--no-figures"]) == 0
    return folder / "run" / "result.nc"


@pytest.fixture(scope="module")
def page(run_file):
    from auvtrack.cli.main import main

    out = run_file.parent / "view.html"
    assert main(["view", str(run_file), "--out", str(out)]) == 0
    return out


# ---------------------------------------------------------------------------------------------
# the page's parts
# ---------------------------------------------------------------------------------------------

def test_frames_are_evenly_spaced_with_the_ends():
    from auvtrack.plots.view import view_frames

    idx = view_frames(1001, 200)
    assert len(idx) == 200 and idx[0] == 0 and idx[-1] == 1000
    assert np.ptp(np.diff(idx)) <= 1                            # 1000 / 199 = 5.03: steps of 5 and 6
    assert view_frames(7, 200).tolist() == list(range(7))       # fewer samples than frames: each one


@pytest.mark.parametrize("angles, tip", [
    # the body x axis in NED is the first column of R(phi, theta, psi) (Fossen 2011, eq. 2.18):
    # (cos psi cos theta, sin psi cos theta, -sin theta); in the scene (east, north, depth)
    ((0.0, 0.0, 0.0), (0.0, 1.0, 0.0)),                         # heading north
    ((0.0, 0.0, math.pi / 2), (1.0, 0.0, 0.0)),                 # heading east
    ((0.0, math.pi / 2, 0.0), (0.0, 0.0, -1.0)),                # nose up: toward the surface
])
def test_the_vehicle_is_drawn_as_its_body_axes(angles, tip):
    from auvtrack.plots.view import body_axes

    eta = np.array([3.0, -2.0, 5.0, *angles])
    axes = body_axes(eta, 2.0)
    start = (axes["x"][0], axes["y"][0], axes["z"][0])
    end = (axes["x"][1], axes["y"][1], axes["z"][1])
    assert start == pytest.approx((-2.0, 3.0, 5.0))             # east, north, depth of the position
    assert np.subtract(end, start) == pytest.approx(2.0 * np.array(tip), abs=1e-12)
    assert axes["x"][2] is None and len(axes["x"]) == 9         # three segments
    assert axes["line_color"][0] == "#d62728"                   # x red, y green, z blue


def test_a_vehicle_with_thrusters_shows_each_thruster_s_thrust(run_file):
    from auvtrack.io.results import load_result
    from auvtrack.plots.view import THRUST_TITLE, view_html

    result = load_result(run_file)
    n = len(result.tau)
    with_thrusters = dataclasses.replace(result, thrust=np.tile([1.0, -2.0], (n, 1)), pwm=np.full((n, 2), 1500.0),
                                         thruster_names=["port", "starboard"])
    html = view_html(with_thrusters, np.zeros((0, 4)))
    assert THRUST_TITLE in html and '"name":"port"' in html and '"name":"starboard"' in html


def test_a_diverged_run_is_drawn_until_it_diverged(run_file):
    from auvtrack.io.results import load_result
    from auvtrack.plots.view import view_html

    result = load_result(run_file)
    eta = result.eta.copy()
    eta[50:] = np.nan
    html = view_html(dataclasses.replace(result, eta=eta, diverged=True), np.zeros((0, 4)), title="x")
    assert f"diverged at t = {result.t[50]:.1f} s" in html
    eta[:] = np.nan
    with pytest.raises(ValueError, match="no finite sample"):
        view_html(dataclasses.replace(result, eta=eta), np.zeros((0, 4)))


def test_the_page_is_one_file_that_needs_no_network(page):
    html = page.read_text(encoding="utf-8")
    assert len(html) > 1_000_000                                 # plotly.js itself is in it (about 4.6 MB)
    assert "Plotly.newPlot" in html
    sources = re.findall(r"<script[^>]*\bsrc=", html) + re.findall(r"<link[^>]*\bhref=\"https?:", html)
    assert sources == []                                         # no script or style from elsewhere


@pytest.mark.parametrize("args, words", [
    (["--out", "view.png"], "ending in .html"),
    (["--out", "missing/view.html"], "does not exist"),
])
def test_a_bad_view_option_is_one_line(run_file, tmp_path, capsys, monkeypatch, args, words):
    from auvtrack.cli.main import main

    monkeypatch.chdir(tmp_path)
    assert main(["view", str(run_file), *args]) == 2
    err = [line for line in capsys.readouterr().err.splitlines() if not line.startswith("auvtrack: compiling")]
    assert len(err) == 1 and words in err[0]


def test_a_missing_results_file_is_one_line(tmp_path, capsys):
    from auvtrack.cli.main import main

    assert main(["view", str(tmp_path / "none.nc")]) == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and "none.nc" in err[0]


# ---------------------------------------------------------------------------------------------
# the page in headless Chromium
# ---------------------------------------------------------------------------------------------

VEHICLE = "var g = document.getElementById('view'); return [g.data[3].x[0], g.data[3].y[0], g.data[3].z[0]];"


@pytest.mark.timeout(600)
def test_the_page_loads_draws_and_its_slider_moves_the_vehicle(page, run_file):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By

    from auvtrack.io.results import load_result

    result = load_result(run_file)
    driver = start_browser()
    try:
        driver.get(page.as_uri())
        wait_for(driver, PLOT_READY, what="the view")
        wait_for(driver, "return document.getElementById('view').dataset.frame === '0';", what="frame 0")
        first = screenshot(driver)
        assert drawn_fraction(first) > 0.05                    # not a blank page
        assert driver.execute_script(VEHICLE) == pytest.approx([result.eta[0, 1], result.eta[0, 0],
                                                                result.eta[0, 2]], abs=1e-9)
        # a click at 80 % of the slider's rail: the vehicle goes to that frame's sample of the run
        rail = driver.find_element(By.CSS_SELECTOR, "rect.slider-rail-rect")
        ActionChains(driver).move_to_element_with_offset(rail, int(0.3 * rail.size["width"]), 0).click().perform()
        frame = int(wait_for(driver, "var f = document.getElementById('view').dataset.frame; "
                                     "return f !== '0' ? f : null;", what="the slider"))
        sample = int(driver.execute_script("return document.getElementById('view').dataset.sample;"))
        assert driver.execute_script("return document.getElementById('view')._fullLayout.sliders[0].active;") \
            == frame
        assert sample > 0.6 * result.steps                      # most of the way through the run
        assert driver.execute_script(VEHICLE) == pytest.approx([result.eta[sample, 1], result.eta[sample, 0],
                                                                result.eta[sample, 2]], abs=1e-9)
        moved = screenshot(driver)
        assert np.abs(moved.astype(int) - first.astype(int)).max(axis=2).astype(bool).mean() > 1e-4
        # Play runs the frames on from there
        play = next(b for b in driver.find_elements(By.CSS_SELECTOR, "g.updatemenu-button")
                    if "Play" in b.text)
        ActionChains(driver).move_to_element(play).click().perform()
        wait_for(driver, f"return Number(document.getElementById('view').dataset.frame) > {frame};", what="Play")
        assert console_errors(driver) == []
    finally:
        driver.quit()
