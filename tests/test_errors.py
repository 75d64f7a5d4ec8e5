"""Errors that carry their field: the attributes, the messages, and where the scenario layer finds them."""

from __future__ import annotations

import math
import pickle
import subprocess
import sys

import numpy as np
import pytest

import auvtrack.io.scenario as scenario_module
from auvtrack.errors import MISSING, AuvtrackError, ConfigurationError, PlanningError, describe, format_value
from auvtrack.io.scenario import Scenario, ScenarioError, load_scenario, parse_scenario
from auvtrack.sim.realism import Distributions, MeasurementNoise, ModelUncertainty, OceanCurrent, Realism, Saturation

SMALL = """\
[vehicle]
name = "paper-auv"

[mission]
waypoints = [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 5.0, 0.0], [20.0, 10.0, 5.0, 0.5], [40.0, 10.0, 5.0, 0.0]]

[controller]
T = 0.1

[controller.observer]
order = 4
"""


# ---------------------------------------------------------------------------------------------
# the error classes
# ---------------------------------------------------------------------------------------------


def test_an_error_carries_its_field_and_names_it():
    exc = ConfigurationError(field="--runs", value=0, problem="out of range", allowed="an integer >= 1")
    assert (exc.field, exc.value, exc.problem, exc.allowed) == ("--runs", 0, "out of range", "an integer >= 1")
    assert str(exc) == "--runs = 0: out of range; allowed: an integer >= 1"
    assert isinstance(exc, AuvtrackError) and isinstance(exc, ValueError)
    plain = AuvtrackError("something else")
    assert (str(plain), plain.field, plain.value, plain.allowed) == ("something else", None, MISSING, None)
    assert describe("mission.waypoints") == "mission.waypoints is missing"


def test_numpy_values_read_as_plain_numbers():
    assert format_value(np.float64(0.5)) == "0.5"
    assert format_value(np.int64(3)) == "3"
    assert format_value(np.array([1.0, np.nan])) == "[1.0, nan]"
    assert format_value((np.float32(0.25), [np.int8(1)])) == "[0.25, [1]]"
    assert describe("T", np.float64(-0.1), None, "> 0") == "T = -0.1; allowed: > 0"
    assert format_value(list(range(100)), limit=20) == "[0, 1, 2, 3, 4, ...]"     # 15 characters and " ...]"


def test_errors_keep_their_attributes_across_processes():
    exc = ScenarioError(None, "s.toml", "controller.T", value=-1.0, problem="out of range", allowed="> 0")
    two = ScenarioError("s.toml: two problems", "s.toml", "controller.T", problems=[exc, exc])
    again = pickle.loads(pickle.dumps(two))
    assert type(again) is ScenarioError and str(again) == "s.toml: two problems"
    assert (again.source, again.field, again.path) == ("s.toml", "controller.T", "controller.T")
    assert [str(p) for p in again.problems] == ["s.toml: controller.T = -1.0: out of range; allowed: > 0"] * 2
    missing = pickle.loads(pickle.dumps(ConfigurationError(field="x")))
    assert missing.value is MISSING and str(missing) == "x is missing"


# ---------------------------------------------------------------------------------------------
# the realism options name the parameter they refuse
# ---------------------------------------------------------------------------------------------

BAD_OPTIONS = [
    (ModelUncertainty, {"damping": -1.0}, "damping"),
    (ModelUncertainty, {"mass": math.nan}, "mass"),
    (MeasurementNoise, {"nu_std": [0.1, -0.1, 0, 0, 0, 0]}, "nu_std"),
    (MeasurementNoise, {"eta_bias_std": [1.0, 2.0]}, "eta_bias_std"),
    (MeasurementNoise, {"bias_time_constant": 0.0}, "bias_time_constant"),
    (Saturation, {"tau_max": 0.0}, "tau_max"),
    (OceanCurrent, {"mean": [0.1, 0.2]}, "mean"),
    (OceanCurrent, {"time_constant": math.inf}, "time_constant"),
    (Realism, {"seed": -1}, "seed"),
    (Distributions, {"uncertainty": 1.0}, "uncertainty"),
    (Distributions, {"noise_nu": -0.1}, "noise_nu"),
    (Distributions, {"current_speed": "fast"}, "current_speed"),
    (Distributions, {"tau_max": math.nan}, "tau_max"),
]


@pytest.mark.parametrize("cls, kwargs, field", BAD_OPTIONS, ids=[f"{c.__name__}.{f}" for c, _, f in BAD_OPTIONS])
def test_realism_options_carry_the_parameter(cls, kwargs, field):
    with pytest.raises(ConfigurationError) as info:
        cls(**kwargs)
    exc = info.value
    assert exc.field == field and exc.value is kwargs[field] and exc.allowed
    assert f"{field} = " in str(exc) and f"allowed: {exc.allowed}" in str(exc)
    assert "np." not in str(exc) and "array(" not in str(exc)


def test_distributions_live_with_the_realism_options():
    from auvtrack.studies import montecarlo

    assert montecarlo.Distributions is Distributions
    # the scenario layer no longer imports the studies (no scenario <-> montecarlo cycle)
    code = ("import sys, auvtrack.io.scenario; "
            "print(sorted(m for m in sys.modules if m.startswith('auvtrack.studies')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


# ---------------------------------------------------------------------------------------------
# the scenario layer
# ---------------------------------------------------------------------------------------------


def test_validation_does_not_plan_the_mission(monkeypatch):
    calls = []

    def planner(*args):
        calls.append(args)
        return real(*args)

    real = scenario_module._reference
    monkeypatch.setattr(scenario_module, "_reference", planner)
    s = parse_scenario(SMALL)
    assert calls == []
    assert s.reference().t[0] == 0.0 and len(calls) == 1
    s.summary()
    assert len(calls) == 1                  # planned once per scenario


def test_a_reference_the_planner_refuses_names_the_way_points(monkeypatch):
    def planner(*args):
        raise PlanningError("way-points 1 to 3: the speed profile did not reach the end of the stretch")

    monkeypatch.setattr(scenario_module, "_reference", planner)
    s = parse_scenario(SMALL, source="s.toml")
    with pytest.raises(ScenarioError) as info:
        s.reference()
    assert info.value.field == "mission.waypoints" and info.value.source == "s.toml"
    assert str(info.value).startswith("s.toml: mission.waypoints = [[0.0, 0.0, 0.0, 0.0], ")
    assert "no reference can be planned: way-points 1 to 3" in str(info.value)


@pytest.mark.parametrize("kind, n, ok", [("euler", 6, True), ("euler", 5, False), ("rk4", 5, True), ("rk4", 6, False)])
def test_observer_eigenvalues_count_the_states_of_the_law(kind, n, ok):
    # m + 2 states for the paper's law (euler plant), m + 1 for the sampled law (rk4), section V
    text = SMALL.replace("order = 4", f"order = 4\neigenvalues = {[0.1] * n}") + f'\n[plant]\nkind = "{kind}"\n'
    if ok:
        assert parse_scenario(text).observer_settings.eigenvalues == [0.1] * n
        return
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    assert info.value.field == "controller.observer.eigenvalues"
    assert f"expected 1 or {11 - n} values" in str(info.value)


def test_numpy_values_in_a_dict_give_plain_messages():
    data = {"vehicle": {"name": "paper-auv"}, "controller": {"T": 0.1, "observer": {"order": np.int64(4)}},
            "mission": {"waypoints": [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 5.0, 0.0]], "w_max": np.float64(-1.0)}}
    with pytest.raises(ScenarioError) as info:
        Scenario.from_dict(data)
    w_max, order = info.value.problems
    assert (w_max.field, order.field) == ("mission.w_max", "controller.observer.order")
    assert "mission.w_max = -1.0: out of range" in str(w_max)
    assert "controller.observer.order = 4: wrong type (int64)" in str(order)
    assert "np." not in str(w_max) + str(order)


def test_every_check_of_a_section_reports(tmp_path):
    text = SMALL + """
[realism.noise]
eta_std = -1.0
nu_std = [0.0, 0.0]
[realism.current]
time_constant = -5.0
[montecarlo.distributions]
uncertainty = -0.5
noise_eta = -1.0
"""
    with pytest.raises(ScenarioError) as info:
        parse_scenario(text)
    assert [(p.field, p.value) for p in info.value.problems] == [
        ("realism.noise.eta_std", -1.0), ("realism.noise.nu_std", [0.0, 0.0]),
        ("realism.current.time_constant", -5.0),
        ("montecarlo.distributions.uncertainty", -0.5), ("montecarlo.distributions.noise_eta", -1.0)]


def test_a_missing_key_has_no_value(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SMALL.replace("T = 0.1\n", ""), encoding="utf-8")
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    exc = info.value
    assert (exc.field, exc.value, exc.source) == ("controller.T", MISSING, str(path))
    assert str(exc).startswith(f"{path}: controller.T is missing; allowed: ")


def test_a_command_module_refuses_an_unknown_sub_command_by_name():
    import argparse

    from auvtrack.cli import results

    with pytest.raises(AuvtrackError, match=r"command 'draw' is unknown; allowed: 'plot', 'compare'"):
        results.run(argparse.Namespace(results_command="draw"))


def test_library_messages_show_plain_numbers_not_numpy_reprs(paper_auv):
    # a numpy element in a message read "got np.float64(-1.0)"; messages show what the user wrote
    from auvtrack.control.realtime import RealtimeController
    from auvtrack.planning import mission_reference

    with pytest.raises(PlanningError) as err:
        mission_reference(np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]]), np.array([0.0, -1.0]))
    assert str(err.value).endswith("got -1.0") and "np." not in str(err.value)
    ctl = RealtimeController(paper_auv, start=(0.0, 0.0, 20.0))
    with pytest.raises(ConfigurationError) as err:
        ctl.step(np.float32(1.0e6), np.array([0.0, 0.0, 20.0, 0, 0, 0]), np.zeros(6))
    assert "t = 1000000.0 is a float32" in str(err.value) and "np." not in str(err.value)


def test_model_functions_refuse_a_bad_vector_as_an_auvtrack_error_naming_it(paper_auv):
    # they raised a plain ValueError, which the CLI's handler and a caller catching AuvtrackError miss
    from auvtrack.model.dynamics import VehicleModel
    from auvtrack.model.kinematics import J

    with pytest.raises(ConfigurationError, match=r"eta must have shape \(6,\)") as err:
        J([1.0, 2.0, 3.0])
    assert err.value.field == "eta"
    model = VehicleModel(paper_auv)
    with pytest.raises(ConfigurationError, match=r"nu must be finite") as err:
        model.coriolis([0.0, 0.0, 0.0, 0.0, 0.0, math.nan])
    assert err.value.field == "nu"


def test_library_errors_carry_the_field_they_concern(paper_auv):
    # the scenario files name their keys; the Python API names its arguments the same way
    from auvtrack.planning import mission_reference
    from auvtrack.planning.online_reference import OnlineReference
    from auvtrack.sim.engine import simulate

    with pytest.raises(PlanningError) as err:
        mission_reference([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]], [0.0, 1.0], w_max=np.float64(-1.0))
    assert err.value.field == "w_max" and str(err.value) == "w_max must be > 0, got -1.0"
    with pytest.raises(ConfigurationError) as err:
        OnlineReference(0.1, (0.0, 0.0, 0.0), speed=-1.0)
    assert err.value.field == "speed"
    ref = mission_reference([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]], [0.0, 1.0])
    with pytest.raises(ConfigurationError) as err:
        simulate(ref, paper_auv, noise_eta=np.zeros((3, 6)))
    assert err.value.field == "noise_eta"
