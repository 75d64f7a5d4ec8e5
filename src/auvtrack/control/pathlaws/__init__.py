"""Path-following laws for underactuated vehicles: guidance and control of a torpedo's fins and propeller.

The computed-torque laws (:mod:`auvtrack.control.laws`) need all six generalized
forces.  A torpedo (:mod:`auvtrack.model.torpedo`) has three inputs: the
propeller, the rudder and the stern planes; it follows the planner's *path*
(:mod:`auvtrack.planning.guidance`) instead of the time-parameterised reference.
Its laws are registered here by name, like the computed-torque laws:

``"los-geso"`` (:mod:`auvtrack.control.pathlaws.los_geso`)
    ALOS guidance (Fossen & Aguiar 2024), then surge, pitch and yaw each linearised
    by the model and freed of its lumped disturbance by a channel GESO: the paper's
    idea carried over to three actuated channels.
``"autopilot"`` (:mod:`auvtrack.control.pathlaws.autopilot`)
    The classical autopilots of Fossen's REMUS 100 simulator: PID depth by successive
    loop closure, integral sliding-mode heading, ILOS guidance, constant rpm.

A law is one file: a record class (:class:`typing.NamedTuple`) with its gains, its
guidance path and a mutable state array, a ``build(vehicle, path, T, **options)`` and
a compiled ``command(law, eta, nu, cmd, log)`` kernel writing the actuator commands
(fins [rad], then rpm) and :data:`LOG_SIZE` logged numbers; one call to
:func:`register_path_law`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from numba.extending import overload

from auvtrack.registry import Registry

__all__ = ["PathLaw", "PATH_LAWS", "register_path_law", "path_law_command", "law_settings", "check_settings",
           "LOG_SIZE", "LOG_NAMES"]

#: what each law logs per step (NaN where a law has no such number)
LOG_NAMES = ("along_track_m", "cross_track_m", "vertical_track_m", "psi_d_rad", "theta_d_rad", "speed_d_m_s",
             "d_hat_surge", "d_hat_pitch", "d_hat_yaw", "path_index", "crab_hat_rad", "attack_hat_rad")
LOG_SIZE = len(LOG_NAMES)


@dataclass(frozen=True)
class PathLaw:
    """A registered path-following law: name, record class, build, compiled command, description."""

    name: str
    record: type
    build: Callable
    command: Callable
    description: str


#: The registered path-following laws, by name.
PATH_LAWS: Registry[PathLaw] = Registry("path-following law", "law")


def register_path_law(name: str, record: type, build: Callable, command: Callable, *, description: str) -> PathLaw:
    """Register a path-following law (see the module notes); returns its :class:`PathLaw`."""
    return PATH_LAWS.register(name, PathLaw(name, record, build, command, description), record)


def law_settings(name: str) -> list[str]:
    """The settings the path-following law ``name`` takes (the keyword arguments of its build)."""
    import inspect

    params = inspect.signature(PATH_LAWS.get(name).build).parameters
    return [k for k, p in params.items() if p.kind is inspect.Parameter.KEYWORD_ONLY and k != "initial_actuators"]


def check_settings(name: str, options) -> None:
    """Raise for a setting the law ``name`` does not take, naming it and listing what it takes.

    Raises
    ------
    ConfigurationError
        ``field`` ``controller.path_following.<key>``.
    """
    from auvtrack.errors import ConfigurationError

    allowed = law_settings(name)
    for key in options:
        if key not in allowed and key != "initial_actuators":
            raise ConfigurationError(f"controller.path_following.{key}: not a setting of the path-following law "
                                     f"{name!r}; allowed: {', '.join(allowed)}", field=f"controller.path_following.{key}")


def path_law_command(law, eta, nu, cmd, log):
    """The actuator commands of the law ``law`` (a registered record); compiled code only."""
    raise NotImplementedError("path_law_command is called from compiled code")


@overload(path_law_command, jit_options={"cache": True, "error_model": "numpy"}, inline="always")
def _path_law_command(law, eta, nu, cmd, log):
    kernel = PATH_LAWS.for_record(law.instance_class).command

    def impl(law, eta, nu, cmd, log):
        kernel(law, eta, nu, cmd, log)
    return impl


# the shipped laws register themselves on import
from auvtrack.control.pathlaws import autopilot as _autopilot  # noqa: E402,F401
from auvtrack.control.pathlaws import los_geso as _los_geso  # noqa: E402,F401
