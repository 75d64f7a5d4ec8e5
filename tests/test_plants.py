"""The plants: the paper's discrete model (26)-(27) and RK4 under zero-order hold."""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from auvtrack.errors import ConfigurationError
from auvtrack.model.dynamics import VehicleModel, potential_energy
from auvtrack.model.kinematics import J
from auvtrack.plants import EulerPlant, RK4Plant, make_plant

ETA0 = np.array([1.0, -2.0, 10.0, 0.2, -0.3, 0.7])
NU0 = np.array([1.2, 0.3, -0.2, 0.4, 0.2, -0.3])
TAU = np.array([30.0, -5.0, 8.0, 0.5, -2.0, 3.0])


def test_euler_step_is_eq_26_27_term_by_term(paper_auv):
    model = VehicleModel(paper_auv)
    T = 0.1
    d = np.array([1.0, 2.0, -3.0, 0.1, 0.2, -0.3])
    M = model.M
    C, D, g = model.coriolis(NU0), model.damping(NU0), model.restoring(ETA0)
    eta_expected = ETA0 + T * J(ETA0) @ NU0                                             # eq. (26)
    nu_expected = (NU0 - T * np.linalg.solve(M, (C + D) @ NU0) - T * np.linalg.solve(M, g)
                   + T * np.linalg.solve(M, TAU + d))                                    # eq. (27)
    eta1, nu1 = EulerPlant(paper_auv, T).step(ETA0, NU0, TAU, d)
    np.testing.assert_allclose(eta1, eta_expected, rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(nu1, nu_expected, rtol=1e-12, atol=1e-12)


def _reference_solution(params, t_end, tau):
    model = VehicleModel(params)

    def rhs(_, x):
        return np.concatenate([J(x[:6]) @ x[6:], model.acceleration(x[:6], x[6:], tau)])

    sol = solve_ivp(rhs, (0.0, t_end), np.concatenate([ETA0, NU0]), method="DOP853", rtol=1e-13, atol=1e-13)
    return sol.y[:, -1]


@pytest.mark.parametrize("vehicle", ["paper_auv", "remus"])
def test_rk4_converges_at_fourth_order_against_solve_ivp(vehicle, request):
    params = request.getfixturevalue(vehicle)
    T, steps = 0.1, 10
    exact = _reference_solution(params, T * steps, TAU)
    errors = []
    for substeps in (1, 2, 4, 8):
        plant = RK4Plant(params, T, substeps)
        eta, nu = ETA0, NU0
        for _ in range(steps):
            eta, nu = plant.step(eta, nu, TAU)
        errors.append(np.abs(np.concatenate([eta, nu]) - exact).max())
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] < 1e-6
    assert np.all((orders > 3.6) & (orders < 4.6)), (errors, orders)


@pytest.mark.parametrize("name", ["euler", "rk4"])
def test_neutral_vehicle_at_rest_stays_at_rest(name, paper_auv, remus):
    for params in (paper_auv, remus):
        plant = make_plant(name, params, 0.1)
        eta, nu = np.array([5.0, 3.0, 20.0, 0.0, 0.0, 1.0]), np.zeros(6)
        for _ in range(200):
            eta, nu = plant.step(eta, nu, np.zeros(6))
        np.testing.assert_allclose(nu, 0.0, atol=1e-14)
        np.testing.assert_allclose(eta, [5.0, 3.0, 20.0, 0.0, 0.0, 1.0], atol=1e-14)


@pytest.mark.parametrize("vehicle", ["paper_auv", "remus"])
def test_small_pitch_oscillates_at_restoring_frequency(vehicle, request):
    params = request.getfixturevalue(vehicle)
    params = dataclasses.replace(params, d_linear=np.zeros(6), d_quadratic=np.zeros(6))
    M = params.M_RB + params.M_A
    k = params.weight * params.r_g[2] - params.buoyancy * params.r_b[2]  # W * BG [N m]
    # pitch couples to surge through M[0, 4] = m z_g: effective inertia is the Schur complement
    inertia = M[4, 4] - M[0, 4] ** 2 / M[0, 0]
    omega = np.sqrt(k / inertia)
    T = 0.02
    plant = RK4Plant(params, T, 2)
    eta, nu = np.array([0, 0, 0, 0, 1e-3, 0.0]), np.zeros(6)
    n = int(4 * 2 * np.pi / omega / T)
    pitch = np.empty(n)
    for i in range(n):
        eta, nu = plant.step(eta, nu, np.zeros(6))
        pitch[i] = eta[4]
    t = (np.arange(n) + 1) * T
    down = np.flatnonzero((pitch[:-1] > 0) & (pitch[1:] <= 0))
    # linear interpolation of the downward zero crossings
    crossings = t[down] + T * pitch[down] / (pitch[down] - pitch[down + 1])
    period = np.diff(crossings).mean()
    assert len(crossings) >= 3
    assert period == pytest.approx(2 * np.pi / omega, rel=1e-3)


def test_power_balance_along_rk4_trajectory(remus):
    # d/dt (1/2 nu^T M nu + V(eta)) = nu^T (tau - D(nu) nu + tau_hull(nu)), integrated over the run
    # (C stays power-neutral with Fossen's Munk pairs zeroed: they are zeroed in skew-symmetric pairs)
    params = dataclasses.replace(remus, buoyancy=0.98 * remus.weight, r_b=np.array([0.01, 0.0, -0.01]))
    model = VehicleModel(params)
    M = model.M
    T, n = 0.01, 400
    plant = RK4Plant(params, T, 1)
    eta, nu = ETA0.copy(), NU0.copy()
    tau = np.array([20.0, 3.0, -4.0, 0.2, 1.0, -1.0]) * 0.3
    energy = [0.5 * nu @ M @ nu + potential_energy(params, eta)]
    power = [nu @ (tau - model.damping(nu) @ nu + model.hull_forces(nu))]
    for _ in range(n):
        eta, nu = plant.step(eta, nu, tau)
        energy.append(0.5 * nu @ M @ nu + potential_energy(params, eta))
        power.append(nu @ (tau - model.damping(nu) @ nu + model.hull_forces(nu)))
    power = np.array(power)
    # Simpson's rule over the n intervals (n even)
    work = T / 3 * (power[0] + power[-1] + 4 * power[1:-1:2].sum() + 2 * power[2:-1:2].sum())
    assert abs(energy[-1] - energy[0]) > 1.0  # the balance is not trivially zero
    assert energy[-1] - energy[0] == pytest.approx(work, rel=1e-5)


def test_plant_parameters_validated(paper_auv):
    with pytest.raises(ConfigurationError, match="sampling time T"):
        make_plant("euler", paper_auv, 0.0)
    with pytest.raises(ConfigurationError, match="substeps"):
        make_plant("rk4", paper_auv, 0.1, substeps=0)
    with pytest.raises(ConfigurationError, match="allowed: 'euler', 'rk4'"):
        make_plant("midpoint", paper_auv, 0.1)
    with pytest.raises(ValueError, match="finite"):
        make_plant("euler", paper_auv, 0.1).step(ETA0, NU0, [np.nan, 0, 0, 0, 0, 0])


@pytest.mark.parametrize("plant", ["euler", "rk4"])
@pytest.mark.parametrize("angle_noise", [0.0, 0.02])
def test_the_simulated_vehicle_moves_by_its_true_state_whatever_the_measurement(plant, angle_noise, paper_auv):
    # The loop shares the sines and cosines of the measured angles with the plant when the
    # angles carry no noise.  Whatever the noise, the plant must move by the true state: its
    # trajectory is the plant stepped on its own (Plant.step, which evaluates J(eta) and g(eta)
    # of the true state) with the loop's tau + d, step by step.
    from auvtrack.planning import paper_reference
    from auvtrack.plants import make_plant
    from auvtrack.sim.disturbances import paper_disturbance, sample
    from auvtrack.sim.engine import simulate

    ref = paper_reference()
    n = 400
    rng = np.random.default_rng(3)
    noise = np.zeros((len(ref.t) - 1, 6))
    noise[:, 3:] = angle_noise * rng.standard_normal((len(ref.t) - 1, 3))
    noise[:, :3] = 0.05 * rng.standard_normal((len(ref.t) - 1, 3))   # position noise: never shared
    res = simulate(ref, paper_auv, plant=plant, noise_eta=noise, disturbance=paper_disturbance(), tail=0.0)
    d = sample(paper_disturbance(), res.t[:-1])
    p = make_plant(plant, paper_auv, ref.T)
    for k in range(n):
        eta, nu = p.step(res.eta[k], res.nu[k], res.tau[k], d[k])
        np.testing.assert_allclose(eta, res.eta[k + 1], rtol=0, atol=1e-12)
        np.testing.assert_allclose(nu, res.nu[k + 1], rtol=0, atol=1e-12)
