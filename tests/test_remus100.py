"""REMUS 100 as Fossen publishes it: auvtrack's model against the published equations, term for term.

The reference below is written from the equations of Fossen's Python Vehicle
Simulator (``vehicles/remus100.py``, ``lib/gnc.py``: m2c, gvect, Hmtrx,
forceLiftDrag, crossFlowDrag, Hoerner) and, for the vertical-plane cross-flow
drag, MSS ``LIBRARY/modeling/crossFlowDrag.m``: plain NumPy, one published
formula after the other, not auvtrack's kernels.  Its inputs are the numbers
printed in those files, not the vehicle file's.
"""

from __future__ import annotations

import copy
import math
import tomllib

import numpy as np
import pytest

from auvtrack.errors import VehicleFileError
from auvtrack.model.dynamics import VehicleModel
from auvtrack.model.shipped import shipped_file
from auvtrack.model.vehicle import load_vehicle, vehicle_from_dict

RHO, G = 1026.0, 9.81
L, DIAM = 1.6, 0.19


def _S(a):
    return np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])


def _m2c(M, nu):
    M = 0.5 * (M + M.T)
    a = M[:3, :3] @ nu[:3] + M[:3, 3:] @ nu[3:]
    b = M[3:, :3] @ nu[:3] + M[3:, 3:] @ nu[3:]
    C = np.zeros((6, 6))
    C[:3, 3:] = -_S(a)
    C[3:, :3] = -_S(a)
    C[3:, 3:] = -_S(b)
    return C


def _hoerner(B, T):
    d1 = [0.0109, 0.1766, 0.3530, 0.4519, 0.4728, 0.4929, 0.4933, 0.5585, 0.6464, 0.8336, 0.9880, 1.3081, 1.6392,
          1.8600, 2.3129, 2.6000, 3.0088, 3.4508, 3.7379, 4.0031]
    d2 = [1.9661, 1.9657, 1.8976, 1.7872, 1.5837, 1.2786, 1.2108, 1.0836, 0.9986, 0.8796, 0.8284, 0.7599, 0.6914,
          0.6571, 0.6307, 0.5962, 0.5868, 0.5859, 0.5599, 0.5593]
    return np.interp(B / (2 * T), d1, d2)


class PublishedRemus100:
    """Fossen's REMUS 100: the constants and dynamics() of remus100.py, written out again."""

    def __init__(self, vertical_crossflow=False):
        self.vertical = vertical_crossflow
        a, b = L / 2, DIAM / 2
        self.S = 0.7 * L * DIAM
        self.CD_0 = 0.42 * math.pi * b**2 / self.S
        m = 4 / 3 * math.pi * RHO * a * b**2
        Ix, Iy = 2 / 5 * m * b**2, 1 / 5 * m * (a**2 + b**2)
        self.r_bg, self.r_bb = np.array([0, 0, 0.02]), np.zeros(3)
        H = np.eye(6)
        H[:3, 3:] = _S(self.r_bg).T
        self.MRB = H.T @ np.diag([m, m, m, Ix, Iy, Iy]) @ H
        self.W = self.B = m * G
        e = math.sqrt(1 - (b / a) ** 2)
        alpha_0 = 2 * (1 - e**2) / e**3 * (0.5 * math.log((1 + e) / (1 - e)) - e)
        beta_0 = 1 / e**2 - (1 - e**2) / (2 * e**3) * math.log((1 + e) / (1 - e))
        k1, k2 = alpha_0 / (2 - alpha_0), beta_0 / (2 - beta_0)
        kp = e**4 * (beta_0 - alpha_0) / ((2 - e**2) * (2 * e**2 - (2 - e**2) * (beta_0 - alpha_0)))
        self.MA = np.diag([m * k1, m * k2, m * k2, 0.3 * Ix, kp * Iy, kp * Iy])
        self.M = self.MRB + self.MA
        self.Minv = np.linalg.inv(self.M)
        w_roll = math.sqrt(self.W * (self.r_bg[2] - self.r_bb[2]) / self.M[3][3])
        w_pitch = math.sqrt(self.W * (self.r_bg[2] - self.r_bb[2]) / self.M[4][4])
        self.D0 = np.diag([self.M[0][0] / 20, self.M[1][1] / 20, self.M[2][2] / 20, self.M[3][3] * 2 * 0.3 * w_roll,
                           self.M[4][4] * 2 * 0.8 * w_pitch, self.M[5][5] / 1])

    def lift_drag(self, alpha, U_r):
        AR = DIAM**2 / self.S
        CL_alpha = math.pi * AR / (1 + math.sqrt(1 + (AR / 2) ** 2))
        CL = CL_alpha * alpha
        CD = self.CD_0 + CL**2 / (math.pi * 0.7 * AR)
        F_drag = 0.5 * RHO * U_r**2 * self.S * CD
        F_lift = 0.5 * RHO * U_r**2 * self.S * CL
        return np.array([math.cos(alpha) * (-F_drag) - math.sin(alpha) * (-F_lift), 0,
                         math.sin(alpha) * (-F_drag) + math.cos(alpha) * (-F_lift), 0, 0, 0])

    def crossflow(self, nu_r):
        dx = L / 20
        Cd = _hoerner(DIAM, DIAM)
        Yh = Zh = Mh = Nh = 0.0
        xL = -L / 2
        for _ in range(21):
            Ucf = abs(nu_r[1] + xL * nu_r[5]) * (nu_r[1] + xL * nu_r[5])
            Yh -= 0.5 * RHO * DIAM * Cd * Ucf * dx
            Nh -= 0.5 * RHO * DIAM * Cd * xL * Ucf * dx
            if self.vertical:                      # MSS crossFlowDrag.m, the heave/pitch half
                U_v = abs(nu_r[2] + xL * nu_r[4]) * (nu_r[2] + xL * nu_r[4])
                Zh -= 0.5 * RHO * DIAM * Cd * U_v * dx
                Mh -= 0.5 * RHO * DIAM * Cd * xL * U_v * dx
            xL += dx
        return np.array([0, Yh, Zh, 0, Mh, Nh])

    def nu_dot(self, eta, nu, u_actual, nu_c):
        Dnu_c = np.array([nu[5] * nu_c[1], -nu[5] * nu_c[0], 0, 0, 0, 0])
        nu_r = nu - nu_c
        alpha = math.atan2(nu_r[2], nu_r[0])
        U = math.sqrt(nu[0] ** 2 + nu[1] ** 2 + nu[2] ** 2)
        U_r = math.sqrt(nu_r[0] ** 2 + nu_r[1] ** 2 + nu_r[2] ** 2)
        delta_r, delta_s, n = u_actual
        n_rps = n / 60
        Va = 0.944 * U
        D_prop, t_prop, Ja_max = 0.14, 0.1, 0.6632
        KT_0, KQ_0, KT_max, KQ_max = 0.4566, 0.0700, 0.1798, 0.0312
        if n_rps > 0:
            X_prop = RHO * D_prop**4 * (KT_0 * abs(n_rps) * n_rps + (KT_max - KT_0) / Ja_max * (Va / D_prop) * abs(n_rps))
            K_prop = RHO * D_prop**5 * (KQ_0 * abs(n_rps) * n_rps + (KQ_max - KQ_0) / Ja_max * (Va / D_prop) * abs(n_rps))
        else:
            X_prop = RHO * D_prop**4 * KT_0 * abs(n_rps) * n_rps
            K_prop = RHO * D_prop**5 * KQ_0 * abs(n_rps) * n_rps
        CRB = _m2c(self.MRB, nu_r)
        CA = _m2c(self.MA, nu_r)
        for i, j in ((4, 0), (0, 4), (4, 2), (2, 4), (5, 0), (0, 5), (5, 1), (1, 5)):
            CA[i][j] = 0
        C = CRB + CA
        D = self.D0.copy()
        D[0][0] *= math.exp(-3 * U_r)
        D[1][1] *= math.exp(-3 * U_r)
        phi, theta = eta[3], eta[4]
        W, B, rg, rb = self.W, self.B, self.r_bg, self.r_bb
        sth, cth, sphi, cphi = math.sin(theta), math.cos(theta), math.sin(phi), math.cos(phi)
        g = np.array([(W - B) * sth, -(W - B) * cth * sphi, -(W - B) * cth * cphi,
                      -(rg[1] * W - rb[1] * B) * cth * cphi + (rg[2] * W - rb[2] * B) * cth * sphi,
                      (rg[2] * W - rb[2] * B) * sth + (rg[0] * W - rb[0] * B) * cth * cphi,
                      -(rg[0] * W - rb[0] * B) * cth * sphi - (rg[1] * W - rb[1] * B) * sth])
        U_rh = math.sqrt(nu_r[0] ** 2 + nu_r[1] ** 2)
        U_rv = math.sqrt(nu_r[0] ** 2 + nu_r[2] ** 2)
        A_fin, x_fin = 2 * 0.00665, -L / 2
        X_r = -0.5 * RHO * U_rh**2 * A_fin * 0.5 * delta_r**2
        X_s = -0.5 * RHO * U_rv**2 * A_fin * 0.7 * delta_s**2
        Y_r = -0.5 * RHO * U_rh**2 * A_fin * 0.5 * delta_r
        Z_s = -0.5 * RHO * U_rv**2 * A_fin * 0.7 * delta_s
        tau = np.array([(1 - t_prop) * X_prop + X_r + X_s, Y_r, Z_s, K_prop / 10, -1 * x_fin * Z_s, x_fin * Y_r])
        tau_sum = tau + self.lift_drag(alpha, U_r) + self.crossflow(nu_r) - (C + D) @ nu_r - g
        return Dnu_c + self.Minv @ tau_sum


def _states(rng, n, current):
    """Random states: speeds 0.2-2.5 m/s, angles to 30 deg, rates to 0.5 rad/s, fins within 15 deg, 0-1525 rpm."""
    out = []
    for _ in range(n):
        eta = np.concatenate([rng.uniform(-50, 50, 3), rng.uniform(-0.5, 0.5, 2), rng.uniform(-np.pi, np.pi, 1)])
        nu = np.concatenate([[rng.uniform(0.2, 2.5)], rng.uniform(-0.4, 0.4, 2), rng.uniform(-0.5, 0.5, 3)])
        u = np.array([rng.uniform(-0.26, 0.26), rng.uniform(-0.26, 0.26), rng.uniform(-300, 1525)])
        nu_c = np.zeros(6)
        if current:
            nu[3] = nu[4] = 0.0            # the published current rate is r-only: exact without roll and pitch rates
            V, beta = rng.uniform(0, 1.0), rng.uniform(-np.pi, np.pi)
            nu_c[:2] = V * math.cos(beta - eta[5]), V * math.sin(beta - eta[5])
        out.append((eta, nu, u, nu_c))
    return out


@pytest.fixture(scope="module")
def remus():
    return VehicleModel(load_vehicle("remus100"))


def _auvtrack_nu_dot(model, eta, nu, u, nu_c):
    return model.acceleration(eta, nu, model.actuator_forces(nu, u, nu_c), nu_c)


@pytest.mark.parametrize("current", [False, True], ids=["still water", "current"])
def test_remus100_equals_the_published_equations_term_for_term(remus, current):
    ref = PublishedRemus100()
    rng = np.random.default_rng(12 + current)
    worst = 0.0
    for eta, nu, u, nu_c in _states(rng, 1000, current):
        want = ref.nu_dot(eta, nu, u, nu_c)
        got = _auvtrack_nu_dot(remus, eta, nu, u, nu_c)
        worst = max(worst, np.abs(got - want).max() / np.abs(want).max())
    assert worst <= 1e-9, worst


def _remus_data():
    return tomllib.loads(shipped_file("vehicles", "remus100").read_text(encoding="utf-8"))


def test_vertical_crossflow_equals_the_published_strip_sum():
    """MSS writes the heave strip velocity w + x q and the pitch moment -x Z; over the symmetric strips the
    same sums as the physical w - x q and -x dZ that auvtrack integrates."""
    data = _remus_data()
    data["hydrodynamics"]["crossflow"]["planes"] = ["horizontal", "vertical"]
    model = VehicleModel(vehicle_from_dict(data))
    ref = PublishedRemus100(vertical_crossflow=True)
    rng = np.random.default_rng(5)
    for eta, nu, u, nu_c in _states(rng, 200, False):
        want = ref.nu_dot(eta, nu, u, nu_c)
        got = _auvtrack_nu_dot(model, eta, nu, u, nu_c)
        assert np.abs(got - want).max() <= 1e-9 * np.abs(want).max()


def test_full_speed_matches_the_published_2_5_m_per_s(remus):
    """remus100.py: 'The maximum speed of 2.5 m/s is obtained when the propeller runs at 1525 rpm'."""
    from scipy.optimize import brentq

    def surge_acc(u):
        nu = np.array([u, 0, 0, 0, 0, 0.0])
        return _auvtrack_nu_dot(remus, np.zeros(6), nu, np.array([0, 0, 1525.0]), np.zeros(6))[0]
    assert brentq(surge_acc, 0.5, 4.0) == pytest.approx(2.5, rel=0.03)


def test_current_rate_is_the_rotation_of_a_current_fixed_in_ned(remus):
    """nu_c_dot = nu_c x omega: the derivative of R(t)^T v_c for a constant NED current, by finite differences."""
    from scipy.spatial.transform import Rotation
    v_n = np.array([0.3, -0.2, 0.05])
    omega = np.array([0.1, -0.2, 0.3])
    R0 = Rotation.from_euler("ZYX", [0.4, 0.2, -0.1])
    h = 1e-6
    R1 = R0 * Rotation.from_rotvec(omega * h)                     # body rates omega for h seconds
    fd = (R1.inv().apply(v_n) - R0.inv().apply(v_n)) / h
    nu_c = np.concatenate([R0.inv().apply(v_n), np.zeros(3)])
    nu = np.concatenate([[1.2, 0.0, 0.0], omega])
    eta = np.concatenate([np.zeros(3), R0.as_euler("ZYX")[::-1]])
    tau = remus.actuator_forces(nu, [0, 0, 800.0], nu_c)
    with_current = remus.acceleration(eta, nu, tau, nu_c)
    nu_r_dot = np.linalg.solve(remus.M, tau - remus.forces(eta, nu, nu_c))
    np.testing.assert_allclose((with_current - nu_r_dot)[:3], fd, rtol=1e-5, atol=1e-9)


def test_model_options_change_only_what_they_name(remus):
    """With the options removed the model is eq. (1) of the paper, C(nu) from M and a diagonal D."""
    data = _remus_data()
    bare = copy.deepcopy(data)
    del bare["hydrodynamics"]
    plain = VehicleModel(vehicle_from_dict(bare))
    assert plain.arrays.hydro is None and plain.arrays.ca_keep is None   # the paper's kernels, no option code
    nu = np.array([1.5, 0.1, -0.05, 0.02, 0.03, -0.04])
    eta = np.array([0, 0, 5, 0.1, -0.05, 0.3])
    C = plain.coriolis(nu)
    np.testing.assert_allclose(C + C.T, 0, atol=1e-12)               # skew-symmetric
    D = plain.damping(nu)
    want = C @ nu + D @ nu + plain.restoring(eta)
    np.testing.assert_allclose(plain.forces(eta, nu), want, rtol=1e-12)
    # the Munk pairs Fossen zeroes are zero in C_A and only there
    CA = remus.coriolis(nu) - _m2c(remus.arrays.M_RB, nu)
    full = _m2c(remus.arrays.M_A, nu)
    zeroed = np.zeros((6, 6), dtype=bool)
    for i, j in ((4, 0), (0, 4), (4, 2), (2, 4), (5, 0), (0, 5), (5, 1), (1, 5)):
        zeroed[i, j] = True
    np.testing.assert_allclose(CA[zeroed], 0.0, atol=1e-15)
    np.testing.assert_allclose(CA[~zeroed], full[~zeroed], rtol=1e-12, atol=1e-15)
    assert np.abs(full[zeroed]).max() > 0.1                            # the pairs are not zero by themselves
    # linear damping decays as exp(-3 U) in surge and sway only
    ratio = np.diag(remus.damping(nu)) / plain.arrays.d_linear
    np.testing.assert_allclose(ratio, [math.exp(-3 * np.linalg.norm(nu[:3]))] * 2 + [1, 1, 1, 1], rtol=1e-12)


@pytest.mark.parametrize(("path", "value", "needle"), [
    (("hydrodynamics", "rigid_body_coriolis"), "sideways", "hydrodynamics.rigid_body_coriolis"),
    (("hydrodynamics", "added_mass_coriolis_omit"), ["surge-surge"], "hydrodynamics.added_mass_coriolis_omit"),
    (("hydrodynamics", "lift", "area"), {"value": -1.0, "unit": "m^2", "source": "x"}, "hydrodynamics.lift.area"),
    (("hydrodynamics", "crossflow", "strips"), 0, "hydrodynamics.crossflow.strips"),
    (("hydrodynamics", "crossflow", "planes"), [], "hydrodynamics.crossflow.planes"),
    (("hydrodynamics", "linear_damping_decay", "dofs"), ["forward"], "hydrodynamics.linear_damping_decay.dofs"),
    (("hydrodynamics", "source"), "", "hydrodynamics.source"),
    (("fins", 0, "max_angle"), {"value": 0.0, "unit": "deg", "source": "x"}, "fins[0].max_angle"),
    (("fins", 1, "max_angle"), {"value": -5.0, "unit": "deg", "source": "x"}, "fins[1].max_angle"),
    (("fins", 0, "force"), "surge", "fins[0].force"),
    (("fins", 0, "max_rate"), {"value": 0.0, "unit": "deg/s", "source": "x"}, "fins[0].max_rate"),
    (("propeller", "max_rpm"), {"value": 0.0, "unit": "rpm", "source": "x"}, "propeller.max_rpm"),
    (("propeller", "wake_fraction"), {"value": 1.2, "unit": "1", "source": "x"}, "propeller.wake_fraction"),
    (("propeller", "diameter"), {"value": 0.14, "unit": "in", "source": "x"}, "propeller.diameter"),
])
def test_bad_model_options_and_actuators_name_the_key(path, value, needle):
    data = _remus_data()
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    with pytest.raises(VehicleFileError) as err:
        vehicle_from_dict(data, origin="remus.toml")
    assert needle in str(err.value) and "\n" not in str(err.value)
    assert err.value.field == needle


def test_a_torpedo_needs_fins_and_a_propeller():
    data = _remus_data()
    del data["propeller"]
    with pytest.raises(VehicleFileError, match="propeller is missing"):
        vehicle_from_dict(data)
    data = _remus_data()
    del data["fins"]
    with pytest.raises(VehicleFileError, match="fins is missing"):
        vehicle_from_dict(data)


def _J(eta):
    """Fossen's J(eta) = diag(Rzyx, Tzyx) (PVS lib/gnc.py Rzyx, Tzyx)."""
    phi, theta, psi = eta[3:]
    cphi, sphi, cth, sth, cpsi, spsi = (math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta),
                                        math.cos(psi), math.sin(psi))
    R = np.array([[cpsi * cth, -spsi * cphi + cpsi * sth * sphi, spsi * sphi + cpsi * cphi * sth],
                  [spsi * cth, cpsi * cphi + sphi * sth * spsi, -cpsi * sphi + sth * spsi * cphi],
                  [-sth, cth * sphi, cth * cphi]])
    Tm = np.array([[1, sphi * sth / cth, cphi * sth / cth], [0, cphi, -sphi], [0, sphi / cth, cphi / cth]])
    J = np.zeros((6, 6))
    J[:3, :3], J[3:, 3:] = R, Tm
    return J


def _step_commands(T, seconds):
    """remus100.py stepInput(): rudder 5 deg until 100 s, stern planes -5 deg until 50 s, 1525 rpm."""
    t = np.arange(int(round(seconds / T))) * T
    return np.column_stack([np.where(t > 100, 0.0, math.radians(5)), np.where(t > 50, 0.0, math.radians(-5)),
                            np.full(len(t), 1525.0)])


@pytest.mark.slow
def test_plant_flies_the_published_equations_with_lagged_rate_limited_actuators():
    """The rk4 plant with the fins and propeller against SciPy's solve_ivp of the published equations
    with the actuators' ODE x' = clip((c - x) / T_x, -rate, rate), x in its limits."""
    from scipy.integrate import solve_ivp

    from auvtrack.plants.torpedo import simulate_commands
    ref = PublishedRemus100()
    T, seconds = 0.02, 60.0
    cmd = _step_commands(T, seconds)
    tc = np.array([0.1, 0.1, 1.0])
    rate = np.array([math.radians(60), math.radians(60), np.inf])

    def rhs(t, x):
        eta, nu, u = x[:6], x[6:12], x[12:]
        c = cmd[min(int(t / T + 1e-9), len(cmd) - 1)]
        u_dot = np.clip((c - u) / tc, -rate, rate)
        return np.concatenate([_J(eta) @ nu, ref.nu_dot(eta, nu, u, np.zeros(6)), u_dot])
    x, ts = np.zeros(15), np.arange(len(cmd) + 1) * T
    want = [x]
    for k in range(len(cmd)):                         # interval by interval: the commands jump at the sample times
        sol = solve_ivp(rhs, (ts[k], ts[k + 1]), x, rtol=1e-10, atol=1e-10, method="DOP853")
        x = sol.y[:, -1]
        want.append(x)
    want = np.array(want)
    got = simulate_commands(load_vehicle("remus100"), cmd, T, plant="rk4", substeps=4)
    path = np.linalg.norm(want[-1, :3] - want[0, :3])
    err = np.abs(got.eta[:, :3] - want[:, :3]).max()
    assert path > 50.0                                # it went somewhere: from rest to 2.5 m/s, turning and climbing
    assert err <= 1e-3 * path, (err, path)
    np.testing.assert_allclose(got.u[:, 2], want[:, 14], rtol=1e-9)      # the rpm lag, exact
    np.testing.assert_allclose(got.u[:, :2], want[:, 12:14], atol=1e-7)  # the fins: lag and rate limit


def test_the_paper_auv_takes_the_same_options():
    """[hydrodynamics] is a vehicle-file option: the paper's hull with lift and cross-flow (its own L and D)."""
    data = tomllib.loads(shipped_file("vehicles", "paper-auv").read_text(encoding="utf-8"))
    plain = VehicleModel(vehicle_from_dict(copy.deepcopy(data)))
    L, D = data["parameters"]["length"]["value"], data["parameters"]["diameter"]["value"]
    m = lambda v, u="m": {"value": v, "unit": u, "source": "test: the paper's hull"}  # noqa: E731
    data["hydrodynamics"] = {
        "source": "test", "lift": {"source": "test", "span": m(D), "area": m(0.7 * L * D, "m^2"),
                                   "parasitic_drag_coefficient": m(0.05, "1"), "oswald_efficiency": m(0.7, "1")},
        "crossflow": {"source": "test", "length": m(L), "width": m(D), "drag_coefficient": m(1.0, "1"),
                      "planes": ["horizontal", "vertical"]}}
    hull = VehicleModel(vehicle_from_dict(data))
    eta = np.array([0, 0, 5, 0.05, 0.1, 0.3])
    nu = np.array([1.5, 0.1, 0.2, 0.0, 0.05, -0.05])
    # lift and cross-flow only: the same model as the paper's, minus the hull forces, each written out here
    np.testing.assert_allclose(hull.forces(eta, nu), plain.forces(eta, nu) - hull.hull_forces(nu), rtol=1e-12)
    alpha = math.atan2(nu[2], nu[0])
    S, AR = 0.7 * L * D, D**2 / (0.7 * L * D)
    CL = math.pi * AR / (1 + math.sqrt(1 + (AR / 2) ** 2)) * alpha
    rho = data["parameters"]["rho"]["value"]
    q = 0.5 * rho * (nu[:3] @ nu[:3]) * S
    lift_x = math.cos(alpha) * -(q * (0.05 + CL**2 / (math.pi * 0.7 * AR))) + math.sin(alpha) * q * CL
    assert hull.hull_forces(nu)[0] == pytest.approx(lift_x, rel=1e-12)
