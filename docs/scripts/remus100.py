"""Draw the figures and print the side-by-side table of docs/remus100.md.

The shipped scenario remus100_survey (a lawn-mower survey at 1.5 m/s, depth 10-15 m, a 0.3 m/s current
from 60 deg, continuous plant, fins and propeller with their lag and limits) flown by the path-following
law "los-geso" as shipped, by it with ALOS alone (crab = "adaptive"), and by the classical REMUS 100
autopilots ("autopilot": PID depth, integral-SMC heading, ILOS, constant rpm) with PVS's set-point gains
and re-tuned for path following.

Run: python docs/scripts/remus100.py
"""

from pathlib import Path

import numpy as np

from auvtrack.io.scenario import find_scenario
from auvtrack.plots.figures import save
from auvtrack.plots.path_following import plot_fins, plot_path_following, plot_tracking_errors
from auvtrack.sim.path_following import simulate_path_following

IMAGES = Path(__file__).resolve().parents[1] / "images"
CASES = [("los-geso (as shipped)", "los-geso", {}),
         ("los-geso, ALOS alone (crab = 'adaptive')", "los-geso", {"crab": "adaptive"}),
         ("autopilot (PID depth, SMC heading, ILOS), PVS's gains", "autopilot", {}),
         ("autopilot re-tuned for paths (lambda 1, omega_d 0.5, depth filter 0.2, kappa 1)", "autopilot",
          {"smc_lambda": 1.0, "heading_omega": 0.5, "depth_filter_omega": 0.2, "ilos_kappa": 1.0})]


def main() -> None:
    scenario = find_scenario("remus100_survey")
    runs = []
    print("| law | completed | cross-track max / RMS [m] | vertical-track max / RMS [m] | speed error RMS [m/s] "
          "| rudder at limit / mean rate | stern planes at limit / mean rate | whole run: cross-track / vertical max [m] |")
    print("|---|---|---|---|---|---|---|---|")
    for label, law, extra in CASES:
        kwargs = {**scenario.path_following_kwargs(law), **extra}
        r = simulate_path_following(scenario.reference(), scenario.vehicle_parameters, **kwargs)
        r.law = label.split(" (")[0] if law == "los-geso" else ("autopilot, PVS gains" if not extra else "autopilot, re-tuned")
        m = r.metrics()
        f = m["fins"]
        print(f"| {label} | {'yes' if m['completed'] else 'no'} | {m['max_cross_track_m']:.2f} / {m['rms_cross_track_m']:.2f} "
              f"| {m['max_vertical_track_m']:.2f} / {m['rms_vertical_track_m']:.3f} | {m['rms_speed_error_m_s']:.3f} "
              f"| {100 * f['rudder']['at_limit_fraction']:.1f} % / {f['rudder']['mean_rate_deg_s']:.2f} deg/s "
              f"| {100 * f['stern_planes']['at_limit_fraction']:.1f} % / {f['stern_planes']['mean_rate_deg_s']:.2f} deg/s "
              f"| {m['max_cross_track_whole_run_m']:.2f} / {m['max_vertical_track_whole_run_m']:.2f} |")
        runs.append(r)
    shown = [runs[0], runs[3]]
    waypoints = np.array(scenario.mission.waypoints)[:, :3]
    save(plot_path_following(shown, waypoints, "REMUS 100 survey: path and track"), IMAGES / "remus100_path.png")
    save(plot_tracking_errors(shown, "REMUS 100 survey: tracking errors"), IMAGES / "remus100_tracking.png")
    save(plot_fins(shown, "REMUS 100 survey: fins and propeller"), IMAGES / "remus100_actuators.png")


if __name__ == "__main__":
    main()
