"""The baseline control laws (issue 13): pid, cascaded-pid, ismc, adrc, beside the paper's PD + GESO.

Each passes the same tests: its design formulas against an independent computation, stable
nominal tracking of the paper's mission on the continuous plant, and rejection of a constant
disturbance where its structure promises it (an integral or an extended state).
"""

import numpy as np
import pytest
import scipy.linalg
import scipy.optimize
import scipy.signal
from conftest import hold_reference

from auvtrack.control.laws import LAWS, law_settings
from auvtrack.control.laws.adrc import current_observer_gains, extended_model
from auvtrack.control.laws.common import bandwidth
from auvtrack.control.settings import ObserverSettings, build_controller
from auvtrack.errors import ConfigurationError
from auvtrack.io.scenario import paper_scenario
from auvtrack.model.kinematics import J, J_inv_transpose_times_trig_into, J_transpose_times_trig_into, trig
from auvtrack.sim.disturbances import Step
from auvtrack.sim.engine import simulate

BASELINES = ["pid", "cascaded-pid", "ismc", "adrc"]
#: a bandwidth of 2 rad/s for the model-free laws: the paper's 0.51 rad/s leaves the slender hull's
#: destabilising Munk moment to a PID without the model (docs/which-controller.md)
TUNED = {"pid": {"omega": 2.0}, "cascaded-pid": {"omega": 2.0},
         "ismc": {}, "adrc": {"controller_bandwidth": 2.0}}


def test_the_baselines_are_registered_with_their_settings():
    for name in BASELINES:
        assert name in LAWS
        assert set(TUNED[name]) <= set(law_settings(name))


def test_J_transpose_and_its_inverse_match_the_matrix(rng):
    for _ in range(50):
        eta = np.concatenate([rng.normal(size=3), rng.uniform(-1.2, 1.2, 3)])
        f = rng.normal(size=6)
        out = np.empty(6)
        J_transpose_times_trig_into(trig(eta), f, out)
        np.testing.assert_allclose(out, J(eta).T @ f, rtol=1e-12, atol=1e-12)
        J_inv_transpose_times_trig_into(trig(eta), f, out)
        np.testing.assert_allclose(out, np.linalg.solve(J(eta).T, f), rtol=1e-10, atol=1e-10)


def test_bandwidth_is_the_continuous_pole_pair_of_the_eigenvalues():
    omega, zeta = bandwidth(0.95, 0.1)                       # the paper: a double eigenvalue 0.95
    np.testing.assert_allclose(omega, -np.log(0.95) / 0.1, rtol=1e-12)
    np.testing.assert_allclose(zeta, 1.0, rtol=1e-9)
    r, th, T = 0.9, 0.2, 0.05                                 # r e^(+-i th) = e^(s T), s = (ln r +- i th) / T
    omega, zeta = bandwidth((r * np.exp(1j * th), r * np.exp(-1j * th)), T)
    s = complex(np.log(r), th) / T
    np.testing.assert_allclose(omega, abs(s), rtol=1e-12)
    np.testing.assert_allclose(zeta, -s.real / abs(s), rtol=1e-12)
    with pytest.raises(ConfigurationError, match="negative real axis"):
        bandwidth((-0.5, 0.5), 0.1)


def test_adrc_observer_model_is_the_zoh_extended_double_integrator():
    T, b0 = 0.1, 0.37
    A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, 0.0, 0.0]])
    B = np.array([[0.0], [b0], [0.0]])
    Ad, Bd, *_ = scipy.signal.cont2discrete((A, B, np.eye(3), np.zeros((3, 1))), T, method="zoh")
    Phi, Gamma = extended_model(T, b0)
    np.testing.assert_allclose(Phi, Ad, atol=1e-14)
    np.testing.assert_allclose(Phi, scipy.linalg.expm(A * T), atol=1e-14)
    np.testing.assert_allclose(Gamma, Bd[:, 0], atol=1e-14)


@pytest.mark.parametrize("omega_o", [0.5, 3.0, 12.0])
def test_adrc_current_observer_places_a_triple_eigenvalue(omega_o):
    # the error of a current estimator evolves by (I - L C) Phi; its characteristic polynomial is (z - beta)^3
    T = 0.1
    Phi, _ = extended_model(T)
    L = current_observer_gains(omega_o, T)
    C = np.array([[1.0, 0.0, 0.0]])
    A = (np.eye(3) - np.outer(L, C)) @ Phi
    beta = np.exp(-omega_o * T)
    np.testing.assert_allclose(np.poly(A), np.poly([beta] * 3), atol=1e-12)


@pytest.fixture(scope="module")
def mission():
    sc = paper_scenario("perturbed_geso")
    return sc.reference(), sc.vehicle_parameters


@pytest.mark.parametrize("law", BASELINES)
def test_nominal_tracking_on_the_continuous_plant_is_stable(mission, law):
    ref, vehicle = mission
    res = simulate(ref, vehicle, plant="rk4", law=law, law_settings=TUNED[law], tail=30.0)
    assert not res.diverged
    err = np.abs(res.error)
    assert err[:, :3].max() < 0.2 and err[:, 3:].max() < 0.05          # tracks the 100 m mission closely
    # asymptotic stability: after 30 s at rest at the last way-point the error has decayed
    assert err[-1].max() < 0.05 * err[:, :3].max() + 1e-9
    assert err[-1].max() < 5e-3


def _hold(law, d, settings=None, observer=None):
    ref = hold_reference(T=0.1, duration=200.0)
    _, vehicle = paper_scenario("nominal").reference(), paper_scenario("nominal").vehicle_parameters
    return simulate(ref, vehicle, plant="rk4", law=law, law_settings=settings, observer=observer,
                    disturbance=Step(d, start=5.0), tail=0.0)


D = np.array([20.0, -10.0, 5.0, 0.01, -0.05, 0.1])            # a constant body force [N, N m]; angles stay small


def test_pd_alone_keeps_the_analytic_offset():
    # eq. (30) + PD at rest under a constant body force d: the earth-frame acceleration that d leaves,
    # J(eta) M^-1 d, is held by the PD term alone, K_P e = J(eta_d + e) M^-1 d (solved by scipy)
    res = _hold("paper", D)
    ctrl, _ = build_controller(0.1, law="paper")
    vehicle = paper_scenario("nominal").vehicle_parameters
    Minv = np.linalg.inv(vehicle.M_RB + vehicle.M_A)
    eta_d = np.array([0.0, 0.0, 10.0, 0.0, 0.0, 0.0])
    expected = scipy.optimize.fsolve(lambda e: ctrl.law.K_P * e - J(eta_d + e) @ Minv @ D, np.zeros(6), xtol=1e-13)
    np.testing.assert_allclose(res.error[-1], expected, rtol=1e-6)


@pytest.mark.parametrize("law", BASELINES + ["sampled+geso"])
def test_a_constant_disturbance_is_rejected(law):
    observer = None
    if law == "sampled+geso":
        law, observer = "sampled", ObserverSettings(eigenvalues=0.6, clutch_eps=0.0)
    res = _hold(law, D, TUNED.get(law), observer)
    pd = _hold("paper", D)                                   # the offset that PD alone keeps (test above)
    assert not res.diverged
    offset = np.abs(pd.error[-1])
    assert np.all(np.abs(res.error[-1]) < 2e-3 * offset + 1e-9), (res.error[-1], offset)


@pytest.mark.parametrize("law, key, value, message", [
    ("pid", "gain", 1.0, "no setting .gain.; it takes omega"),
    ("pid", "omega", -1.0, "finite numbers > 0"),
    ("adrc", "observer_bandwidth", [1, 2], "one number or 6"),
    ("cascaded-pid", "max_jerk", float("nan"), "finite numbers > 0"),
    ("ismc", "switching_gain", -0.1, ">= 0"),
])
def test_bad_settings_are_one_line_naming_the_key(law, key, value, message):
    with pytest.raises(ConfigurationError, match=message) as info:
        build_controller(0.1, law=law, law_settings={key: value})
    assert key in str(info.value) and "\n" not in str(info.value)


def test_a_law_without_eq_30_refuses_the_torque_refinement():
    with pytest.raises(ConfigurationError, match="nothing to refine"):
        build_controller(0.1, law="pid", prediction_iterations=3)


def test_a_scenario_takes_the_law_settings_and_names_a_bad_one():
    from auvtrack.io.scenario import ScenarioError

    base = paper_scenario("nominal")
    good = base.replace({"controller.law": "adrc", "plant.kind": "rk4",
                         "controller.law_settings": {"controller_bandwidth": 2.0}})
    assert good.simulate_kwargs()["law_settings"] == {"controller_bandwidth": 2.0}
    with pytest.raises(ScenarioError, match=r"controller\.law_settings\.bandwidth = 2\.0: law 'adrc' has no setting"):
        base.replace({"controller.law": "adrc", "controller.law_settings": {"bandwidth": 2.0}})
