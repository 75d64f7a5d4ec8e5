"""The GESO of section V: placement, estimation, rejection, clutch."""

import control
import numpy as np
import pytest
from conftest import hold_reference

from auvtrack.control.observers.geso import clutch, design_geso, extended_matrices
from auvtrack.errors import ObserverDesignError
from auvtrack.sim.disturbances import FromFunction, Step
from auvtrack.sim.engine import ObserverSettings, simulate


def test_extended_matrices_are_eq_40():
    A, B, C = extended_matrices(3, 0.1, "paper", scaled=False)
    expected = np.array([
        [0, 1, 0, 0, 0],
        [-1, 2, 0.01, 0, 0],
        [0, 0, 1, 0.1, 0],
        [0, 0, 0, 1, 0.1],
        [0, 0, 0, 0, 0],
    ])
    np.testing.assert_allclose(A, expected)
    np.testing.assert_allclose(B, [0, 0.01, 0, 0, 0])
    np.testing.assert_allclose(C, [1, 0, 0, 0, 0])
    A_int = extended_matrices(3, 0.1, "integrator", scaled=False)[0]
    assert A_int[-1, -1] == 1.0


@pytest.mark.parametrize("last_row", ["integrator", "paper"])
def test_gain_equals_python_control_acker(last_row):
    # python-control works on the unscaled system where it is well conditioned (T = 0.5, m = 2)
    eig = [0.1, 0.2, 0.3, 0.4]
    design = design_geso(2, eig, 0.5, last_row)
    A, _, C = extended_matrices(2, 0.5, last_row, scaled=False)
    L_ref = np.asarray(control.acker(A.T, C.reshape(-1, 1), eig)).ravel()
    np.testing.assert_allclose(design.L, L_ref, rtol=1e-9)


def test_placed_eigenvalues_in_paper_coordinates():
    eig = [0.02, 0.03, 0.05, 0.06, 0.08, 0.09]
    design = design_geso(4, eig, 0.1)
    closed = design.A_e - np.outer(design.L, [1, 0, 0, 0, 0, 0])
    # clustered eigenvalues are sensitive to rounding: 1e-5 is what double precision allows here
    np.testing.assert_allclose(np.sort(np.linalg.eigvals(closed).real), eig, atol=1e-5)


@pytest.mark.parametrize("order, T", [(4, 0.1), (6, 0.01), (8, 0.001)])
def test_repeated_eigenvalues_characteristic_polynomial(order, T):
    design = design_geso(order, 0.3, T)
    np.testing.assert_allclose(design.placed_polynomial, np.poly([0.3] * (order + 2)), atol=1e-9)


@pytest.mark.parametrize("bad, message", [
    (1.0, "on or outside the unit circle"),
    ([0.5j, 0.5j, 0.1, 0.1, 0.1, 0.1], "conjugate pairs"),
    ([0.1, 0.2], "expected 1 or 6 values"),
])
def test_bad_observer_eigenvalues(bad, message):
    with pytest.raises(ObserverDesignError, match=message):
        design_geso(4, bad, 0.1)
    with pytest.raises(ObserverDesignError, match="order m = 0"):
        design_geso(0, 0.5, 0.1)


def test_clutch():
    assert clutch(0.0, 10.0, 6.0) == 0.0
    assert clutch(3.0, 10.0, 6.0) == pytest.approx(np.sin(np.pi / 4) ** 10)
    assert clutch(6.0, 10.0, 6.0) == 1.0 and clutch(100.0, 10.0, 6.0) == 1.0


def _station_keeping(vehicle, disturbance, order, last_row="integrator", duration=150.0):
    ref = hold_reference(duration=duration)
    obs = ObserverSettings(order=order, eigenvalues=0.5, last_row=last_row, clutch_eps=0.0)
    return simulate(ref, vehicle, observer=obs, disturbance=disturbance, tail=0.0)


CONSTANT = Step([20.0, -10.0, 5.0, 0.5, -1.0, 2.0], start=5.0)
RAMP = FromFunction(lambda t: np.outer(np.maximum(t - 5.0, 0.0), [0.5, 0.2, -0.1, 0.01, 0.02, 0.05]), "ramp")


@pytest.mark.parametrize("disturbance, order", [(CONSTANT, 1), (RAMP, 2), (RAMP, 3)])
def test_integrator_chain_rejects_polynomial_disturbance_without_error(paper_auv, disturbance, order):
    res = _station_keeping(paper_auv, disturbance, order)
    assert not res.diverged
    last = slice(-50, None)
    scale = np.abs(res.d[last]).max(axis=0)
    np.testing.assert_allclose(res.d_hat[last], res.d[last], atol=1e-6 * scale.max())
    assert np.abs(res.error[last]).max() < 1e-8


def test_ramp_with_order_1_leaves_a_steady_error(paper_auv):
    res = _station_keeping(paper_auv, RAMP, 1)
    assert np.abs(res.error[-50:, 0]).max() > 1e-4


@pytest.mark.parametrize("order, rejects", [(1, False), (2, True)])
def test_paper_zero_row_rejects_one_degree_less(paper_auv, order, rejects):
    res = _station_keeping(paper_auv, CONSTANT, order, last_row="paper")
    err = np.abs(res.error[-50:]).max()
    assert (err < 1e-8) == rejects, err


@pytest.mark.parametrize("law", ["paper", "sampled"])       # the GESO on eta and on the velocity
def test_a_missed_step_advances_the_observer_model_without_innovation(law):
    # control_predict over n steps is z(k+n) = A_s^n z + sum_i A_s^i B_s gamma per channel: the
    # observer's own model (41) with no measurement, driven by the gamma last applied
    from auvtrack.control.observers import observer_state
    from auvtrack.control.settings import build_controller
    from auvtrack.control.step import control_predict, control_work

    ctrl, design = build_controller(0.1, law=law, observer=ObserverSettings())
    z = observer_state(ctrl.observer)
    rng = np.random.default_rng(3)
    z[0][:] = rng.normal(size=z[0].shape)
    work = control_work()
    work[3][:] = rng.normal(size=6)                          # the gamma of the last step
    expected = z[0].copy()
    for _ in range(4):
        expected = design.A_s @ expected + np.outer(design.B_s, work[3])
    control_predict(ctrl.observer, z, work, 4)
    np.testing.assert_allclose(z[0], expected, rtol=1e-12, atol=1e-12)
