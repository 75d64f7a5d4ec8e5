"""The figures and tables of docs/navigation.md: the filter's consistency, one run's estimation error, the
side-by-side benchmark (true state against navigation, PD against PD + GESO) and the observer sweep on navigation.

1. Consistency: 50 runs of the filter along 200 s of the paper's mission (typical sensors); the ensemble average
   NEES per step against its 95 % chi-square band, and each sensor's mean NIS (docs/images/navigation-nees.png).
2. One closed-loop run on navigation, its error with the filter's 3 sigma (docs/images/navigation-error.png).
3. The shipped suite ``navigation`` (``auvtrack benchmark navigation``): its leaderboard replaces the text between
   ``<!-- leaderboard: navigation -->`` and ``<!-- /leaderboard -->``.
4. The GESO eigenvalue on navigation: failures and errors over the suite's draws of the paper mission after its
   180 s hold, between ``<!-- sweep -->`` and ``<!-- /sweep -->``.

Run: python docs/scripts/navigation.py          (about 15 minutes on 2 cores)
"""

import re
import sys
from pathlib import Path

import numpy as np
from scipy.stats import chi2

from auvtrack.io.files import write_text
from auvtrack.io.scenario import find_scenario
from auvtrack.navigation.loop import run_navigation
from auvtrack.navigation.sensors import SensorSuite
from auvtrack.plots import figures as F
from auvtrack.sim.engine import simulate
from auvtrack.studies.benchmark import find_suite, leaderboard_markdown, run_benchmark, suite_from_dict

DOCS = Path(__file__).resolve().parents[1]
PAGE = DOCS / "navigation.md"
IMAGES = DOCS / "images"
#: the sensors of the issue's closed-loop case: the typical suite with a 1 Hz USBL of 0.5 m noise
USBL_05 = {"usbl": {"noise": 0.5, "noise_per_range": 0.0}}
SWEEP = (None, 0.3, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95)


def replace_between(page: str, start: str, end: str, text: str) -> str:
    pattern = re.compile(re.escape(start) + ".*?" + re.escape(end), re.S)
    if not pattern.search(page):
        raise SystemExit(f"{PAGE}: no {start} ... {end} markers")
    return pattern.sub(lambda _m: f"{start}\n{text}\n{end}", page)


def consistency() -> str:
    sc = find_scenario("paper_perturbed_geso").replace({"plant.kind": "rk4", "controller.law": "sampled",
                                                        "mission.duration": 200.0, "mission.until_rest": None,
                                                        "mission.tail": None})
    inputs = sc.build()
    res = simulate(inputs.reference, inputs.vehicle, **{**inputs.kwargs, "progress": False})
    suite, runs = SensorSuite(), 50
    nees, nis = [], {s: [] for s in range(4)}
    gates = [chi2.ppf(0.999, d) for d in (3, 1, 3, 3)]
    for r in range(runs):
        run = run_navigation(res.eta, res.nu, res.T, suite, seed=[5, r])
        e = run.errors(res.eta, res.nu)
        nees.append(np.einsum("ki,kij,kj->k", e, np.linalg.inv(run.P), e))
        for s in range(4):
            v = run.nis[:, s]
            v = v[np.isfinite(v)]
            nis[s].append(v[v <= gates[s]])
    avg = np.mean(nees, axis=0)
    lo, hi = chi2.ppf([0.025, 0.975], 16 * runs) / runs
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4), constrained_layout=True)
    ax.fill_between(res.t, lo, hi, color="tab:blue", alpha=0.15, label="95 % band of a consistent filter")
    ax.plot(res.t, avg, color="tab:red", lw=0.8, label=f"average NEES of {runs} runs (16 states)")
    ax.axhline(16, color="k", lw=0.6, ls=":")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("NEES")
    ax.set_ylim(0, 30)
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    F.save(fig, IMAGES / "navigation-nees.png")
    inside = np.mean((avg >= lo) & (avg <= hi))
    rows = ["| quantity | dimension | Monte Carlo mean | 95 % band |", "|---|---:|---:|---|",
            f"| NEES, 16-state error, averaged over the run | 16 | {avg.mean():.2f} | {lo:.2f} to {hi:.2f} "
            f"({100 * inside:.0f} % of the steps inside) |"]
    for s, (name, dim) in enumerate((("AHRS attitude", 3), ("depth", 1), ("DVL", 3), ("USBL", 3))):
        v = np.concatenate(nis[s])
        rows.append(f"| NIS, {name} ({len(v):,} accepted) | {dim} | {v.mean():.3f} | |")
    return "\n".join(rows)


def one_run() -> None:
    sc = find_scenario("paper_perturbed_geso").replace({
        "plant.kind": "rk4", "controller.law": "sampled", "controller.observer": {"order": 4, "eigenvalues": 0.9},
        "navigation": USBL_05})
    inputs = sc.build()
    res = simulate(inputs.reference, inputs.vehicle, **{**inputs.kwargs, "progress": False})
    F.save(F.plot_navigation(res, "paper mission on navigation (1 Hz USBL of 0.5 m): truth − estimate, filter's 3σ"),
           IMAGES / "navigation-error.png")


def sweep() -> str:
    base = find_suite("navigation")
    paper = [s for s in base.scenarios if s.name == "paper mission, navigation, 180 s hold"][0]
    controllers = [{"name": "the paper's" if lam is None else f"{lam:g}", "law": "sampled",
                    "observer": {"order": 4} if lam is None else {"order": 4, "eigenvalues": lam}} for lam in SWEEP]
    suite = suite_from_dict({"name": "sweep", "draws": base.draws, "seed": base.seed,
                             "lost_position_m": base.lost_position_m,
                             "metrics": ["max_position_error_m", "rms_position_error_m"],
                             "scenarios": [{"name": paper.name, "scenario": paper.scenario}],
                             "controllers": controllers, "random": {"current_speed": 0.1}}, source="sweep")
    data = run_benchmark(suite, progress=False, figures=False)
    rows = ["| GESO eigenvalue | failure rate | max position error p50 / p95 [m] | RMS position error p50 / p95 [m] |",
            "|---|---:|---:|---:|"]
    order = {c["name"]: i for i, c in enumerate(controllers)}
    for r in sorted(data["summary"][paper.name], key=lambda r: order[r["controller"]]):
        m, e = r["max_position_error_m"], r["rms_position_error_m"]

        def cell(x):
            return "failed" if x is None or not np.isfinite(x) else f"{x:.3f}"
        rows.append(f"| {r['controller']} | {100 * r['failure_rate']:.0f} % ({r['failed']}/{r['runs']}) | "
                    f"{cell(m['p50'])} / {cell(m['p95'])} | {cell(e['p50'])} / {cell(e['p95'])} |")
    return "\n".join(rows)


def main() -> None:
    page = PAGE.read_text(encoding="utf-8")
    page = replace_between(page, "<!-- consistency -->", "<!-- /consistency -->", consistency())
    one_run()
    data = run_benchmark(find_suite("navigation"), progress=False, figures=False,
                         out=Path("results/benchmark-navigation"))
    board = leaderboard_markdown(data).splitlines()
    body = "\n".join("#" + line if line.startswith("## ") else line for line in board if not line.startswith("# "))
    body = body.strip() + (f"\n\n{data['runs_done']} runs in {data['wall_seconds']:.0f} s on {data['engine']}, "
                           "`auvtrack benchmark navigation`.")
    page = replace_between(page, "<!-- leaderboard: navigation -->", "<!-- /leaderboard -->", body)
    page = replace_between(page, "<!-- sweep -->", "<!-- /sweep -->", sweep())
    write_text(PAGE, page)
    print(f"wrote {PAGE}", file=sys.stderr)


if __name__ == "__main__":
    main()
