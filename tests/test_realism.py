"""Realism options: reproducible draws, physical effects, anti-windup, bad input."""

import numpy as np
import pytest
from conftest import hold_reference

from auvtrack.control.settings import ObserverSettings
from auvtrack.errors import ConfigurationError
from auvtrack.sim.disturbances import Step
from auvtrack.sim.engine import simulate
from auvtrack.sim.realism import (
    MeasurementNoise,
    ModelUncertainty,
    OceanCurrent,
    Realism,
    Saturation,
    gauss_markov,
    perturbed_vehicle,
    realize,
)


def test_same_seed_same_draws(paper_auv):
    r = Realism(noise=MeasurementNoise(0.01, 0.001, 0.005, 0.0), current=OceanCurrent([0.1, 0, 0], 0.05), seed=7)
    a, b = realize(r, paper_auv, 500, 0.1), realize(r, paper_auv, 500, 0.1)
    for key in ("noise_eta", "noise_nu", "current_ned"):
        np.testing.assert_array_equal(a[key], b[key])
    c = realize(Realism(noise=r.noise, current=r.current, seed=8), paper_auv, 500, 0.1)
    assert not np.array_equal(a["noise_eta"], c["noise_eta"])


def test_gauss_markov_statistics():
    # stationary std and lag-one autocorrelation exp(-T/tau) of the first-order process
    rng = np.random.default_rng(0)
    T, tau, std = 0.1, 2.0, 0.3
    x = gauss_markov(rng, 400_000, 1, std, tau, T)[:, 0]
    assert x.std() == pytest.approx(std, rel=0.03)
    rho = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert rho == pytest.approx(np.exp(-T / tau), abs=0.005)


def test_white_noise_std(paper_auv):
    noise = MeasurementNoise(eta_std=[0.1, 0.2, 0.3, 0.01, 0.02, 0.03])
    eta, nu = noise.sample(np.random.default_rng(1), 100_000, 0.1)
    np.testing.assert_allclose(eta.std(axis=0), noise.eta_std, rtol=0.02)
    np.testing.assert_array_equal(nu, 0.0)


def test_perturbed_vehicle_scales_M_D_g(paper_auv):
    v = perturbed_vehicle(paper_auv, ModelUncertainty(1.3, 0.7, 1.1))
    np.testing.assert_allclose(v.M_RB + v.M_A, 1.3 * paper_auv.M)
    np.testing.assert_allclose(v.d_linear, 0.7 * paper_auv.d_linear)
    assert v.weight == pytest.approx(1.1 * paper_auv.weight)


def test_saturation_limits_tau_and_anti_windup_recovers(paper_auv):
    # a constant disturbance (20 N surge) larger than the limit for the first 60 s, then 5 N:
    # tau stays within the limit, and once the disturbance fits, the GESO rejects it exactly
    ref = hold_reference(duration=250.0)
    d = Step([20.0, 0, 0, 0, 0, 0], start=0.0) + Step([-15.0, 0, 0, 0, 0, 0], start=60.0)
    limits = [10.0, 50, 50, 10, 10, 10]
    res = simulate(ref, paper_auv, observer=ObserverSettings(order=1, eigenvalues=0.5, clutch_eps=0.0),
                   disturbance=d, realism=Realism(saturation=Saturation(limits)), tail=0.0)
    assert not res.diverged
    assert np.all(np.abs(res.tau) <= np.array(limits) + 1e-12)
    assert np.abs(res.tau[:500, 0]).max() == pytest.approx(10.0)     # saturated while d > limit
    assert np.abs(res.error[-100:]).max() < 1e-6                      # recovered without windup
    np.testing.assert_allclose(res.d_hat[-50:, 0], 5.0, atol=1e-6)


def test_constant_current_is_rejected_by_the_observer(paper_auv):
    # station keeping in a 0.2 m/s current: PD alone keeps a steady offset, the GESO (order 1) none
    ref = hold_reference(duration=300.0)
    current = Realism(current=OceanCurrent([0.2, 0.1, 0.0]))
    pd = simulate(ref, paper_auv, realism=current, tail=0.0)
    geso = simulate(ref, paper_auv, observer=ObserverSettings(order=1, eigenvalues=0.5), realism=current, tail=0.0)
    assert np.abs(pd.error[-100:, :2]).max() > 0.01
    assert np.abs(geso.error[-100:]).max() < 1e-6
    # the drag of the current is what the observer estimates: d_hat is a force against the current
    assert geso.d_hat[-1, 0] > 0 and geso.d_hat[-1, 1] > 0


def test_model_uncertainty_changes_the_run_and_is_reported(paper_auv):
    ref = hold_reference(duration=50.0)
    base = simulate(ref, paper_auv, eta0=ref.eta[0] + [1, 0, 0, 0, 0, 0], tail=0.0)
    off = simulate(ref, paper_auv, eta0=ref.eta[0] + [1, 0, 0, 0, 0, 0], tail=0.0,
                   realism=Realism(uncertainty=ModelUncertainty(1.2, 1.0, 1.0)))
    assert not np.allclose(base.eta, off.eta)
    assert "x1.2 M" in off.settings["realism"]


@pytest.mark.parametrize("make, message", [
    (lambda: MeasurementNoise(eta_std=-0.1), "noise eta_std"),
    (lambda: MeasurementNoise(nu_std=[0, 0, float("nan"), 0, 0, 0]), "noise nu_std"),
    (lambda: Saturation(0.0), "saturation tau_max"),
    (lambda: Saturation([1, 2, 3]), "saturation tau_max"),
    (lambda: ModelUncertainty(mass=0.0), "factor mass"),
    (lambda: OceanCurrent([0, 0]), "current mean"),
    (lambda: OceanCurrent(std=-1), "current std"),
    (lambda: Realism(seed=-1), "seed"),
])
def test_bad_realism_options(make, message):
    with pytest.raises(ConfigurationError, match=message):
        make()


def test_noise_on_a_single_step_is_measured_there_and_only_there(paper_auv):
    # the loop skips the noise addition for a run without noise: one noisy sample late in the
    # run must still reach the controller at its step, and change nothing before it
    ref = hold_reference(duration=5.0)
    n = len(ref.eta) - 1 + 10
    noise = np.zeros((n, 6))
    noise[30, 0] = 0.01                              # 1 cm in x, at step 30 only
    clean = simulate(ref, paper_auv, tail=1.0)
    noisy = simulate(ref, paper_auv, tail=1.0, noise_eta=noise)
    np.testing.assert_array_equal(noisy.eta[:31], clean.eta[:31])
    np.testing.assert_array_equal(noisy.tau[:30], clean.tau[:30])
    # at step 30 the PD law sees the vehicle 1 cm ahead of its station in x: it pushes back
    assert noisy.tau[30, 0] < clean.tau[30, 0]
    assert not np.array_equal(noisy.eta[32], clean.eta[32])
