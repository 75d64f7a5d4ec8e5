"""What the path-following laws share: the fins they steer with, observer gains, the vehicle's reach."""

from __future__ import annotations

import math

import numpy as np

from auvtrack.errors import ConfigurationError, ControllerDesignError

__all__ = ["steering_fins", "eso_gains", "cruise_rpm", "full_rudder_turn_rate", "check_gain"]


def steering_fins(vehicle, law: str) -> tuple[int, int]:
    """(rudder index, stern-plane index) among the vehicle's fins: the first of each kind.

    Raises
    ------
    ConfigurationError
        Naming the missing part, for a vehicle without a propeller, a rudder or stern planes.
    """
    if not vehicle.torpedo:
        what = "thrusters" if vehicle.thrusters else "no actuators (it takes the generalized force directly)"
        raise ConfigurationError(f"vehicle {vehicle.name!r}: the path-following law {law!r} needs [[fins]] and a "
                                 f"[propeller]; the vehicle has {what}", field="vehicle.propeller")
    kinds = [f.force for f in vehicle.fins]
    for force, name in ((1, "a rudder (force = 'sway')"), (2, "stern planes (force = 'heave')")):
        if force not in kinds:
            raise ConfigurationError(f"vehicle {vehicle.name!r}: the path-following law {law!r} needs {name} among its "
                                     "[[fins]]", field="vehicle.fins")
    rudder, stern = kinds.index(1), kinds.index(2)
    for i in (rudder, stern):
        if vehicle.fins[i].x >= 0:
            raise ConfigurationError(f"vehicle {vehicle.name!r}: fin {vehicle.fins[i].name!r} at x = {vehicle.fins[i].x:g} m; "
                                     "allowed: behind the body origin (x < 0), where a fin steers a torpedo",
                                     field=f"fins[{i}].x")
    return rudder, stern


def eso_gains(order: int, T: float, eigenvalue: float) -> np.ndarray:
    """Gains L of the discrete extended-state observer x(k+1) = A x + B a + L (y - x_1) with all poles at ``eigenvalue``.

    A is the chain of ``order`` integrators (Euler, step T) followed by the constant
    disturbance: order 1 (a velocity and its disturbance) or 2 (an angle, its rate and
    the disturbance).  Ackermann's formula for the observer: L = phi(A) O^-1 e_n with
    phi(z) = (z - eigenvalue)^n, O the observability matrix of (A, [1, 0, ...]).
    """
    if not 0.0 <= eigenvalue < 1.0:
        raise ControllerDesignError(f"observer eigenvalue {eigenvalue!r}; allowed: 0 <= eigenvalue < 1",
                                    field="controller.path_following.observer_eigenvalue")
    n = order + 1
    A = np.eye(n) + np.diag(np.full(n - 1, T), 1)
    C = np.zeros(n)
    C[0] = 1.0
    O = np.array([C @ np.linalg.matrix_power(A, i) for i in range(n)])
    phi = np.linalg.matrix_power(A - eigenvalue * np.eye(n), n)
    e = np.zeros(n)
    e[-1] = 1.0
    return phi @ np.linalg.solve(O, e)


def check_gain(name: str, value, low: float = 0.0, strict: bool = True) -> float:
    """A finite number > low (>= low if not strict), or a one-line error naming the key."""
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and (
        value > low if strict else value >= low)
    if not ok:
        raise ConfigurationError(f"{name} = {value!r}; allowed: a finite number {'>' if strict else '>='} {low:g}",
                                 field=name)
    return float(value)


def _steady(vehicle, cmd, seconds: float, U0: float):
    from auvtrack.plants.torpedo import simulate_commands

    T = 0.05
    n = int(seconds / T)
    return simulate_commands(vehicle, np.tile(cmd, (n, 1)), T, plant="rk4", substeps=2,
                             nu0=[U0, 0, 0, 0, 0, 0], u0=cmd)


def cruise_rpm(vehicle, speed: float) -> float:
    """The propeller speed [rpm] at which the vehicle holds ``speed`` [m/s] straight and level (steady surge balance)."""
    from scipy.optimize import brentq

    from auvtrack.model.dynamics import VehicleModel

    model = VehicleModel(vehicle)
    k = len(vehicle.fins)

    def surge(rpm):
        nu = np.array([speed, 0, 0, 0, 0, 0.0])
        u = np.zeros(k + 1)
        u[k] = rpm
        return model.acceleration(np.zeros(6), nu, model.actuator_forces(nu, u))[0]
    top = vehicle.propeller.max_rpm
    if surge(top) <= 0:
        raise ConfigurationError(f"speed {speed:g} m/s: beyond the vehicle's full speed at {top:g} rpm",
                                 field="mission.waypoints")
    return float(brentq(surge, 0.0, top, xtol=1e-6))


def full_rudder_turn_rate(vehicle, speed: float) -> float:
    """The steady turn rate [rad/s] at full rudder and cruise rpm for ``speed``: a 60 s turning circle of the model."""
    rudder, _ = steering_fins(vehicle, "turn check")
    cmd = np.zeros(len(vehicle.fins) + 1)
    cmd[rudder] = vehicle.fins[rudder].max_angle
    cmd[-1] = cruise_rpm(vehicle, speed)
    run = _steady(vehicle, cmd, 60.0, speed)
    return float(abs(run.nu[-200:, 5].mean()))
