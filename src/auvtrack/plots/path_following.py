"""Figures of a path-following run: the path seen from above and in depth, the tracking errors, the actuators."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from auvtrack.plots.figures import plt, save

__all__ = ["plot_path_following", "plot_tracking_errors", "plot_fins", "write_path_figures"]


def plot_path_following(runs: Sequence, waypoints: np.ndarray, title: str):
    """The path and each run's track: north over east, and depth over the path's arc length."""
    fig, (top, depth) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [1.4, 1]})
    path = runs[0].path
    top.plot(path.p[:, 1], path.p[:, 0], "k--", lw=1, label="path")
    top.plot(waypoints[:, 1], waypoints[:, 0], "ko", ms=4, label="way-points")
    s_path = path.s
    depth.plot(s_path, path.p[:, 2], "k--", lw=1, label="path")
    for r in runs:
        top.plot(r.eta[:, 1], r.eta[:, 0], lw=1.2, label=r.law)
        s = np.interp(r.series("path_index"), np.arange(len(s_path)), s_path)
        depth.plot(s, r.eta[:-1, 2], lw=1.2, label=r.law)
    top.set_xlabel("east y [m]")
    top.set_ylabel("north x [m]")
    top.set_aspect("equal", adjustable="datalim")
    top.legend(fontsize=8)
    depth.invert_yaxis()
    depth.set_xlabel("arc length of the closest path point [m]")
    depth.set_ylabel("depth z [m]")
    depth.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_tracking_errors(runs: Sequence, title: str):
    """Cross-track, vertical-track and speed error over time, the first leg's transient shaded."""
    fig, axes = plt.subplots(3, 1, figsize=(10, 8), sharex=True)
    for r in runs:
        t = r.t[:-1]
        axes[0].plot(t, r.series("cross_track_m"), lw=1, label=r.law)
        axes[1].plot(t, r.series("vertical_track_m"), lw=1, label=r.law)
        axes[2].plot(t, np.linalg.norm(r.nu[:-1, :3], axis=1) - r.series("speed_d_m_s"), lw=1, label=r.law)
        s = np.interp(r.series("path_index"), np.arange(len(r.path.s)), r.path.s)
        first = t[np.argmax(s >= r.first_leg_s)] if np.any(s >= r.first_leg_s) else t[-1]
        for ax in axes:
            ax.axvspan(0, first, color="0.9", lw=0)
    for ax, label in zip(axes, ("cross-track y_e [m]", "vertical-track z_e [m]", "speed error [m/s]")):
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[-1].set_xlabel("t [s] (shaded: the first leg, before the figures are taken)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def plot_fins(runs: Sequence, title: str):
    """Each actuator's actual state (fins in deg, propeller in rpm) over time, with its limit."""
    names = runs[0].names
    fig, axes = plt.subplots(len(names), 1, figsize=(10, 2.6 * len(names)), sharex=True)
    for j, (ax, name) in enumerate(zip(np.atleast_1d(axes), names)):
        scale = 1.0 if name == "propeller" else 180.0 / np.pi
        for r in runs:
            ax.plot(r.t[:-1], r.actuators[:, j] * scale, lw=0.8, label=r.law)
        lim = runs[0].limits[j] * scale
        ax.axhline(lim, color="k", lw=0.6, ls=":")
        ax.axhline(-lim, color="k", lw=0.6, ls=":")
        ax.set_ylabel(f"{name} [{'rpm' if name == 'propeller' else 'deg'}]")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def write_path_figures(out: Path, runs: Sequence, waypoints: np.ndarray, name: str) -> list[Path]:
    """path.png, tracking.png and actuators.png of one or several runs on the same path."""
    return [save(plot_path_following(runs, waypoints, f"{name}: path and track"), out / "path.png"),
            save(plot_tracking_errors(runs, f"{name}: tracking errors"), out / "tracking.png"),
            save(plot_fins(runs, f"{name}: fins and propeller"), out / "actuators.png")]
