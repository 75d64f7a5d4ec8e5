"""Plants: the vehicle advanced one sampling interval at a time, chosen by name.

Like the methods of :func:`scipy.integrate.solve_ivp`, every plant has the same
small interface and is picked by its registered name:

``"euler"`` (:mod:`auvtrack.plants.euler`)
    The paper's discrete model, eq. (26)-(27).
``"rk4"`` (:mod:`auvtrack.plants.rk4`)
    The continuous model (1), RK4 in fixed sub-steps under zero-order hold.

A plant is one file: a record class (:class:`typing.NamedTuple`) holding its
settings, a compiled ``step(plant, model, c, eta, nu, tau_d, nu_c, eta_out, nu_out,
work)`` kernel (``c``: :func:`~auvtrack.model.kinematics.trig` of eta, which the
loop has at hand), and one call to :func:`register_plant`.  The simulation loop calls
:func:`plant_step`, which numba resolves from the record's class at compile time.
Each plant says whether it is continuous (a sampled physical vehicle) or the
paper's own discrete model: that decides the default control law
(:func:`auvtrack.control.settings.default_law`).

The kernels run inside the simulation loop, which is compiled without numba's
reference counting and allocates nothing: a kernel must not create arrays (it
gets scratch space as arguments), and must be written for numba's nopython mode.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numba.extending import overload

from auvtrack.errors import ConfigurationError
from auvtrack.model.dynamics import ModelArrays, model_arrays
from auvtrack.model.integrators import WORK_ROWS, plant_work
from auvtrack.model.kinematics import _as_eta, trig
from auvtrack.model.vehicle import VehicleParameters
from auvtrack.registry import Registry

__all__ = ["PlantKind", "PLANTS", "register_plant", "plant_step", "Plant", "EulerPlant", "RK4Plant", "make_plant",
           "WORK_ROWS", "plant_work"]


@dataclass(frozen=True)
class PlantKind:
    """A registered plant.

    Attributes
    ----------
    name : str
        The name a scenario's ``[plant] kind`` and ``--plant`` use.
    record : type
        The :class:`typing.NamedTuple` class the compiled step takes.
    build : callable
        ``build(T, substeps) -> record``: the record for sampling time T [s].
    step : numba dispatcher
        ``step(plant, model, c, eta, nu, tau_d, nu_c, eta_out, nu_out, work)``, c = trig(eta).
    continuous : bool
        True for a sampled continuous vehicle, False for the paper's discrete model.
    description : str
        One line for ``--help`` and the docs.
    """

    name: str
    record: type
    build: Callable
    step: Callable
    continuous: bool
    description: str


#: The registered plants, by name.
PLANTS: Registry[PlantKind] = Registry("plant", "plant")


def register_plant(name: str, record: type, build: Callable, step: Callable, *, continuous: bool,
                   description: str) -> PlantKind:
    """Register a plant (see the module notes); returns its :class:`PlantKind`."""
    return PLANTS.register(name, PlantKind(name, record, build, step, bool(continuous), description), record)


def plant_step(plant, model, c, eta, nu, tau_d, nu_c, eta_out, nu_out, work):
    """One sampling interval of the plant ``plant`` (a registered record), compiled code only."""
    raise NotImplementedError("plant_step is called from compiled code")


@overload(plant_step, jit_options={"cache": True, "error_model": "numpy"}, inline="always")
def _plant_step(plant, model, c, eta, nu, tau_d, nu_c, eta_out, nu_out, work):
    step = PLANTS.for_record(plant.instance_class).step

    def impl(plant, model, c, eta, nu, tau_d, nu_c, eta_out, nu_out, work):
        step(plant, model, c, eta, nu, tau_d, nu_c, eta_out, nu_out, work)
    return impl


class Plant:
    """A vehicle advanced one sampling interval at a time (the Python face of a registered plant).

    Parameters
    ----------
    vehicle : VehicleParameters
        The plant's vehicle.
    T : float
        Sampling time [s], > 0.
    substeps : int
        Integrator sub-steps per sampling interval (ignored by the Euler plant).

    Notes
    -----
    ``step(eta, nu, tau, d=None, nu_c=None)`` returns (eta(k+1), nu(k+1)) for the
    input tau(k) and the disturbance d(k) [N, N m], both held over the interval;
    ``nu_c`` is an ocean current in the body frame [m/s] (zero by default).
    """

    name = ""

    def __init__(self, vehicle: VehicleParameters, T: float, substeps: int = 10):
        if not (isinstance(T, (int, float)) and np.isfinite(T) and T > 0):
            raise ConfigurationError(f"sampling time T = {T!r} s; allowed: a finite number > 0", field="T")
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
            raise ConfigurationError(f"substeps = {substeps!r}; allowed: an integer >= 1", field="substeps")
        self.kind = PLANTS.get(self.name)
        self.vehicle = vehicle
        self.model: ModelArrays = model_arrays(vehicle)
        self.T = float(T)
        self.substeps = int(substeps)
        self.record = self.kind.build(self.T, self.substeps)
        self._work = plant_work()

    def step(self, eta, nu, tau, d=None, nu_c=None) -> tuple[np.ndarray, np.ndarray]:
        """(eta(k+1), nu(k+1)) from eta(k) [m, rad], nu(k) [m/s, rad/s], tau(k) and d(k) [N, N m].

        Raises
        ------
        ConfigurationError
            For inputs that are not 6 finite numbers.
        """
        eta = _as_eta(eta)
        nu = np.asarray(nu, dtype=float)
        tau_d = np.asarray(tau, dtype=float) + (0.0 if d is None else np.asarray(d, dtype=float))
        for name, arr in (("nu", nu), ("tau + d", tau_d)):
            if arr.shape != (6,) or not np.all(np.isfinite(arr)):
                raise ConfigurationError(f"{name} must be 6 finite numbers, got {arr.tolist()}",
                                         field=name.split(" ")[0])
        nu_c = np.zeros(6) if nu_c is None else np.asarray(nu_c, dtype=float)
        eta_out, nu_out = np.empty(6), np.empty(6)
        c = np.array(trig(eta))
        self.kind.step(self.record, self.model, c, eta, nu, tau_d, nu_c, eta_out, nu_out, self._work)
        return eta_out, nu_out


class EulerPlant(Plant):
    """The paper's discrete forward-Euler model, eq. (26)-(27)."""

    name = "euler"


class RK4Plant(Plant):
    """The continuous model (1), RK4 in fixed sub-steps under zero-order hold."""

    name = "rk4"


def make_plant(name: str, vehicle: VehicleParameters, T: float, substeps: int = 10) -> Plant:
    """Make a plant by its registered name (``"euler"``, ``"rk4"``, or one registered by the user)."""
    kind = PLANTS.get(name)
    cls = {"euler": EulerPlant, "rk4": RK4Plant}.get(kind.name)
    if cls is None:
        cls = type(f"{kind.record.__name__}Plant", (Plant,), {"name": kind.name})
    return cls(vehicle, T, substeps)


# the shipped plants register themselves on import
from auvtrack.plants import euler as _euler  # noqa: E402,F401
from auvtrack.plants import rk4 as _rk4  # noqa: E402,F401
