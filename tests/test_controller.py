"""Computed torque (eq. (30)), PD law (31) and gains (35)-(36)."""

import numpy as np
import pytest
from conftest import smooth_reference

from auvtrack.control.computed_torque import deadbeat_gains, error_polynomial, pd_gains
from auvtrack.errors import ControllerDesignError
from auvtrack.sim.disturbances import Sinusoid
from auvtrack.sim.engine import simulate


def test_paper_gains():
    K_P, K_D = pd_gains(0.95, 0.1)  # section VI: K_D = 1, K_P = 0.25
    np.testing.assert_allclose(K_D, 1.0, rtol=1e-12)
    np.testing.assert_allclose(K_P, 0.25, rtol=1e-12)


def test_deadbeat_gains():
    K_P, K_D = deadbeat_gains(0.1)
    np.testing.assert_allclose(K_D, 20.0)
    np.testing.assert_allclose(K_P, 100.0)


@pytest.mark.parametrize("pair", [(0.9, 0.8), (0.5 + 0.3j, 0.5 - 0.3j), (-0.2, 0.7), (0.0, 0.0)])
def test_gains_place_the_roots_of_polynomial_34(pair):
    T = 0.05
    K_P, K_D = pd_gains(pair, T)
    roots = np.roots(error_polynomial(K_P[0], K_D[0], T))
    np.testing.assert_allclose(np.sort_complex(roots), np.sort_complex(np.array(pair, dtype=complex)), atol=1e-9)


def test_per_dof_eigenvalues():
    pairs = [0.9, (0.8, 0.7), 0.5, 0.95, (0.3 + 0.1j, 0.3 - 0.1j), 0.0]
    K_P, K_D = pd_gains(pairs, 0.1)
    assert K_D[0] == pytest.approx(2.0) and K_D[5] == pytest.approx(20.0)
    assert K_P[1] == pytest.approx(0.2 * 0.3 / 0.01)


@pytest.mark.parametrize("bad, message", [
    (1.0, "on or outside the unit circle"),
    (-1.2, "on or outside the unit circle"),
    ((0.5 + 0.2j, 0.5 + 0.2j), "complex-conjugate"),
    ((0.5, 0.6, 0.7), "expected one value, one pair or 6"),
    (float("nan"), "finite"),
])
def test_bad_eigenvalues_refused(bad, message):
    with pytest.raises(ControllerDesignError, match=message):
        pd_gains(bad, 0.1)


@pytest.mark.parametrize("pair", [(0.95, 0.95), (0.9, 0.7), (0.6 + 0.3j, 0.6 - 0.3j)])
def test_closed_loop_error_follows_eq_32(pair, paper_auv):
    # On the paper's own plant the compensated loop is exactly eq. (29): the measured error
    # obeys the recursion (32) and decays at the chosen eigenvalues.
    ref = smooth_reference()
    eta0 = ref.eta[0] + np.array([0.5, -0.3, 0.2, 0.05, -0.04, 0.1])
    res = simulate(ref, paper_auv, pd_eigenvalues=pair, eta0=eta0, tail=0.0)
    assert not res.diverged
    e = res.error
    T, K_P, K_D = res.T, res.K_P, res.K_D
    residual = e[2:] + (T * K_D - 2) * e[1:-1] + (1 + T**2 * K_P - T * K_D) * e[:-2]
    assert np.abs(residual).max() < 1e-9
    assert np.abs(e[:2]).max() > 0.01  # the start error is real
    # decay: the error after n steps is bounded by the slowest eigenvalue's rate
    rho = max(abs(complex(x)) for x in pair)
    n = 150
    assert np.abs(e[n]).max() <= 3 * n * rho ** (n - 1) * np.abs(e[:2]).max() + 1e-12  # + round-off floor


def test_nominal_tracking_is_exact_on_the_discrete_plant(paper_auv, remus):
    ref = smooth_reference()
    for vehicle in (paper_auv, remus):
        res = simulate(ref, vehicle)
        # the reference starts at rest, so what remains is the first step's error and round-off
        assert np.abs(res.error).max() < 1e-4


def test_measurable_disturbance_eq_37_restores_nominal_error(paper_auv):
    ref = smooth_reference()
    d = Sinusoid([10, 5, -5, 1, 2, 10], frequency=0.02)
    nominal = simulate(ref, paper_auv)
    perturbed = simulate(ref, paper_auv, disturbance=d)
    compensated = simulate(ref, paper_auv, disturbance=d, disturbance_feedforward=True)
    assert np.abs(perturbed.error).max() > 0.01
    np.testing.assert_allclose(compensated.error, nominal.error, atol=1e-9)


def test_long_mission_in_chunks_equals_one_run(paper_auv, monkeypatch):
    # the kernel continues from its state: running in chunks (for the progress bar) changes nothing
    from auvtrack.control.settings import ObserverSettings
    from auvtrack.sim import engine as simulation
    from auvtrack.sim.disturbances import paper_disturbance

    ref = smooth_reference(duration=400.0)
    whole = simulate(ref, paper_auv, observer=ObserverSettings(), disturbance=paper_disturbance())
    monkeypatch.setattr(simulation, "PROGRESS_CHUNK", 997)
    chunked = simulate(ref, paper_auv, observer=ObserverSettings(), disturbance=paper_disturbance(), progress=False)
    assert chunked.steps == whole.steps
    for name in ("eta", "nu", "tau", "d_hat"):
        np.testing.assert_array_equal(getattr(chunked, name), getattr(whole, name))


def test_metrics_agree_with_numpy(paper_auv):
    from auvtrack.sim.disturbances import paper_disturbance

    for res in (simulate(smooth_reference(), paper_auv, disturbance=Sinusoid([10, 0, 0, 0, 0, 10], 0.02)),
                simulate(smooth_reference(), paper_auv, plant="rk4", law="paper", observer=__import__(
                    "auvtrack.control.settings", fromlist=["ObserverSettings"]).ObserverSettings(eigenvalues=0.05),
                    disturbance=paper_disturbance())):
        m = res.metrics()
        if res.diverged:                      # a diverged run did not track: +inf, the sound part apart
            assert m["max_position_error_m"] == np.inf and m["failed"]
            m = {**m, **m["errors_until_divergence"]}
        e = res.error
        e = e[np.all(np.isfinite(e), axis=1)]
        pos = np.linalg.norm(e[:, :3], axis=1)
        assert m["max_position_error_m"] == pytest.approx(pos.max(), rel=1e-12)
        assert m["rms_position_error_m"] == pytest.approx(np.sqrt(np.mean(pos**2)), rel=1e-12)
        np.testing.assert_allclose(m["max_orientation_error_rad"], np.abs(e[:, 3:]).max(axis=0), rtol=1e-12)
        assert m["diverged"] == res.diverged
