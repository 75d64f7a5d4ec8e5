"""The paper's simulation study, section VI: ``auvtrack paper``.

Table I way-points and speeds, T = 0.1 s, PD eigenvalues 0.95 (K_D = 1, K_P = 0.25),
w_max = 0.4 m/s: the vertical leg (way-points 1 -> 2) then the 3D path through
way-points 2-11.  GESO of order m = 4 with real eigenvalues |lambda| < 0.1, clutch
q = 10, eps = 6 s.  Disturbance d1 = 10 sin(2 pi 0.01 t) N and d6 = 10 sin(2 pi 0.01 t) N m
from t = 300 s.  Three runs: nominal (no disturbance, no observer), perturbed with PD
only, perturbed with the GESO.  The mission runs until the vehicle has come to rest at
the last way-point (the reference's end plus a settling tail).

The three runs are the scenario files shipped in ``auvtrack/data/scenarios``
(``paper_nominal.toml``, ``paper_perturbed_pd.toml``, ``paper_perturbed_geso.toml``,
the same files as ``examples/paper_*.toml``), run by :func:`auvtrack.io.scenario.run_scenario`:
``auvtrack paper`` is the same thing as ``auvtrack run`` on each of them.

Outputs in DIR: fig03_path.png ... fig14_control_input_geso.png, metrics.json, report.md.
"""

from __future__ import annotations

import argparse
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from auvtrack.control.computed_torque import pd_gains
from auvtrack.control.laws import LAWS
from auvtrack.control.settings import default_law
from auvtrack.errors import ConfigurationError
from auvtrack.io.files import output_folder, write_json, write_text
from auvtrack.plants import PLANTS
from auvtrack.sim.engine import ObserverSettings, SimulationResult

__all__ = ["PAPER", "FIGURES", "PaperSettings", "paper_scenarios", "run_study", "study_metrics", "write_figures",
           "report_markdown", "add_parser", "run"]

#: The paper's own figures, for the report.
PAPER = {"psi_f_rad": 0.9409, "vertical_duration_s": 93.75, "K_P": 0.25, "K_D": 1.0}

FIGURES = {
    "fig03_path.png": "Fig. 3: way-points and path in 3D (NED, z down)",
    "fig04_position.png": "Fig. 4: position, nominal case",
    "fig05_orientation.png": "Fig. 5: orientation, nominal case",
    "fig06_translational_velocity.png": "Fig. 6: translational velocities, nominal case",
    "fig07_angular_velocity.png": "Fig. 7: angular velocities, nominal case",
    "fig08_control_input.png": "Fig. 8: control input τ, nominal case (PD without observer)",
    "fig09_position_disturbed.png": "Fig. 9: position under disturbance",
    "fig10_orientation_disturbed.png": "Fig. 10: orientation under disturbance",
    "fig11_translational_velocity_disturbed.png": "Fig. 11: translational velocities under disturbance",
    "fig12_angular_velocity_disturbed.png": "Fig. 12: angular velocities under disturbance",
    "fig13_control_input_pd.png": "Fig. 13: control input τ, perturbed case (PD without observer)",
    "fig14_control_input_geso.png": "Fig. 14: control input τ, perturbed case (PD with GESO)",
}


@dataclass(frozen=True)
class PaperSettings:
    """The settings of section VI (defaults, equal to the shipped scenario files) and the knobs a study may turn.

    Each field replaces one entry of the three scenario files (:func:`paper_scenarios`):
    T -> ``controller.T``, pd_eigenvalues -> ``controller.pd_eigenvalues``, w_max ->
    ``mission.w_max``, vehicle -> ``vehicle.name`` (or ``vehicle.file`` for a path), plant ->
    ``plant.kind``, substeps -> ``plant.substeps``, law -> ``controller.law`` (None: by plant),
    observer -> ``controller.observer`` (the GESO run only), tail -> ``mission.tail``.
    """

    T: float = 0.1
    pd_eigenvalues: float = 0.95
    w_max: float = 0.4
    vehicle: str = "paper-auv"
    plant: str = "euler"
    substeps: int = 10
    law: str | None = None
    observer: ObserverSettings = ObserverSettings()
    tail: float = 30.0

    @property
    def control_law(self) -> str:
        """The law used: as given, else the paper's on its own plant and the sampling-consistent one on RK4."""
        if self.law is not None:
            return self.law
        return default_law(self.plant)


def _observer_table(observer: ObserverSettings) -> dict:
    table = {"enabled": True, "order": observer.order, "last_row": observer.last_row,
             "clutch_q": float(observer.clutch_q), "clutch_eps": float(observer.clutch_eps)}
    if observer.eigenvalues is not None:
        eig = np.asarray(observer.eigenvalues)
        if np.iscomplexobj(eig):
            raise ConfigurationError(f"observer eigenvalues {eig.tolist()}: a scenario takes real numbers only",
                                     field="observer.eigenvalues")
        table["eigenvalues"] = eig.astype(float).tolist() if eig.ndim else float(eig)
    return table


def paper_scenarios(settings: PaperSettings = PaperSettings()) -> dict:
    """The three scenarios of the study: the shipped files with the entries of ``settings``.

    With the default settings they are the files exactly.

    Returns
    -------
    dict of str to Scenario
        ``"nominal"``, ``"perturbed_pd"``, ``"perturbed_geso"``.
    """
    from auvtrack.io.scenario import PAPER_SCENARIOS, paper_scenario
    from auvtrack.model.vehicle import shipped_vehicles

    vehicle = ({"name": settings.vehicle} if settings.vehicle in shipped_vehicles()
               else {"file": str(Path(settings.vehicle).resolve())})
    updates = {"controller.T": settings.T, "controller.pd_eigenvalues": settings.pd_eigenvalues,
               "mission.w_max": settings.w_max, "vehicle": vehicle, "plant.kind": settings.plant,
               "plant.substeps": settings.substeps, "controller.law": settings.law, "mission.tail": settings.tail}
    scenarios = {}
    for name in PAPER_SCENARIOS:
        scenario = paper_scenario(name)
        extra = {"controller.observer": _observer_table(settings.observer)} if scenario.observer_settings else {}
        scenarios[name] = scenario.replace({**updates, **extra})
    return scenarios


def run_study(settings: PaperSettings = PaperSettings()):
    """Run the three scenarios of :func:`paper_scenarios`; returns (reference, runs).

    On a first run (empty numba cache) the closed loop of the last controller variant (the GESO's)
    compiles in a helper process while this one plans the reference and compiles the
    other (:class:`~auvtrack.sim.ahead.CompileAhead`).
    """
    from auvtrack.sim.ahead import CompileAhead

    scenarios = paper_scenarios(settings)
    with CompileAhead([(s.controller.T, s.vehicle_parameters, s.simulate_kwargs()) for s in scenarios.values()]):
        inputs = {name: scenario.build() for name, scenario in scenarios.items()}
    runs = {name: run.run() for name, run in inputs.items()}
    return scenarios["nominal"].reference(), runs


def start_heading_and_vertical_duration(reference) -> tuple[float, float]:
    """psi_f (limit heading of the 3D path at way-point 2, section VI) and t_f of the vertical leg."""
    from auvtrack.planning import TABLE_I, plan_path

    direction = plan_path(TABLE_I[1:, :3]).tangent_direction(0.0)
    kinds = list(reference.leg_kinds)
    i = kinds.index("vertical")
    return math.atan2(direction[1], direction[0]), float(reference.leg_times[i + 1] - reference.leg_times[i])


def study_metrics(reference, runs: dict[str, SimulationResult], settings: PaperSettings) -> dict:
    """metrics.json of the study."""
    K_P, K_D = pd_gains(settings.pd_eigenvalues, settings.T)
    psi_f, t_f = start_heading_and_vertical_duration(reference)
    return {
        "psi_f_rad": psi_f,
        "vertical_duration_s": t_f,
        "K_P": float(K_P[0]),
        "K_D": float(K_D[0]),
        "plant": settings.plant,
        "runs": {name: res.metrics() for name, res in runs.items()},
    }


def write_figures(out: Path, reference, runs: dict[str, SimulationResult]) -> list[Path]:
    """Fig. 3-14 of the paper as PNG files in ``out`` (names in :data:`FIGURES`), written atomically."""
    from auvtrack.plots import figures as F

    nominal, pd, geso = runs["nominal"], runs["perturbed_pd"], runs["perturbed_geso"]
    disturbed = [("PD only", pd), ("PD + GESO", geso)]
    names = list(FIGURES)
    made = [F.save(F.plot_path(nominal, reference.waypoints, FIGURES[names[0]]), out / names[0])]
    quantities = ["position", "orientation", "translational_velocity", "angular_velocity"]
    for i, q in enumerate(quantities):
        made.append(F.save(F.plot_quantity(q, [("vehicle", nominal)], FIGURES[names[1 + i]]), out / names[1 + i]))
        made.append(F.save(F.plot_quantity(q, disturbed, FIGURES[names[6 + i]]), out / names[6 + i]))
    made.append(F.save(F.plot_control_input(nominal, FIGURES[names[5]]), out / names[5]))
    made.append(F.save(F.plot_control_input(pd, FIGURES[names[10]]), out / names[10]))
    made.append(F.save(F.plot_control_input(geso, FIGURES[names[11]]), out / names[11]))
    return made


def report_markdown(metrics: dict, runs: dict[str, SimulationResult], figures: bool) -> str:
    """report.md: the paper's numbers beside ours, the table of the three runs, divergences and the figures.

    A diverged run gets a line under "Divergences" with its whole message: when it stopped
    (t and step), why, and the last sound state.
    """
    r = metrics["runs"]
    lines = [
        "# auvtrack: the paper's simulation study (section VI)",
        "",
        f"Plant: `{metrics['plant']}`, control law `{next(iter(runs.values())).settings['law']}`. Vehicle: paper-auv (hydrodynamics built from its geometry; see the vehicle file).",
        "",
        "## The paper's numbers beside ours",
        "",
        "| quantity | paper | auvtrack |",
        "|---|---|---|",
        f"| ψ_f [rad] | {PAPER['psi_f_rad']} | {metrics['psi_f_rad']:.4f} |",
        f"| t_f of the vertical maneuver [s] | {PAPER['vertical_duration_s']} | {metrics['vertical_duration_s']:.2f} |",
        f"| K_P [1/s²] | {PAPER['K_P']} | {metrics['K_P']:.4g} |",
        f"| K_D [1/s] | {PAPER['K_D']} | {metrics['K_D']:.4g} |",
        "",
        "## The three runs",
        "",
        "| run | max position error [m] | RMS position error [m] | max roll / pitch / yaw error [rad] | max abs τ (X Y Z [N], K M N [N m]) | steps | simulated [s] | diverged |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, m in r.items():
        ori = " / ".join(f"{x:.3g}" for x in m["max_orientation_error_rad"])
        tau = " ".join(f"{x:.3g}" for x in m["max_abs_tau"])
        lines.append(f"| {name} | {m['max_position_error_m']:.3g} | {m['rms_position_error_m']:.3g} | {ori} | {tau} | "
                     f"{m['steps']} | {m['simulation_seconds']:.1f} | {m['diverged']} |")
    pd, geso = r["perturbed_pd"], r["perturbed_geso"]
    if not geso["diverged"] and geso["max_position_error_m"] > 0:
        lines += ["", f"Under the disturbance the GESO cuts the maximum position error by a factor of "
                  f"{pd['max_position_error_m'] / geso['max_position_error_m']:.3g} and the maximum yaw error by "
                  f"{pd['max_orientation_error_rad'][2] / max(geso['max_orientation_error_rad'][2], 1e-300):.3g}."]
    diverged = [(name, res) for name, res in runs.items() if res.diverged]
    if diverged:
        lines += ["", "## Divergences", ""]
        lines += [f"- **{name}** {' '.join(res.message.split())}" for name, res in diverged]
    if figures:
        lines += ["", "## Figures", ""]
        for fname, caption in FIGURES.items():
            lines += [f"### {caption}", "", f"![{caption}]({fname})", ""]
    return "\n".join(lines) + "\n"


def add_parser(sub) -> None:
    """Register ``auvtrack paper --out DIR [--plant] [--law] [--substeps] [--no-figures]``."""
    p = sub.add_parser("paper", help="reproduce the paper's simulation study (Table I, Fig. 3-14)",
                       description="Run the paper's study: nominal, perturbed with PD, perturbed with GESO; "
                                   "write figures, metrics.json and report.md to DIR.")
    p.add_argument("--out", type=Path, default=Path("results/paper"), help="output folder (default: results/paper)")
    p.add_argument("--plant", choices=PLANTS.names(), default="euler",
                   help="euler: the paper's discrete model (26)-(27); rk4: the continuous model under ZOH")
    p.add_argument("--substeps", type=int, default=10, help="RK4 sub-steps per sampling interval (default 10)")
    p.add_argument("--law", choices=LAWS.names(), default=None,
                   help="control law: the paper's (eq. (31), GESO on eta) or the sampling-consistent one "
                        "(default: paper on the euler plant, sampled on rk4)")
    p.add_argument("--no-figures", action="store_true", help="skip the figures")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """``auvtrack paper``: the three runs, figures, metrics.json and report.md; exit 1 if a run diverged."""
    if args.substeps < 1:
        raise ConfigurationError(f"--substeps {args.substeps}; allowed: an integer >= 1", field="--substeps")
    settings = PaperSettings(plant=args.plant, substeps=args.substeps, law=args.law)
    out: Path = output_folder(args.out)
    start = time.perf_counter()
    reference, runs = run_study(settings)
    metrics = study_metrics(reference, runs, settings)
    if not args.no_figures:
        write_figures(out, reference, runs)
    write_json(out / "metrics.json", metrics)
    write_text(out / "report.md", report_markdown(metrics, runs, not args.no_figures))
    elapsed = time.perf_counter() - start
    print(f"paper study, plant {settings.plant}, law {settings.control_law}: ψ_f = {metrics['psi_f_rad']:.4f} rad, "
          f"t_f = {metrics['vertical_duration_s']:.2f} s, K_P = {metrics['K_P']:.3g}, K_D = {metrics['K_D']:.3g}")
    print(f"{'run':<16}{'max pos err [m]':>16}{'rms pos err [m]':>16}{'max yaw err [rad]':>19}{'steps':>8}  status")
    for name, res in runs.items():
        m = metrics["runs"][name]
        print(f"{name:<16}{m['max_position_error_m']:>16.3g}{m['rms_position_error_m']:>16.3g}"
              f"{m['max_orientation_error_rad'][2]:>19.3g}{m['steps']:>8}  {res.message}")
    print(f"wrote {out}/metrics.json, report.md{'' if args.no_figures else f' and {len(FIGURES)} figures'} in {elapsed:.1f} s")
    return 0 if not any(r.diverged for r in runs.values()) else 1
