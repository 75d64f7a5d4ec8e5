"""Figures of a study: the paper's Fig. 3-14 and the same plots for any run.

Every figure plots reference and actual values with units on the axes and a
legend; each value panel has an error panel beside it, because on the paper's
own plant the tracking error is far below what a value plot can show.
Matplotlib runs with the non-interactive Agg backend; files are written atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from auvtrack.io.files import atomic_write  # noqa: E402
from auvtrack.sim.engine import SimulationResult  # noqa: E402

__all__ = ["QUANTITIES", "plot_quantity", "plot_control_input", "plot_path", "save"]

#: quantity -> (array picker for actual, for reference, labels, unit per component)
QUANTITIES = {
    "position": (lambda r: r.eta[:, :3], lambda r: r.eta_d[:, :3], ("x", "y", "z"), ("m",) * 3),
    "orientation": (lambda r: r.eta[:, 3:], lambda r: r.eta_d[:, 3:], ("φ", "θ", "ψ"), ("rad",) * 3),
    "translational_velocity": (lambda r: r.nu[:, :3], lambda r: r.nu_d[:, :3], ("u", "v", "w"), ("m/s",) * 3),
    "angular_velocity": (lambda r: r.nu[:, 3:], lambda r: r.nu_d[:, 3:], ("p", "q", "r"), ("rad/s",) * 3),
}
TAU_LABELS = ("X [N]", "Y [N]", "Z [N]", "K [N m]", "M [N m]", "N [N m]")
COLORS = ("tab:blue", "tab:red", "tab:green", "tab:purple")


def save(fig, target: str | Path, dpi: int = 110) -> Path:
    """Save a figure as PNG atomically and close it."""
    path = atomic_write(target, lambda p: fig.savefig(p, dpi=dpi, format="png"))
    plt.close(fig)
    return path


def plot_quantity(quantity: str, runs: Sequence[tuple[str, SimulationResult]], title: str):
    """Reference vs actual for one quantity (3 components), and the error of each run."""
    actual, ref, labels, units = QUANTITIES[quantity]
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True, constrained_layout=True)
    base = runs[0][1]
    reference = ref(base)
    for i in range(3):
        ax, ax_e = axes[i]
        ax.plot(base.t, reference[:, i], color="black", lw=2.2, alpha=0.45, label="reference")
        for (name, res), color in zip(runs, COLORS):
            values = actual(res)[:, i]
            ax.plot(res.t, values, color=color, lw=1.0, ls="--", label=name)
            err = values - ref(res)[:, i]
            if quantity == "orientation":
                err = (err + np.pi) % (2 * np.pi) - np.pi
            ax_e.plot(res.t, err, color=color, lw=1.0, label=name)
        ax.set_ylabel(f"{labels[i]} [{units[i]}]")
        ax_e.set_ylabel(f"{labels[i]} − {labels[i]}_d [{units[i]}]")
        ax.grid(alpha=0.3)
        ax_e.grid(alpha=0.3)
        ax_e.ticklabel_format(axis="y", style="sci", scilimits=(-3, 3))
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[0, 1].legend(loc="best", fontsize=8)
    axes[0, 0].set_title("reference and actual")
    axes[0, 1].set_title("tracking error")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def plot_control_input(res: SimulationResult, title: str, d: bool = True):
    """The six components of tau, with the disturbance d (and its estimate, if any)."""
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True, constrained_layout=True)
    t = res.t[:-1]
    for i, ax in enumerate(axes.T.ravel()):
        ax.plot(t, res.tau[:, i], color="tab:blue", lw=1.0, label="τ")
        if d and np.any(res.d[:, i] != 0):
            ax.plot(t, res.d[:, i], color="tab:orange", lw=1.0, label="d")
        if res.observer is not None and np.any(res.d[:, i] != 0):
            ax.plot(t, res.d_hat[:, i], color="tab:green", lw=1.0, ls="--", label="d estimate (GESO)")
        ax.set_ylabel(TAU_LABELS[i])
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def plot_path(res: SimulationResult, waypoints: np.ndarray, title: str):
    """3D path (NED, z down) with way-points, reference and actual."""
    fig = plt.figure(figsize=(9, 7), constrained_layout=True)
    ax = fig.add_subplot(projection="3d")
    ax.plot(res.eta_d[:, 0], res.eta_d[:, 1], res.eta_d[:, 2], color="black", lw=2.2, alpha=0.45, label="reference path")
    ax.plot(res.eta[:, 0], res.eta[:, 1], res.eta[:, 2], color="tab:blue", lw=1.0, ls="--", label="vehicle")
    ax.scatter(waypoints[:, 0], waypoints[:, 1], waypoints[:, 2], color="tab:red", s=30, label="way-points", depthshade=False)
    for k, p in enumerate(waypoints, start=1):
        ax.text(p[0], p[1], p[2], f" {k}", fontsize=8)
    ax.set_xlabel("x (north) [m]")
    ax.set_ylabel("y (east) [m]")
    ax.set_zlabel("z (down) [m]")
    ax.invert_zaxis()
    ax.legend(loc="upper left")
    ax.set_title(title)
    return fig
