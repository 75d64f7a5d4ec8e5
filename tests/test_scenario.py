"""Scenario files: schema, one-message errors, ``auvtrack run`` / ``check``, the paper study and Monte Carlo."""

from __future__ import annotations

import dataclasses
import json
import math
import re
import shutil
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from auvtrack.cli.main import main as cli_main
from auvtrack.io import results as R
from auvtrack.io.scenario import (
    PAPER_SCENARIOS,
    Scenario,
    ScenarioError,
    load_scenario,
    paper_scenario,
    run_scenario,
)
from auvtrack.planning import TABLE_I, paper_reference
from auvtrack.sim.disturbances import paper_disturbance
from auvtrack.sim.engine import ObserverSettings, simulate
from auvtrack.sim.realism import MeasurementNoise, OceanCurrent, Realism
from auvtrack.studies.montecarlo import Distributions, StudySpec, run_montecarlo
from auvtrack.studies.paper import PaperSettings, paper_scenarios, run_study

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
EXAMPLE_FILES = ("paper_nominal.toml", "paper_perturbed_pd.toml", "paper_perturbed_geso.toml",
                 "custom_mission.toml", "montecarlo.toml")
ARRAYS = ("t", "eta", "nu", "eta_d", "eta_d_dot", "eta_d_ddot", "tau", "d", "d_hat", "K_P", "K_D")

SMALL = """\
name = "small"

[vehicle]
name = "paper-auv"

[mission]
waypoints = [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 5.0, 0.0], [20.0, 10.0, 5.0, 0.5], [40.0, 10.0, 5.0, 0.0]]
w_max = 0.4
until_rest = true
tail = 5.0

[controller]
T = 0.1
pd_eigenvalues = 0.95

[controller.observer]
order = 4

[plant]
kind = "euler"
"""


@pytest.fixture
def main():
    """The ``auvtrack`` command line."""
    return cli_main


def write(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def error_of(tmp_path, text) -> ScenarioError:
    path = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    exc = info.value
    assert "\n" not in str(exc)
    assert str(exc).startswith(f"{path}: ")
    return exc


# ---------------------------------------------------------------------------------------------
# the shipped files
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", PAPER_SCENARIOS.values())
def test_examples_are_the_shipped_paper_scenarios(name):
    shipped = (resources.files("auvtrack") / "data" / "scenarios" / name).read_bytes()
    assert (EXAMPLES / name).read_bytes() == shipped


def test_paper_scenarios_hold_section_vi():
    geso = paper_scenario("perturbed_geso")
    np.testing.assert_array_equal(np.array(geso.mission.waypoints), TABLE_I)
    assert (geso.controller.T, geso.controller.pd_eigenvalues, geso.mission.w_max) == (0.1, 0.95, 0.4)
    assert (geso.plant.kind, geso.control_law, geso.mission.until_rest, geso.tail) == ("euler", "paper", True, 30.0)
    o = geso.observer_settings
    assert (o.order, o.eigenvalues, o.clutch_q, o.clutch_eps) == (4, None, 10.0, 6.0)
    t = np.linspace(0.0, 600.0, 6001)
    np.testing.assert_array_equal(geso.disturbance(t), paper_disturbance()(t))
    assert paper_scenario("perturbed_pd").observer_settings is None
    assert paper_scenario("nominal").disturbance is None
    # the reference is the paper's: way-point 11 reached at rest, 554.6 s (Table I, section VI)
    ref = geso.reference()
    np.testing.assert_array_equal(ref.eta, paper_reference().eta)
    assert geso.simulated_seconds == pytest.approx(554.6 + 30.0, abs=1e-9)


def test_default_paper_settings_are_the_files():
    for name, scenario in paper_scenarios(PaperSettings()).items():
        assert scenario.to_dict() == paper_scenario(name).to_dict(), name


@pytest.mark.parametrize("name", EXAMPLE_FILES)
def test_every_example_checks(main, capsys, name):
    assert main(["check", str(EXAMPLES / name)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == f"{EXAMPLES / name}: ok"
    scenario = load_scenario(EXAMPLES / name)
    assert f"{len(scenario.mission.waypoints)} way-points" in out[1]
    assert f"plant {scenario.plant.kind}, law {scenario.control_law}, T = {scenario.controller.T:g} s" in out[1]


# ---------------------------------------------------------------------------------------------
# round trips
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", EXAMPLE_FILES)
def test_to_dict_round_trip(name):
    scenario = load_scenario(EXAMPLES / name)
    data = scenario.to_dict()
    assert json.loads(json.dumps(data)) == data
    again = Scenario.from_dict(json.loads(json.dumps(data)))
    assert again.to_dict() == data
    assert again.summary() == scenario.summary()


def test_waypoint_tables_equal_rows(tmp_path):
    rows = load_scenario(write(tmp_path, SMALL, "rows.toml"))
    tables = SMALL.replace(
        "waypoints = [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 5.0, 0.0], [20.0, 10.0, 5.0, 0.5], [40.0, 10.0, 5.0, 0.0]]\n",
        "").replace("[controller]\n", "".join(
            f"[[mission.waypoints]]\nx = {x}\ny = {y}\nz = {z}\nu = {u}\n"
            for x, y, z, u in [(0, 0, 0, 0), (0, 0, 5, 0), (20, 10, 5, 0.5), (40, 10, 5, 0)]) + "\n[controller]\n")
    assert "[[mission.waypoints]]" in tables
    by_tables = load_scenario(write(tmp_path, tables, "tables.toml"))
    assert by_tables.mission.waypoints == rows.mission.waypoints == [
        [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 5.0, 0.0], [20.0, 10.0, 5.0, 0.5], [40.0, 10.0, 5.0, 0.0]]


def test_vehicle_file_is_relative_to_the_scenario(tmp_path, monkeypatch):
    folder = tmp_path / "mission"
    (folder / "vehicles").mkdir(parents=True)
    shutil.copy(resources.files("auvtrack") / "data" / "vehicles" / "remus100.toml", folder / "vehicles" / "my.toml")
    path = write(folder, SMALL.replace('name = "paper-auv"', 'file = "vehicles/my.toml"'))
    monkeypatch.chdir(tmp_path)
    scenario = load_scenario(path)
    assert scenario.to_dict()["vehicle"] == {"file": str((folder / "vehicles" / "my.toml").resolve())}
    by_name = load_scenario(write(tmp_path, SMALL.replace('"paper-auv"', '"remus100"'), "named.toml"))
    a, b = run_scenario(scenario), run_scenario(by_name)
    np.testing.assert_array_equal(a.tau, b.tau)
    assert np.abs(a.tau).max() > 0


def test_replace_sets_and_removes_keys(tmp_path):
    s = load_scenario(write(tmp_path, SMALL))
    rk4 = s.replace({"plant.kind": "rk4"})
    assert (rk4.plant.kind, rk4.control_law) == ("rk4", "sampled")
    paper = rk4.replace({"controller.law": "paper"})
    assert paper.control_law == "paper"
    assert paper.replace({"controller.law": None}).control_law == "sampled"
    assert s.replace({"controller.observer": None}).observer_settings is None
    with pytest.raises(ScenarioError, match=r"controller\.T = -1\.0: out of range"):
        s.replace({"controller.T": -1.0})


# ---------------------------------------------------------------------------------------------
# the run a scenario describes
# ---------------------------------------------------------------------------------------------


def test_scenario_runs_what_it_says(tmp_path):
    text = SMALL + """
[[disturbances]]
kind = "sinusoid"
amplitude = [10.0, 0.0, 0.0, 0.0, 0.0, 10.0]
frequency = 0.01
start = 20.0
phase = 0.5

[[disturbances]]
kind = "step"
value = [0.0, 3.0, 0.0, 0.0, 0.0, 0.0]
start = 10.0

[realism]
seed = 5

[realism.noise]
eta_std = 0.001

[realism.current]
mean = [0.05, 0.0, 0.0]
"""
    scenario = load_scenario(write(tmp_path, text))
    res = run_scenario(scenario)
    # the disturbances add up, each as its formula says
    t = res.t[:-1]
    expected = np.zeros((len(t), 6))
    on = t >= 20.0
    expected[on, 0] = expected[on, 5] = 10.0 * np.sin(2 * np.pi * 0.01 * t[on] + 0.5)
    expected[t >= 10.0, 1] = 3.0
    np.testing.assert_allclose(res.d, expected, rtol=0, atol=1e-12)
    # the same run by hand
    by_hand = simulate(scenario.reference(), scenario.vehicle_parameters, observer=ObserverSettings(),
                       disturbance=scenario.disturbance, tail=5.0,
                       realism=Realism(noise=MeasurementNoise(eta_std=0.001),
                                       current=OceanCurrent([0.05, 0.0, 0.0]), seed=5))
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(res, name), getattr(by_hand, name), err_msg=name)
    assert res.steps == round(scenario.simulated_seconds / 0.1)


def test_duration_cuts_or_extends_the_run(tmp_path):
    full = load_scenario(write(tmp_path, SMALL))
    n_full = len(full.reference().t) - 1
    short = full.replace({"mission.until_rest": None, "mission.tail": None, "mission.duration": 12.0})
    res = run_scenario(short)
    assert res.steps == 120 and res.t[-1] == pytest.approx(12.0)
    whole = run_scenario(full)
    np.testing.assert_array_equal(res.eta, whole.eta[:121])      # the same run, cut
    long = full.replace({"mission.until_rest": None, "mission.tail": None,
                         "mission.duration": n_full * 0.1 + 10.0})
    res_long = run_scenario(long)
    assert res_long.steps == n_full + 100
    np.testing.assert_allclose(res_long.eta[-1, :3], [40.0, 10.0, 5.0], atol=1e-6)   # at rest at the last way-point


# ---------------------------------------------------------------------------------------------
# errors: one message naming the file, the key path, the value and what is allowed
# ---------------------------------------------------------------------------------------------

BAD = [
    # (what, replace this, by this, key path, texts the message must hold)
    ("unknown key", "[plant]\n", "[plant]\nkinds = 1\n", "plant.kinds",
     ["plant.kinds = 1", "unknown key", "allowed: one of the keys kind, substeps"]),
    ("unknown table", "[plant]\n", "[plants]\nkind = 1\n[plant]\n", "plants",
     ["plants = {'kind': 1}", "unknown key", "vehicle, mission, controller"]),
    ("unknown key in a way-point table", "[20.0, 10.0, 5.0, 0.5]", "{x = 20.0, y = 10.0, z = 5.0, v = 0.5}",
     "mission.waypoints[2]", ["'v'", "allowed: 2 to 10000 way-points"]),
    ("wrong type", "T = 0.1", 'T = "0.1"', "controller.T",
     ["controller.T = '0.1'", "wrong type (str)", "allowed: the sampling time [s], a number in [0.0001, 10]"]),
    ("bool for an integer", "order = 4", "order = true", "controller.observer.order",
     ["= True", "wrong type (bool)", "an integer in 1..12"]),
    ("T = 0", "T = 0.1", "T = 0.0", "controller.T", ["controller.T = 0.0", "out of range", "a number in [0.0001, 10]"]),
    ("T < 0", "T = 0.1", "T = -0.1", "controller.T", ["controller.T = -0.1", "out of range", "a number in [0.0001, 10]"]),
    ("observer eigenvalue 1.2", "order = 4", "order = 4\neigenvalues = [0.04, 0.05, 0.06, 0.07, 0.08, 1.2]",
     "controller.observer.eigenvalues", ["[0.04, 0.05, 0.06, 0.07, 0.08, 1.2]", "unit circle", "allowed: |lambda| < 1"]),
    ("observer eigenvalue count", "order = 4", "order = 4\neigenvalues = [0.04, 0.05]",
     "controller.observer.eigenvalues", ["[0.04, 0.05]", "expected 1 or 6 values"]),
    ("PD eigenvalue on the unit circle", "pd_eigenvalues = 0.95", "pd_eigenvalues = 1.0", "controller.pd_eigenvalues",
     ["controller.pd_eigenvalues = 1.0", "unit circle", "allowed: |lambda| < 1"]),
    ("PD eigenvalues of 3 DOF", "pd_eigenvalues = 0.95", "pd_eigenvalues = [0.9, 0.9, 0.9]",
     "controller.pd_eigenvalues", ["[0.9, 0.9, 0.9]", "a pair [l1, l2], or 6 of those"]),
    ("unknown plant", 'kind = "euler"', 'kind = "rk5"', "plant.kind", ["'rk5'", "'euler'", "'rk4'"]),
    ("missing T", "T = 0.1\n", "", "controller.T", ["controller.T is missing", "allowed: the sampling time [s]"]),
    ("missing way-points", "waypoints = [[", "wps = [[", "mission.waypoints",
     ["mission.waypoints is missing", "allowed: 2 to 10000 way-points"]),
    ("a single way-point", "[[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 5.0, 0.0], [20.0, 10.0, 5.0, 0.5], [40.0, 10.0, 5.0, 0.0]]",
     "[[0.0, 0.0, 0.0, 0.0]]", "mission.waypoints", ["[[0.0, 0.0, 0.0, 0.0]]", "at least 2 way-points, got 1"]),
    ("way-point of 3 numbers", "[20.0, 10.0, 5.0, 0.5]", "[20.0, 10.0, 5.0]", "mission.waypoints[2]",
     ["mission.waypoints[2] = [20.0, 10.0, 5.0]", "[x, y, z, u]"]),
    ("negative speed", "[20.0, 10.0, 5.0, 0.5]", "[20.0, 10.0, 5.0, -0.5]", "mission.waypoints[2]",
     ["[20.0, 10.0, 5.0, -0.5]", "negative surge speed u = -0.5 m/s", "allowed: u >= 0"]),
    ("repeated way-point", "[40.0, 10.0, 5.0, 0.0]", "[20.0, 10.0, 5.0, 0.0]", "mission.waypoints[3]",
     ["zero-length leg"]),
    ("w_max <= 0", "w_max = 0.4", "w_max = -0.4", "mission.w_max", ["mission.w_max = -0.4", "> 0"]),
    ("NaN", "w_max = 0.4", "w_max = nan", "mission.w_max", ["mission.w_max = nan", "not a finite number"]),
    ("max_turn_angle > pi", "w_max = 0.4", "w_max = 0.4\nmax_turn_angle = 4.0", "mission.max_turn_angle",
     ["mission.max_turn_angle = 4.0", "out of range", "in (0, pi]"]),
    ("unknown parameterisation", "w_max = 0.4", "w_max = 0.4\nparameterisation = \"arc\"",
     "mission.parameterisation", ["mission.parameterisation = 'arc'", "not one of", "'centripetal'"]),
    ("max_pitch >= pi/2", "w_max = 0.4", "w_max = 0.4\nmax_pitch = 1.6", "mission.max_pitch",
     ["mission.max_pitch = 1.6", "out of range"]),
    ("turn_rate <= 0", "w_max = 0.4", "w_max = 0.4\nturn_rate = 0.0", "mission.turn_rate",
     ["mission.turn_rate = 0.0", "> 0"]),
    ("max_cruise_turn_rate <= 0", "w_max = 0.4", "w_max = 0.4\nmax_cruise_turn_rate = -0.5",
     "mission.max_cruise_turn_rate", ["mission.max_cruise_turn_rate = -0.5", "> 0"]),
    ("duration and until_rest", "tail = 5.0\n", "duration = 60.0\n", "mission.until_rest",
     ["exclude each other"]),
    ("unknown vehicle", '"paper-auv"', '"nautilus"', "vehicle.name",
     ["vehicle.name = 'nautilus'", "allowed: bluerov2-heavy, paper-auv, remus100"]),
    ("missing vehicle file", 'name = "paper-auv"', 'file = "nope.toml"', "vehicle.file", ["nope.toml", "cannot read"]),
    ("feed-forward with an observer", "pd_eigenvalues = 0.95", "pd_eigenvalues = 0.95\ndisturbance_feedforward = true",
     "controller.disturbance_feedforward", ["= True", "exclude each other"]),
    ("clutch q <= 0", "order = 4", "order = 4\nclutch_q = -1.0", "controller.observer.clutch_q",
     ["= -1.0", "allowed: a finite number > 0"]),
]


@pytest.mark.parametrize("what, old, new, path, texts", BAD, ids=[b[0] for b in BAD])
def test_bad_input_gives_one_message(tmp_path, what, old, new, path, texts):
    assert old in SMALL
    exc = error_of(tmp_path, SMALL.replace(old, new, 1))
    assert exc.path == path
    message = str(exc)
    assert f": {path}" in message
    for text in texts:
        assert text in message, (text, message)


DISTURBANCE = """
[[disturbances]]
kind = "sinusoid"
amplitude = [10.0, 0.0, 0.0, 0.0, 0.0, 10.0]
frequency = 0.01
start = 300.0
"""

BAD_SECTIONS = [
    ("negative frequency", DISTURBANCE.replace("0.01", "-0.01"), "disturbances[0].frequency",
     ["= -0.01", "allowed: a finite number >= 0"]),
    ("amplitude of 2", DISTURBANCE.replace("[10.0, 0.0, 0.0, 0.0, 0.0, 10.0]", "[10.0, 0.0]"),
     "disturbances[0].amplitude", ["[10.0, 0.0]", "6 finite numbers"]),
    ("a step with an amplitude", DISTURBANCE.replace('"sinusoid"', '"step"'), "disturbances[0].amplitude",
     ["not a key of a 'step' disturbance", "allowed: value, start"]),
    ("a sinusoid without frequency", DISTURBANCE.replace("frequency = 0.01\n", ""), "disturbances[0].frequency",
     ["disturbances[0].frequency is missing: required for a 'sinusoid'", "allowed: [Hz], a number >= 0"]),
    ("a disturbance without kind", DISTURBANCE.replace('kind = "sinusoid"\n', ""), "disturbances[0].kind",
     ["is missing", "'sinusoid' or 'step'"]),
    ("negative noise", "\n[realism.noise]\neta_std = -1.0\n", "realism.noise.eta_std", ["= -1.0", "allowed: numbers >= 0"]),
    ("current of 2 numbers", "\n[realism.current]\nmean = [0.1, 0.2]\n", "realism.current.mean",
     ["[0.1, 0.2]", "3 numbers"]),
    ("Monte Carlo uncertainty 1.5", "\n[montecarlo]\nruns = 3\n[montecarlo.distributions]\nuncertainty = 1.5\n",
     "montecarlo.distributions.uncertainty", ["= 1.5", "allowed: 0 <= u < 1"]),
    ("Monte Carlo runs 0", "\n[montecarlo]\nruns = 0\n", "montecarlo.runs", ["= 0", "out of range", ">= 1"]),
]


@pytest.mark.parametrize("what, extra, path, texts", BAD_SECTIONS, ids=[b[0] for b in BAD_SECTIONS])
def test_bad_sections_give_one_message(tmp_path, what, extra, path, texts):
    exc = error_of(tmp_path, SMALL + extra)
    assert exc.path == path
    for text in [f": {path}", *texts]:
        assert text in str(exc), (text, str(exc))


def test_bad_toml_names_the_line(tmp_path):
    exc = error_of(tmp_path, SMALL.replace("w_max = 0.4", "w_max = = 0.4"))
    assert "not valid TOML" in str(exc) and "line 8" in str(exc)
    assert "the line reads 'w_max = = 0.4'" in str(exc)


def test_several_problems_report_the_first_and_count_the_rest(tmp_path):
    exc = error_of(tmp_path, SMALL.replace("T = 0.1", "T = -1.0").replace('kind = "euler"', 'kind = "rk5"'))
    assert exc.path == "controller.T"
    assert str(exc).endswith("(and 1 more problem after this one)")


FOUR_MISTAKES = [
    # (replace this, by this, the key path, the value as the message shows it)
    ('name = "paper-auv"', 'name = "nautilus"', "vehicle.name", "'nautilus'"),
    ("[20.0, 10.0, 5.0, 0.5]", "[20.0, 10.0, 5.0, -0.5]", "mission.waypoints[2]", "[20.0, 10.0, 5.0, -0.5]"),
    ("order = 4", "order = 4\neigenvalues = 1.2", "controller.observer.eigenvalues", "1.2"),
    ('kind = "euler"\n', 'kind = "euler"\n\n[realism.noise]\neta_std = -1.0\n', "realism.noise.eta_std", "-1.0"),
]


def test_check_lists_every_problem(main, tmp_path, capsys):
    text = SMALL
    for old, new, _, _ in FOUR_MISTAKES:
        assert old in text
        text = text.replace(old, new, 1)
    path = write(tmp_path, text)
    assert main(["check", str(path)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.splitlines()
    assert captured.out == "" and len(lines) == 4, lines
    for line, (_, _, field, shown) in zip(lines, FOUR_MISTAKES):
        assert line.startswith(f"auvtrack check: error: {path}: {field} = {shown}"), line
        assert "allowed: " in line, line
    # the library's view: the first problem in the message, every one with its field
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert [p.field for p in info.value.problems] == [m[2] for m in FOUR_MISTAKES]
    assert info.value.field == "vehicle.name" and info.value.value == "nautilus"
    assert str(info.value).endswith("(and 3 more problems after this one)")
    # auvtrack run refuses it with one line
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 2
    assert len(capsys.readouterr().err.splitlines()) == 1


def test_schema_and_library_problems_of_one_section(tmp_path):
    text = SMALL.replace("w_max = 0.4", 'w_max = "fast"').replace("[20.0, 10.0, 5.0, 0.5]", "[20.0, 10.0, 5.0, -0.5]")
    exc = error_of(tmp_path, text)
    assert [p.field for p in exc.problems] == ["mission.waypoints[2]", "mission.w_max"]     # in the schema's order
    assert exc.problems[0].value == [20.0, 10.0, 5.0, -0.5] and exc.problems[1].value == "fast"


@pytest.mark.parametrize("replacements, field", [
    # a refused plant leaves the law, and so the observer's number of states (5 for rk4, 6 for euler), unknown
    ([('kind = "euler"', 'kind = "rk5"'), ("order = 4", "order = 4\neigenvalues = [0.1, 0.1, 0.1, 0.1, 0.1]")],
     "plant.kind"),
    # a refused duration: no complaint that the mission has no end
    ([("until_rest = true\ntail = 5.0", 'until_rest = false\nduration = "long"')], "mission.duration"),
])
def test_no_problem_follows_from_a_refused_entry(tmp_path, replacements, field):
    text = SMALL
    for old, new in replacements:
        assert old in text
        text = text.replace(old, new)
    exc = error_of(tmp_path, text)
    assert [p.field for p in exc.problems] == [field]


def test_missing_file(tmp_path):
    with pytest.raises(ScenarioError, match="nope.toml: cannot read it: No such file or directory"):
        load_scenario(tmp_path / "nope.toml")


def test_check_exit_codes(main, tmp_path, capsys):
    good = write(tmp_path, SMALL, "good.toml")
    assert main(["check", str(good)]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"{good}: ok\n")
    assert "4 way-points" in out and "PD + GESO (m = 4" in out
    bad = write(tmp_path, SMALL.replace("order = 4", "order = 4\neigenvalues = 1.2"), "bad.toml")
    assert main(["check", str(bad)]) == 2
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and captured.out == ""
    assert lines[0].startswith(f"auvtrack check: error: {bad}: controller.observer.eigenvalues = 1.2")
    assert main(["check", str(tmp_path / "absent.toml")]) == 2


# ---------------------------------------------------------------------------------------------
# auvtrack run
# ---------------------------------------------------------------------------------------------


@pytest.mark.slow
def test_run_writes_results_that_reload(main, tmp_path, capsys):
    path = write(tmp_path, SMALL)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out)]) == 0
    expected = run_scenario(load_scenario(path))
    loaded = R.load_result(out / "result.nc")
    for name in ARRAYS:
        np.testing.assert_array_equal(getattr(loaded, name), getattr(expected, name), err_msg=name)
    assert (loaded.steps, loaded.plant, loaded.T, loaded.diverged) == (expected.steps, "euler", 0.1, False)
    meta = R.load_metadata(out / "result.nc")
    assert meta["scenario"] == load_scenario(path).to_dict()
    assert Scenario.from_dict(meta["scenario"]).summary() == load_scenario(path).summary()
    m = json.loads((out / "metrics.json").read_text())
    # the file's stamps: a fresh run id (uuid4 hex) and the lost bound it was judged by (the default, 10 m)
    assert re.fullmatch(r"[0-9a-f]{32}", m.pop("run_id")) and m.pop("lost_position_m") == 10.0
    assert m == expected.metrics()
    header = (out / "result.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "t [s]" and len((out / "result.csv").read_text().splitlines()) == expected.steps + 2
    for name in ("position.png", "orientation.png", "translational_velocity.png", "angular_velocity.png",
                 "control_input.png", "path.png"):
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", name
    text = capsys.readouterr().out
    assert f"{expected.metrics()['max_position_error_m']:.4g}" in text and "wrote result.nc" in text


def test_run_of_the_example_equals_the_paper_study(main, tmp_path):
    assert main(["paper", "--out", str(tmp_path / "paper"), "--no-figures"]) == 0
    study = json.loads((tmp_path / "paper" / "metrics.json").read_text())["runs"]
    for name, fname in PAPER_SCENARIOS.items():
        out = tmp_path / name
        assert main(["run", str(EXAMPLES / fname), "--out", str(out), "--no-figures"]) == 0
        assert not (out / "path.png").exists()
        m = json.loads((out / "metrics.json").read_text())
        assert re.fullmatch(r"[0-9a-f]{32}", m.pop("run_id")) and m.pop("lost_position_m") == 10.0
        assert m == study[name], name
    geso, pd = study["perturbed_geso"], study["perturbed_pd"]
    assert geso["max_position_error_m"] < 1e-3 and pd["max_position_error_m"] > 0.1


def test_run_study_is_the_scenario_runs():
    _, runs = run_study(PaperSettings(plant="rk4"))
    scenario = paper_scenario("perturbed_geso").replace({"plant.kind": "rk4"})
    res = run_scenario(scenario)
    np.testing.assert_array_equal(runs["perturbed_geso"].eta, res.eta)
    assert runs["perturbed_geso"].settings["law"] == "sampled"


# ---------------------------------------------------------------------------------------------
# Monte Carlo over a scenario
# ---------------------------------------------------------------------------------------------


def _strip(data):
    return [{k: r[k] for k in ("run", "options", "pd", "geso")} for r in data["runs"]]


def test_montecarlo_over_the_paper_scenario_equals_the_paper_study():
    dist = Distributions(uncertainty=0.01, current_speed=0.1)
    spec = StudySpec.from_scenario(paper_scenario("perturbed_geso"), dist)
    assert (spec.plant, spec.control_law, spec.disturbance, spec.distributions) == ("euler", "paper", True, dist)
    by_scenario = run_montecarlo(spec, 3, seed=11, workers=1, progress=False)
    by_default = run_montecarlo(StudySpec(distributions=dist), 3, seed=11, workers=1, progress=False)
    assert _strip(by_scenario) == _strip(by_default)
    assert by_scenario["study"]["spec"]["scenario"] == paper_scenario("perturbed_geso").to_dict()


def test_montecarlo_command_with_a_scenario(main, tmp_path, capsys):
    scenario = load_scenario(EXAMPLES / "montecarlo.toml")
    assert main(["montecarlo", str(EXAMPLES / "montecarlo.toml"), "--runs", "2", "--workers", "1",
                 "--out", str(tmp_path), "--no-plot"]) == 0
    data = json.loads((tmp_path / "montecarlo.json").read_text())
    s = data["study"]
    assert (s["runs_done"], s["seed"], s["complete"]) == (2, scenario.montecarlo.seed, True)
    # strict JSON: an infinite limit ("no limit") is stored as null
    from auvtrack.io.files import _json_safe

    assert s["spec"]["scenario"] == _json_safe(scenario.to_dict()) and s["spec"]["plant"] == "rk4"
    u = scenario.montecarlo.distributions.uncertainty
    for r in data["runs"]:
        assert all(1 - u <= f <= 1 + u for f in r["options"]["factors_M_D_g"])
        assert math.hypot(*r["options"]["current_ned"][:2]) <= scenario.montecarlo.distributions.current_speed
        for c in ("pd", "geso"):      # the scenario's mission, to rest at the last way-point plus the tail
            assert not r[c]["diverged"] and r[c]["steps"] == round(scenario.simulated_seconds / 0.1)
        assert r["geso"]["max_position_error_m"] < r["pd"]["max_position_error_m"] / 10
    again = run_montecarlo(StudySpec.from_scenario(scenario), 2, seed=scenario.montecarlo.seed, workers=1,
                           progress=False)
    assert _strip(again) == _strip(data)
    assert "2 runs of scenario" in capsys.readouterr().out


def test_montecarlo_merges_the_scenario_realism(tmp_path):
    # the scenario's fixed saturation stays, the drawn current comes on top
    text = SMALL + "\n[realism]\nseed = 1\n[realism.saturation]\ntau_max = 40.0\n"
    scenario = load_scenario(write(tmp_path, text))
    dist = Distributions(uncertainty=0.0, current_speed=0.05)
    limited = run_montecarlo(StudySpec.from_scenario(scenario, dist), 2, seed=3, workers=1, progress=False)
    free = run_montecarlo(StudySpec.from_scenario(scenario.replace({"realism.saturation": None}), dist), 2, seed=3,
                          workers=1, progress=False)
    for a, b in zip(limited["runs"], free["runs"]):
        assert a["options"] == b["options"] and math.hypot(*a["options"]["current_ned"]) > 0
        for c in ("pd", "geso"):
            assert b[c]["max_abs_tau"] > 40.0
            assert a[c]["max_abs_tau"] == 40.0


def test_montecarlo_needs_runs(main, tmp_path, capsys):
    path = write(tmp_path, SMALL)
    assert main(["montecarlo", str(path), "--out", str(tmp_path)]) == 2
    assert "--runs is missing" in capsys.readouterr().err
    assert main(["montecarlo", "--out", str(tmp_path)]) == 2


def test_dataclass_defaults_are_the_schema_defaults(tmp_path):
    """The schema takes its defaults from the library classes: an empty table means the library's defaults."""
    text = SMALL + "\n[montecarlo]\n[realism.noise]\n[realism.current]\n"
    s = load_scenario(write(tmp_path, text))
    assert s.distributions == Distributions()
    assert s.observer_settings == ObserverSettings()
    assert dataclasses.asdict(s.realism_options.current) .keys() == {"mean", "std", "time_constant"}
    np.testing.assert_array_equal(s.realism_options.current.mean, OceanCurrent().mean)
    np.testing.assert_array_equal(s.realism_options.noise.eta_std, MeasurementNoise().eta_std)


def test_a_sharp_corner_in_a_scenario_is_a_turn_on_the_spot_and_its_limit_a_setting(tmp_path):
    # way-point 3 turns the path by 180 deg (straight back): a stop and a turn on the spot
    # (planning.reference module notes); max_turn_angle = pi flies the loop of the quintic path
    reverse = SMALL.replace("[40.0, 10.0, 5.0, 0.0]]", "[40.0, 10.0, 5.0, 0.5], [20.0, 10.0, 5.0, 0.0]]")
    ref = load_scenario(write(tmp_path, reverse, "reverse.toml")).reference()
    assert ref.leg_kinds == ("vertical", "path", "turn", "path")
    on = (ref.t >= ref.leg_times[2]) & (ref.t < ref.leg_times[3])
    assert np.abs(ref.eta[on, :3] - (40.0, 10.0, 5.0)).max() < 1e-9 and np.abs(ref.eta_dot[on, 5]).max() > 0
    looped = load_scenario(write(tmp_path, reverse.replace("w_max = 0.4", "w_max = 0.4\nmax_turn_angle = 3.141592653589793"),
                                 "loop.toml")).reference()
    assert looped.leg_kinds == ("vertical", "path")


def test_the_cruise_turn_cap_of_a_scenario_reaches_the_reference(tmp_path):
    # [mission] max_cruise_turn_rate is mission_reference's: the same reference, slower at the corner
    from auvtrack.planning import mission_reference

    capped = load_scenario(write(tmp_path, SMALL.replace("w_max = 0.4", "w_max = 0.4\nmax_cruise_turn_rate = 0.01"),
                                 "capped.toml"))
    free = load_scenario(write(tmp_path, SMALL, "free.toml"))
    W = np.array(capped.mission.waypoints)
    direct = mission_reference(W[:, :3], W[:, 3], T=capped.controller.T, max_cruise_turn_rate=0.01)
    np.testing.assert_array_equal(capped.reference().eta, direct.eta)
    assert capped.reference().duration > free.reference().duration               # it slows down at the corner
