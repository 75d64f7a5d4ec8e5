"""Draw docs/images/uneven_legs.png and print the table of docs/planning.md ("Uneven legs"):
the same uneven missions planned with Θ = k (the paper's) and with centripetal node spacing.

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
    fig.tight_layout()
    out = Path(__file__).resolve().parents[1] / "images" / "uneven_legs.png"
    fig.savefig(out, dpi=110)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
