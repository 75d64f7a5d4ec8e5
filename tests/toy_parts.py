"""Toy parts registered from outside the package (used by tests/test_registry.py).

The toy law is eq. (31) of the paper written out again from the printed formula;
the toy plant is the forward-Euler model (26)-(27) written out again; the toy
observer counts its updates and reports the count as its estimate (channel 0),
leaving gamma alone.  They are defined in a module of the tests (not in the
package) and registered by :func:`register`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from auvtrack.control.computed_torque import compensator_into
from auvtrack.control.laws import register_law
from auvtrack.control.observers import register_observer
from auvtrack.model.dynamics import acceleration_into
from auvtrack.plants import register_plant

SCENARIO = """\
name = "registry"

[vehicle]
name = "paper-auv"

[mission]
waypoints = [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 4.0, 0.0], [20.0, 10.0, 4.0, 0.6], [40.0, 0.0, 6.0, 0.0]]
w_max = 0.4
tail = 5.0

[controller]
T = 0.1
pd_eigenvalues = 0.9
law = "{law}"

[controller.observer]
order = 4
eigenvalues = 0.6

[[disturbances]]
kind = "sinusoid"
amplitude = [5.0, 0.0, 0.0, 0.0, 0.0, 2.0]
frequency = 0.02

[plant]
kind = "{plant}"
"""


class ToyPD(NamedTuple):
    T: float
    kp: float
    kd: float


@njit(cache=True)
def toy_gamma(law, eta, v, eta1, ref_eta, ref_rate, out):
    # eq. (31) of the paper as printed, with the angle errors wrapped
    T = law.T
    for i in range(6):
        e = eta[i] - ref_eta[0, i]
        if i >= 3:
            e = math.atan2(math.sin(e), math.cos(e))
        de = eta1[i] - eta[i] - ref_eta[1, i] + ref_eta[0, i]
        out[i] = (ref_eta[2, i] - 2.0 * ref_eta[1, i] + ref_eta[0, i]) / T**2 - law.kp * e - law.kd / T * de


@njit(cache=True)
def toy_torque(law, model, c0, c1, eta, nu, eta1, gamma, tau, work):
    compensator_into(model, law.T, c0, c1, eta, nu, eta1, gamma, tau, work)


def build_toy(T, pd_eigenvalues=0.95, **options):
    # eq. (35)-(36) for a double eigenvalue
    lam = float(pd_eigenvalues)
    return ToyPD(float(T), (1.0 - lam) ** 2 / T**2, 2.0 * (1.0 - lam) / T)


class ToyEuler(NamedTuple):
    T: float


@njit(cache=True)
def toy_step(plant, model, c, eta, nu, tau_d, nu_c, eta_out, nu_out, work):
    # eq. (26)-(27): eta+ = eta + T J(eta) nu, nu+ = nu + T M^-1 (tau + d - C nu - D nu - g)
    T = plant.T
    acc = work[0]
    acceleration_into(model, eta, nu, nu_c, tau_d, acc, work[1])
    phi, theta, psi = eta[3], eta[4], eta[5]
    cf, sf, ct, st, cp, sp = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta), math.cos(psi), math.sin(psi)
    # R(Theta) and T(Theta) of Fossen's eq. (2.18), (2.28), written out entry by entry (no allocation:
    # a part runs inside the simulation loop, which allocates nothing)
    u, v, w, p, q, r = nu[0], nu[1], nu[2], nu[3], nu[4], nu[5]
    eta_out[0] = eta[0] + T * (cp * ct * u + (-sp * cf + cp * st * sf) * v + (sp * sf + cp * cf * st) * w)
    eta_out[1] = eta[1] + T * (sp * ct * u + (cp * cf + sf * st * sp) * v + (-cp * sf + st * sp * cf) * w)
    eta_out[2] = eta[2] + T * (-st * u + ct * sf * v + ct * cf * w)
    eta_out[3] = eta[3] + T * (p + sf * st / ct * q + cf * st / ct * r)
    eta_out[4] = eta[4] + T * (cf * q - sf * r)
    eta_out[5] = eta[5] + T * (sf / ct * q + cf / ct * r)
    for i in range(6):
        nu_out[i] = nu[i] + T * acc[i]


class ToyCount(NamedTuple):
    T: float


@njit(cache=True)
def count_start(obs, z, eta, nu, v):
    z[0][0] = 0.0


@njit(cache=True)
def count_correct(obs, z, t, model, c1, d, gamma, dhat):
    for i in range(6):
        dhat[i] = 0.0
    dhat[0] = z[0][0]                 # the updates so far; gamma is left as the law made it


@njit(cache=True)
def count_update(obs, z, eta, v, gamma):
    z[0][0] += 1.0


def register() -> None:
    """Register the toy law ``toy-pd``, the toy plant ``toy-euler`` and the toy observer ``toy-count``."""
    register_observer("toy-count", lambda settings, T, model: (ToyCount(float(T)), None),
                      {ToyCount: (count_start, count_correct, count_update)}, lambda record: (np.zeros(1),),
                      description="counts its updates, from a test")
    register_law("toy-pd", {ToyPD: (toy_gamma, toy_torque)}, build_toy, observer_model="position",
                 description="eq. (31) written out in a test")
    register_plant("toy-euler", ToyEuler, lambda T, substeps: ToyEuler(float(T)), toy_step, continuous=False,
                   description="eq. (26)-(27) written out in a test")


def compare() -> dict:
    """Run the scenario with the toy parts and with the shipped ``paper`` law on the ``euler`` plant."""
    from auvtrack.io.scenario import parse_scenario, run_scenario

    register()
    toy = run_scenario(parse_scenario(SCENARIO.format(law="toy-pd", plant="toy-euler")))
    shipped = run_scenario(parse_scenario(SCENARIO.format(law="paper", plant="euler")))
    counting = run_scenario(parse_scenario(SCENARIO.format(law="paper", plant="euler").replace(
        "order = 4", 'order = 4\nkind = "toy-count"')))
    alone = run_scenario(parse_scenario(SCENARIO.format(law="paper", plant="euler").replace(
        "order = 4", "order = 4\nenabled = false")))
    return {
        "counting_eta_equal": bool(np.array_equal(counting.eta, alone.eta)),
        "counting_dhat_is_count": bool(np.array_equal(counting.d_hat[:, 0], np.arange(counting.steps))),
        "counting_steps": counting.steps,
        "diverged": [toy.diverged, shipped.diverged],
        "steps": [toy.steps, shipped.steps],
        "eta_diff": float(np.max(np.abs(toy.eta - shipped.eta))), "eta_scale": float(np.abs(shipped.eta).max()),
        "tau_diff": float(np.max(np.abs(toy.tau - shipped.tau))), "tau_scale": float(np.abs(shipped.tau).max()),
        "d_hat_max": float(np.abs(shipped.d_hat).max()),
        "law": toy.settings["law"], "plant": toy.plant,
    }


if __name__ == "__main__":
    import json

    print(json.dumps(compare()))
