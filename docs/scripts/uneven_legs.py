"""Draw docs/images/uneven_legs.png and print the table of docs/planning.md ("Uneven legs"):
the same uneven missions planned with Θ = k (the paper's), centripetal and chord-length node
spacing, and the excursion statistics over 60 random missions of 8 legs of 0.1-1000 m.

Run: python docs/scripts/uneven_legs.py
"""

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from auvtrack.planning.online import plan_path  # noqa: E402

MISSIONS = {
    "0.01 m leg at a corner of 1000 m legs": np.array([[0, 0, 0], [1000, 0, 0], [1000.01, 0, 0], [1000.01, 1000, 0.0]]),
    "legs of 40, 20, 70 and 36 m": np.array([[0, 0, 20], [40, 0, 23], [60, 0, 23], [108.51, 50.07, 23],
                                             [115.47, 14.87, 24.31]]),
}
SPACINGS = ("uniform", "centripetal", "chord")


def distance_from_polyline(x, W):
    d = np.full(len(x), np.inf)
    for a, b in zip(W[:-1], W[1:]):
        t = np.clip(((x - a) @ (b - a)) / ((b - a) @ (b - a)), 0.0, 1.0)
        d = np.minimum(d, np.linalg.norm(x - (a + t[:, None] * (b - a)), axis=1))
    return d


def main():
    fig, axes = plt.subplots(1, len(MISSIONS), figsize=(11, 4.8))
    print("| mission | " + " | ".join(f"{s}: farthest from the polyline [m]" for s in SPACINGS) + " |")
    print("|---|" + "---|" * len(SPACINGS))
    for ax, (name, W) in zip(axes, MISSIONS.items()):
        W = W.astype(float)
        cells = []
        for spacing, style in zip(SPACINGS, ("-", "-", ":")):
            path = plan_path(W, parameterisation=spacing)
            theta = np.linspace(0.0, path.theta_end, 4000 * (len(W) - 1) + 1)
            x = path.evaluate(theta)
            cells.append(f"{distance_from_polyline(x, W).max():.3g}")
            if spacing != "chord" or name.startswith("legs"):
                ax.plot(x[:, 1], x[:, 0], style, label=spacing)
        ax.plot(W[:, 1], W[:, 0], "k--o", ms=3, lw=0.8, label="way-points")
        ax.set_title(name, fontsize=10)
        ax.set_xlabel("y (east) [m]")
        ax.set_ylabel("x (north) [m]")
        ax.set_aspect("equal", adjustable="datalim")
        ax.legend(fontsize=8)
        print(f"| {name} | " + " | ".join(cells) + " |")
    rng = np.random.default_rng(1)
    ratios = {spacing: [] for spacing in SPACINGS}
    for _ in range(60):
        n = 8
        legs = 10 ** rng.uniform(-1, 3, n)
        heading = rng.uniform(-2.0, 2.0, n).cumsum()
        steps = np.column_stack([legs * np.cos(heading), legs * np.sin(heading), rng.uniform(-0.1, 0.1, n) * legs])
        W = np.vstack([[0.0, 0.0, 0.0], np.cumsum(steps, axis=0)])
        for spacing in SPACINGS:
            path = plan_path(W, parameterisation=spacing)
            x = path.evaluate(np.linspace(0.0, path.theta_end, 400 * n + 1))
            ratios[spacing].append(distance_from_polyline(x, W).max() / legs.max())
    print("| 60 random missions: farthest from the polyline / longest leg, median (worst) | "
          + " | ".join(f"{np.median(r):.2g} ({max(r):.2g})" for r in ratios.values()) + " |")
    fig.tight_layout()
    out = Path(__file__).resolve().parents[1] / "images" / "uneven_legs.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
