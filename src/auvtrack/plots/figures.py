"""Figures of a study: the paper's Fig. 3-14 and the same plots for any run.

Every figure plots reference and actual values with units on the axes; each value
panel has an error panel beside it, because on the paper's own plant the tracking
error is far below what a value plot can show.  Error panels draw the magnitude of
the error on a log scale: the errors of one figure span many decades (PD alone:
tenths of a metre; the GESO: 1e-5 m; the nominal run: a 1e-6 m start-up transient,
then round-off).  Errors below :data:`ERROR_FLOOR` (in the panel's unit) are drawn
at the floor, the axis never reaches below it, and where the axis reaches it its
label says so: round-off is never drawn as if it were signal.  A legend is drawn only where a panel
has more than one line.  Matplotlib runs with the non-interactive Agg backend; files
are written atomically.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from auvtrack.optional import require

matplotlib = require("matplotlib", "plot", "figures")
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from auvtrack.io.files import atomic_write  # noqa: E402
from auvtrack.sim.engine import SimulationResult  # noqa: E402

__all__ = ["QUANTITIES", "ERROR_FLOOR", "mission_groups", "plot_quantity", "plot_control_input", "plot_path", "save"]

#: quantity -> (array picker for actual, for reference, labels, unit per component)
QUANTITIES = {
    "position": (lambda r: r.eta[:, :3], lambda r: r.eta_d[:, :3], ("x", "y", "z"), ("m",) * 3),
    "orientation": (lambda r: r.eta[:, 3:], lambda r: r.eta_d[:, 3:], ("φ", "θ", "ψ"), ("rad",) * 3),
    "translational_velocity": (lambda r: r.nu[:, :3], lambda r: r.nu_d[:, :3], ("u", "v", "w"), ("m/s",) * 3),
    "angular_velocity": (lambda r: r.nu[:, 3:], lambda r: r.nu_d[:, 3:], ("p", "q", "r"), ("rad/s",) * 3),
}
TAU_LABELS = ("X [N]", "Y [N]", "Z [N]", "K [N m]", "M [N m]", "N [N m]")
COLORS = ("tab:blue", "tab:red", "tab:green", "tab:purple")
#: Errors below this, in the unit of the panel (m, rad, m/s, rad/s), are drawn at it: round-off.
#: On the paper's own plant the nominal error is a start-up transient that has decayed to about
#: 1e-12 m after 50 s (NOTES.md); what is left, 1e-18 to 1e-14 m or rad, is round-off.
ERROR_FLOOR = 1e-12


def save(fig, target: str | Path, dpi: int = 110) -> Path:
    """Save a figure as PNG atomically and close it."""
    path = atomic_write(target, lambda p: fig.savefig(p, dpi=dpi, format="png"))
    plt.close(fig)
    return path


def _legend_if_several_lines(ax, **kwargs) -> None:
    """A legend only where it tells lines apart: a panel with one line gets none."""
    if len(ax.get_lines()) > 1:
        ax.legend(**kwargs)


def _value_limits(ax, arrays: Sequence[np.ndarray]) -> None:
    """Keep a value panel whose values are constant up to round-off from magnifying the round-off.

    Where every value of the panel lies within ``ERROR_FLOOR`` (relative to its magnitude, at
    least 1) of the others, the axis shows the constant as matplotlib shows an exactly constant
    line: centre +- 5 % of max(|centre|, 1).
    """
    values = np.concatenate([np.asarray(v, dtype=float).ravel() for v in arrays])
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    lo, hi = float(values.min()), float(values.max())
    centre = 0.5 * (lo + hi)
    scale = max(abs(centre), 1.0)
    if hi - lo < ERROR_FLOOR * scale:
        ax.set_ylim(centre - 0.05 * scale, centre + 0.05 * scale)


def _error_panel(ax, lines: Sequence[tuple[str, np.ndarray, np.ndarray, str]], label: str, unit: str) -> None:
    """|error| of each run on a log scale, floored at :data:`ERROR_FLOOR`.

    The axis reaches down to the decade below the 1st percentile of the errors, and never below
    the floor: where a run spends time at round-off, the floor is the bottom of the axis and the
    label says so; where the errors stay large (noise, model error), a few samples near zero (the
    start at rest) do not stretch the axis over empty decades.
    """
    floor = ERROR_FLOOR
    drawn = []
    for name, t, err, color in lines:
        magnitude = np.maximum(np.abs(np.asarray(err, dtype=float)), floor)
        drawn.append(magnitude[np.isfinite(magnitude)])
        ax.plot(t, magnitude, color=color, lw=1.0, label=name)
    values = np.concatenate(drawn) if drawn else np.empty(0)
    largest = float(values.max()) if values.size else floor
    low = float(np.percentile(values, 1.0)) if values.size else floor
    bottom = max(floor, 10.0 ** np.floor(np.log10(low)))
    ax.set_yscale("log")
    ax.set_ylim(bottom, 2.0 * max(largest, 100.0 * bottom))
    note = f"\n(below {floor:g}: drawn at {floor:g})" if bottom <= floor else ""
    ax.set_ylabel(f"|{label} − {label}_d| [{unit}]{note}", fontsize=9)
    if largest <= floor:
        ax.text(0.5, 0.5, f"|{label} − {label}_d| ≤ {floor:g} {unit} throughout", transform=ax.transAxes,
                ha="center", va="center", fontsize=9)


def mission_groups(runs: Sequence[tuple[str, SimulationResult]]) -> list[list[int]]:
    """The runs grouped by mission (:func:`auvtrack.io.results.same_mission`): lists of indices into ``runs``,
    in the order of each group's first run."""
    from auvtrack.io.results import same_mission

    groups: list[list[int]] = []
    for k, (_, res) in enumerate(runs):
        for group in groups:
            if same_mission(res, runs[group[0]][1]):
                group.append(k)
                break
        else:
            groups.append([k])
    return groups


def plot_quantity(quantity: str, runs: Sequence[tuple[str, SimulationResult]], title: str):
    """Reference vs actual for one quantity (3 components), and the magnitude of the error of each run.

    Each run is drawn against its own reference: runs of one mission share one reference line
    (``reference``, black: that of the run of the group with the most samples); where the runs
    follow different missions, each mission's reference is drawn in the colour of its first run
    and named after the runs that follow it (``reference (A)``, ``reference (B, C)``).  The
    errors are each run's own, against its own reference.  The error column has a log y-axis
    whose bottom is :data:`ERROR_FLOOR`; errors below it are drawn at it.  The value column has a
    legend (the references and each run); the error column has one only when it shows more
    than one run.
    """
    actual, ref, labels, units = QUANTITIES[quantity]
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True, constrained_layout=True)
    groups = mission_groups(runs)
    drawn = []                                 # (label, colour, t, reference) of each mission
    for group in groups:
        longest = max(group, key=lambda k: len(runs[k][1].t))
        res = runs[longest][1]
        if len(groups) == 1:
            label, color = "reference", "black"
        else:
            label, color = f"reference ({', '.join(runs[k][0] for k in group)})", COLORS[group[0] % len(COLORS)]
        drawn.append((label, color, res.t, ref(res)))
    for i in range(3):
        ax, ax_e = axes[i]
        shown = []
        for label, color, t, reference in drawn:
            ax.plot(t, reference[:, i], color=color, lw=2.2, alpha=0.45, label=label)
            shown.append(reference[:, i])
        errors = []
        for (name, res), color in zip(runs, COLORS):
            values = actual(res)[:, i]
            shown.append(values)
            ax.plot(res.t, values, color=color, lw=1.0, ls="--", label=name)
            err = values - ref(res)[:, i]
            if quantity == "orientation":
                err = (err + np.pi) % (2 * np.pi) - np.pi
            errors.append((name, res.t, err, color))
        _value_limits(ax, shown)
        _error_panel(ax_e, errors, labels[i], units[i])
        ax.set_ylabel(f"{labels[i]} [{units[i]}]")
        ax.grid(alpha=0.3)
        ax_e.grid(alpha=0.3)
    _legend_if_several_lines(axes[0, 0], loc="best", fontsize=8)
    _legend_if_several_lines(axes[0, 1], loc="best", fontsize=8)
    axes[0, 0].set_title("reference and actual" if len(groups) == 1 else "each run's reference and actual")
    axes[0, 1].set_title("magnitude of the tracking error (log scale)")
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def plot_control_input(res: SimulationResult, title: str, d: bool = True):
    """The six components of tau, with the disturbance d (and its estimate, if any).

    A panel that shows tau alone has no legend: the figure title names it.
    """
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True, constrained_layout=True)
    t = res.t[:-1]
    for i, ax in enumerate(axes.T.ravel()):
        ax.plot(t, res.tau[:, i], color="tab:blue", lw=1.0, label="τ")
        if d and np.any(res.d[:, i] != 0):
            ax.plot(t, res.d[:, i], color="tab:orange", lw=1.0, label="d")
        if res.observer is not None and np.any(res.d[:, i] != 0):
            ax.plot(t, res.d_hat[:, i], color="tab:green", lw=1.0, ls="--", label="d estimate (GESO)")
        _value_limits(ax, [line.get_ydata() for line in ax.get_lines()])
        ax.set_ylabel(TAU_LABELS[i])
        ax.grid(alpha=0.3)
        _legend_if_several_lines(ax, loc="best", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    return fig


def plot_thrusters(res: SimulationResult, title: str):
    """Each thruster's thrust [N] (mean over the interval) and commanded ESC pulse width [us], one colour each."""
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(12, 7), sharex=True, constrained_layout=True)
    t = res.t[:-1]
    for i, name in enumerate(res.thruster_names):
        top.plot(t, res.thrust[:, i], lw=1.0, label=name)
        bottom.plot(t, res.pwm[:, i], lw=1.0, label=name)
    top.set_ylabel("thrust [N]")
    bottom.set_ylabel("ESC pulse width [µs]")
    bottom.set_xlabel("t [s]")
    for ax in (top, bottom):
        ax.grid(alpha=0.3)
    top.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)
    fig.suptitle(title)
    return fig


def plot_navigation(res: SimulationResult, title: str):
    """The navigation estimate's error against the truth with the filter's own 3-sigma band: position (north,
    east, down), heading, and the surge and sway velocity; a run flown on navigation only."""
    fig, axes = plt.subplots(3, 2, figsize=(12, 8), sharex=True, constrained_layout=True)
    t = res.t
    err = np.empty((len(t), 6))
    err[:, :3] = res.eta[:, :3] - res.eta_hat[:, :3]
    err[:, 3] = (res.eta[:, 5] - res.eta_hat[:, 5] + np.pi) % (2 * np.pi) - np.pi
    err[:, 4:6] = res.nu[:, :2] - res.nu_hat[:, :2]
    # the std of each: position from the filter's dp; heading from its dtheta about the body z axis (level
    # vehicle); the body velocity from dv in NED rotated by the estimated heading
    std = np.empty((len(t), 6))
    std[:, :3] = res.nav_std[:, :3]
    std[:, 3] = res.nav_std[:, 8]
    psi = res.eta_hat[:, 5]
    c, s = np.cos(psi), np.sin(psi)
    vn, ve = res.nav_std[:, 3] ** 2, res.nav_std[:, 4] ** 2
    std[:, 4] = np.sqrt(c * c * vn + s * s * ve)
    std[:, 5] = np.sqrt(s * s * vn + c * c * ve)
    labels = ("north error [m]", "east error [m]", "down error [m]", "heading error [rad]", "surge error [m/s]",
              "sway error [m/s]")
    for i, ax in enumerate(axes.T.ravel()):
        ax.fill_between(t, -3 * std[:, i], 3 * std[:, i], color="tab:blue", alpha=0.15, lw=0, label="±3σ (filter)")
        ax.plot(t, err[:, i], color="tab:red", lw=0.8, label="truth − estimate")
        ax.set_ylabel(labels[i])
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", fontsize=8)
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
