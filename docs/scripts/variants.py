"""Print the side-by-side table of docs/continuous-plant.md: each design variant on the
paper's perturbed mission (Table I, d1 = d6 = 10 sin(2 pi 0.01 t) from 300 s).

Run: python docs/scripts/variants.py
"""

from auvtrack.control.settings import ObserverSettings
from auvtrack.model.vehicle import load_vehicle
from auvtrack.planning import paper_reference
from auvtrack.sim.disturbances import paper_disturbance
from auvtrack.sim.engine import simulate
from auvtrack.studies.stability import channel_plants, closed_loop_matrix, spectral_radius

VARIANTS = [
    # label, plant, law, prediction iterations, observer eigenvalues (None: PD only; "paper": 0.04-0.09)
    ("paper design, PD only", "euler", "paper", 0, None),
    ("paper design, GESO 0.04-0.09", "euler", "paper", 0, "paper"),
    ("paper design, PD only", "rk4", "paper", 0, None),
    ("paper design, GESO 0.04-0.09", "rk4", "paper", 0, "paper"),
    ("paper design, GESO 0.5", "rk4", "paper", 0, 0.5),
    ("paper design, GESO 0.7", "rk4", "paper", 0, 0.7),
    ("sampled law, no prediction, GESO 0.04-0.09", "rk4", "sampled", 0, "paper"),
    ("sampled law, no prediction, GESO 0.4", "rk4", "sampled", 0, 0.4),
    ("sampled law + prediction, PD only", "rk4", "sampled", 3, None),
    ("sampled law + prediction, GESO 0.04-0.09 (default)", "rk4", "sampled", 3, "paper"),
]


def main():
    ref, vehicle = paper_reference(), load_vehicle("paper-auv")
    channels = channel_plants(vehicle)
    print("| variant | plant | linear ρ (worst channel) | outcome | max position error [m] | max yaw error [rad] | max abs τ X / N |")
    print("|---|---|---|---|---|---|---|")
    for label, plant, law, pred, eig in VARIANTS:
        obs = None if eig is None else ObserverSettings(eigenvalues=None if eig == "paper" else eig)
        res = simulate(ref, vehicle, plant=plant, law=law, prediction_iterations=pred, observer=obs,
                       disturbance=paper_disturbance())
        order = None if obs is None else 4
        lam = (0.065 if eig == "paper" else eig)
        lin_plant = "euler" if plant == "euler" else "zoh"
        rho = max(spectral_radius(closed_loop_matrix(0.1, 0.95, order, lam, plant=lin_plant, law=law, channel=c,
                                                     prediction=bool(pred))) for c in channels)
        m = res.metrics()
        outcome = res.message.split(":")[0] if res.diverged else "completed"
        err = "—" if res.diverged else f"{m['max_position_error_m']:.2g}"
        yaw = "—" if res.diverged else f"{m['max_orientation_error_rad'][2]:.2g}"
        tau = "—" if res.diverged else f"{m['max_abs_tau'][0]:.3g} / {m['max_abs_tau'][5]:.3g}"
        print(f"| {label} | {plant} | {rho:.3f} | {outcome} | {err} | {yaw} | {tau} |")

    print()
    print("Fastest stable observer eigenvalue (all equal; '—': none in 0.01-0.99 is stable), by the")
    print("controller's inertia over the plant's (model uncertainty), linear analysis over the six channels:")
    print()
    factors = (0.7, 0.9, 0.98, 1.0, 1.02, 1.1, 1.3)
    print("| design | " + " | ".join(f"mass x{f:g}" for f in factors) + " |")
    print("|---|" + "---|" * len(factors))
    grid = [x / 100 for x in range(1, 100)]
    for label, plant, law, pred in (("paper design on its own plant", "euler", "paper", False),
                                    ("paper design, continuous plant", "zoh", "paper", False),
                                    ("sampled law + prediction, continuous plant", "zoh", "sampled", True)):
        cells = []
        for f in factors:
            stable = [lam for lam in grid
                      if max(spectral_radius(closed_loop_matrix(0.1, 0.95, 4, lam, plant=plant, law=law, channel=c,
                                                                prediction=pred, mass_factor=f))
                             for c in channels) < 1.0]
            cells.append("—" if not stable else (f"all (≥ {stable[0]:.2f})" if stable[0] <= 0.01 else f"≥ {stable[0]:.2f}"))
        print(f"| {label} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
