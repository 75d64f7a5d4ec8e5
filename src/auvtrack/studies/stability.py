"""Linearized closed-loop stability per channel: ``auvtrack stability``.

Per degree of freedom the loop linearized at rest is a second-order plant, the
controller and the observer.  This module builds that loop as one matrix and
reports its spectral radius rho: rho < 1 is asymptotically stable, and 1 - rho
is the margin.

Plants (per channel i, with a_i = D_ii / M_ii from the linear damping and
b_i = G_ii / M_ii from the restoring stiffness at rest):

``"euler"``
    The paper's discrete model (26)-(27) under the compensator (30): exactly the
    double integrator eta(k+2) = 2 eta(k+1) - eta(k) + T^2 gamma(k).
``"zoh"``
    The continuous channel x'' = -a x' - b x + u with u held over the interval
    (zero-order hold).  The compensator (30) sets u = gamma + a v(k) + b x(k)
    (it cancels damping and restoring at the sampling instant); with the
    one-interval prediction of :mod:`auvtrack.control.laws.sampled`, u is chosen so that
    v(k+1) = v(k) + T gamma exactly.

Controllers: ``"paper"`` (PD law (31), GESO (40)-(41) on eta) and ``"sampled"``
(PD on the ZOH double integrator, GESO on the measured velocity).
"""

from __future__ import annotations

import argparse
import functools
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.linalg import expm

from auvtrack.control.computed_torque import pd_gains
from auvtrack.control.laws.sampled import sampled_gains
from auvtrack.control.observers.geso import design_geso
from auvtrack.errors import ConfigurationError

__all__ = ["ChannelPlant", "channel_plants", "closed_loop_matrix", "spectral_radius", "sweep", "add_parser", "run"]

DOF_NAMES = ("surge/x", "sway/y", "heave/z", "roll/phi", "pitch/theta", "yaw/psi")


@dataclass(frozen=True)
class ChannelPlant:
    """One linearized channel: x'' = -a x' - b x + u [a in 1/s, b in 1/s^2]."""

    name: str
    a: float = 0.0
    b: float = 0.0


def channel_plants(vehicle) -> list[ChannelPlant]:
    """The six channels of a vehicle linearized at rest (linear damping, restoring stiffness)."""
    from auvtrack.model.dynamics import VehicleModel

    model = VehicleModel(vehicle)
    M = np.diag(model.M)
    d = model.arrays.d_linear
    stiffness = np.zeros(6)
    h = 1e-6
    for i in range(6):
        e = np.zeros(6)
        e[i] = h
        stiffness[i] = (model.restoring(e)[i] - model.restoring(-e)[i]) / (2 * h)
    return [ChannelPlant(DOF_NAMES[i], float(d[i] / M[i]), float(stiffness[i] / M[i])) for i in range(6)]


@functools.lru_cache(maxsize=4096)
def _zoh(channel: ChannelPlant, T: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretization (Phi, Gamma) of x'' = -a x' - b x + u (read-only: cached, a sweep reuses each)."""
    A = np.array([[0.0, 1.0], [-channel.b, -channel.a]])
    aug = np.zeros((3, 3))
    aug[:2, :2] = A
    aug[1, 2] = 1.0
    E = expm(aug * T)
    Phi, Gam = E[:2, :2].copy(), E[:2, 2].copy()
    Phi.flags.writeable = Gam.flags.writeable = False
    return Phi, Gam


def plant_matrices(plant: str, channel: ChannelPlant, T: float, prediction: bool,
                   controller: ChannelPlant | None = None, mass_factor: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """(P, G): state (x, v) -> (x, v)(k+1) = P (x, v) + G gamma, under the compensator.

    ``controller``: the channel as the controller's model has it (default: ``channel``,
    an exact model).  With a model, the compensator's force is that model's, and the
    plant ``channel`` realises it divided by its own inertia: its acceleration is
    ``mass_factor`` (the model's inertia over the plant's) times the model's.
    """
    if plant == "euler":
        if controller is None:
            return np.array([[1.0, T], [0.0, 1.0]]), np.array([0.0, T])
        # forward Euler of the plant under u = mf (gamma + a_c v + b_c x): what the model's terms leave uncancelled
        mf = mass_factor
        return (np.array([[1.0, T], [T * (mf * controller.b - channel.b), 1.0 + T * (mf * controller.a - channel.a)]]),
                np.array([0.0, T * mf]))
    Phi, Gam = _zoh(channel, T)
    own = controller or channel
    if prediction:
        # u chosen, on the model, so that v(k+1) = v(k) + T gamma: u = (v + T gamma - Phi_c[1] (x, v)) / Gam_c[1]
        Phi_c, Gam_c = _zoh(own, T) if controller is not None else (Phi, Gam)
        Fu_x = (np.array([0.0, 1.0]) - Phi_c[1]) / Gam_c[1]
        Fu_g = T / Gam_c[1]
    else:
        Fu_x = np.array([own.b, own.a])  # u = gamma + b x + a v
        Fu_g = 1.0
    if controller is not None:
        Fu_x, Fu_g = mass_factor * Fu_x, mass_factor * Fu_g
    return Phi + np.outer(Gam, Fu_x), Gam * Fu_g


def closed_loop_matrix(T: float, pd_eigenvalues, order: int | None, observer_eigenvalues, *,
                       plant: str = "euler", law: str = "paper", channel: ChannelPlant = ChannelPlant("double integrator"),
                       prediction: bool = False, last_row: str = "integrator", mass_factor: float = 1.0,
                       controller_channel: ChannelPlant | None = None) -> np.ndarray:
    """The linear closed loop of one channel: state (x, v, observer states).

    Parameters
    ----------
    T : float
        Sampling time [s].
    pd_eigenvalues
        Error-dynamics eigenvalues (see :func:`~auvtrack.control.computed_torque.pd_gains`).
    order : int or None
        GESO order m; None for PD alone.
    observer_eigenvalues
        Eigenvalues of the observer (see :func:`~auvtrack.control.observers.geso.design_geso`).
    plant : {"euler", "zoh"}
    law : {"paper", "sampled"}
    channel : ChannelPlant
        Damping and stiffness of the channel (used by the ZOH plant).
    prediction : bool
        The one-interval prediction of the sampled law (ZOH plant only).
    mass_factor : float
        The controller's inertia over the plant's (model uncertainty): the realised
        acceleration is mass_factor * gamma, a gain error the observer must absorb.
    controller_channel : ChannelPlant, optional
        The channel's damping and stiffness as the controller's model has them (ZOH
        plant).  Then ``mass_factor`` scales the whole compensating force, the model's
        damping and stiffness terms as well as gamma (:func:`plant_matrices`).
    """
    if plant not in ("euler", "zoh"):
        raise ConfigurationError(f"plant {plant!r}; allowed: 'euler', 'zoh'", field="plant")
    if law not in ("paper", "sampled"):
        raise ConfigurationError(f"law {law!r}; allowed: 'paper', 'sampled'", field="law")
    P, G = plant_matrices(plant, channel, T, prediction, controller_channel, mass_factor)
    if controller_channel is None:
        G = mass_factor * G
    if law == "paper":
        K_P, K_D = pd_gains(pd_eigenvalues, T)
        # gamma_bar = -K_P x - K_D / T (eta(k+1)_predicted - eta) = -K_P x - K_D v
        Fx = -np.array([K_P[0], K_D[0]])
        model, measured = "position", np.array([1.0, 0.0])
    else:
        K_P, K_v = sampled_gains(pd_eigenvalues, T)
        Fx = -np.array([K_P[0], K_v[0]])
        model, measured = "velocity", np.array([0.0, 1.0])
    if order is None:
        return P + np.outer(G, Fx)
    d = _design(order, _hashable(observer_eigenvalues), float(T), last_row, model)
    n = d.A_s.shape[0]
    Fz = np.zeros(n)
    Fz[d.q_index] = -1.0 / d.q_scale               # gamma = gamma_bar - q1_hat
    top = np.hstack([P + np.outer(G, Fx), np.outer(G, Fz)])
    C0 = np.zeros(n)
    C0[0] = 1.0
    bottom = np.hstack([np.outer(d.B_s, Fx) + np.outer(d.L_s, measured),
                        d.A_s + np.outer(d.B_s, Fz) - np.outer(d.L_s, C0)])
    return np.vstack([top, bottom])


def _hashable(eigenvalues):
    return None if eigenvalues is None else tuple(np.atleast_1d(np.asarray(eigenvalues)).tolist())


@functools.lru_cache(maxsize=256)
def _design(order, eigenvalues, T, last_row, model):
    """Observer designs are pure functions of their settings: placed once per process (a sweep asks for each many times)."""
    if eigenvalues is not None:
        eigenvalues = eigenvalues[0] if len(eigenvalues) == 1 else list(eigenvalues)
    return design_geso(order, eigenvalues, T, last_row, model)


def spectral_radius(matrix: np.ndarray) -> float:
    """max |eig|."""
    return float(np.abs(np.linalg.eigvals(matrix)).max())


def sweep(T, pd_eigenvalues, order, observer_values, channels, **kw) -> np.ndarray:
    """Spectral radius for each observer eigenvalue (rows) and channel (columns)."""
    out = np.empty((len(observer_values), len(channels)))
    for i, lam in enumerate(observer_values):
        for j, ch in enumerate(channels):
            out[i, j] = spectral_radius(closed_loop_matrix(T, pd_eigenvalues, order, lam, channel=ch, **kw))
    return out


def _values(text: str) -> np.ndarray:
    try:
        if ":" in text:
            start, stop, step = (float(x) for x in text.split(":"))
            if not (step > 0 and stop >= start):
                raise ValueError
            return np.round(np.arange(start, stop + step / 2, step), 12)
        return np.array([float(x) for x in text.split(",")])
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected a list 0.05,0.5,0.8 or a range START:STOP:STEP with STOP >= START and STEP > 0") from None


def add_parser(sub) -> None:
    """Register ``auvtrack stability``."""
    p = sub.add_parser("stability", help="spectral radius of the linearized closed loop per channel",
                       description="Linearized closed loop per channel (PD + GESO) for the paper's discrete model or "
                                   "the continuous channel under zero-order hold; a table and a plot over the observer eigenvalue.")
    p.add_argument("--T", type=float, default=0.1, help="sampling time [s] (default 0.1)")
    p.add_argument("--pd", type=float, default=0.95, help="PD eigenvalue, double (default 0.95)")
    p.add_argument("--order", type=int, default=4, help="GESO order m (default 4)")
    p.add_argument("--observer", type=_values, default=_values("0.05:0.95:0.05"),
                   help="observer eigenvalues to sweep: list a,b,c or range START:STOP:STEP (default 0.05:0.95:0.05)")
    p.add_argument("--plant", choices=["euler", "zoh"], default="zoh", help="euler: eq. (26)-(27); zoh: continuous channel under ZOH")
    p.add_argument("--law", choices=["paper", "sampled"], default="paper", help="the paper's design or the sampling-consistent one")
    p.add_argument("--prediction", action="store_true", help="one-interval prediction of the torque (sampled law)")
    p.add_argument("--mass-factor", type=float, default=1.0,
                   help="controller inertia / plant inertia (model uncertainty), default 1")
    p.add_argument("--vehicle", default="paper-auv", help="vehicle whose damping and restoring set the channels (default paper-auv)")
    p.add_argument("--plot", type=Path, default=None, help="write the plot here (PNG)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``auvtrack stability``: print the spectral-radius table (and write the plot with --plot)."""
    from auvtrack.model.vehicle import load_vehicle

    if not (np.isfinite(args.T) and args.T > 0):
        raise ConfigurationError(f"--T {args.T}; allowed: a number > 0", field="--T")
    if args.order < 1:
        raise ConfigurationError(f"--order {args.order}; allowed: an integer >= 1", field="--order")
    channels = channel_plants(load_vehicle(args.vehicle)) if args.plant == "zoh" else [ChannelPlant("double integrator")]
    if not (np.isfinite(args.mass_factor) and args.mass_factor > 0):
        raise ConfigurationError(f"--mass-factor {args.mass_factor}; allowed: a number > 0", field="--mass-factor")
    kw = dict(plant=args.plant, law=args.law, prediction=args.prediction, mass_factor=args.mass_factor)
    rho = sweep(args.T, args.pd, args.order, args.observer, channels, **kw)
    pd_only = [spectral_radius(closed_loop_matrix(args.T, args.pd, None, None, channel=c, **kw)) for c in channels]
    print(f"closed-loop spectral radius: plant {args.plant}, law {args.law}, T = {args.T} s, PD eigenvalue {args.pd}, "
          f"GESO m = {args.order}{', prediction' if args.prediction else ''}, mass factor {args.mass_factor:g}")
    print("(the state measured as it is: a navigation filter in the loop is not in this linearisation; its effect is "
          "found by simulation, docs/navigation.md)")
    head = "observer λ " + "".join(f"{c.name:>14}" for c in channels) + "   stable"
    print(head)
    print("PD only    " + "".join(f"{r:>14.4f}" for r in pd_only) + f"   {'yes' if max(pd_only) < 1 else 'NO'}")
    for lam, row in zip(args.observer, rho):
        print(f"{lam:<11.3g}" + "".join(f"{r:>14.4f}" for r in row) + f"   {'yes' if row.max() < 1 else 'NO'}")
    if args.plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from auvtrack.plots.figures import save

        fig, ax = plt.subplots(figsize=(8, 5), constrained_layout=True)
        for j, c in enumerate(channels):
            ax.semilogy(args.observer, rho[:, j], marker="o", ms=3, label=c.name)
        ax.axhline(1.0, color="black", ls="--", lw=1, label="stability limit ρ = 1")
        ax.set_xlabel("observer eigenvalue λ (all observer eigenvalues equal)")
        ax.set_ylabel("spectral radius ρ of the closed loop")
        ax.set_title(f"{args.law} law on the {args.plant} plant, T = {args.T} s, PD λ = {args.pd}, m = {args.order}")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        save(fig, args.plot)
        print(f"wrote {args.plot}")
    return 0
