"""The paper's study (section VI): `auvtrack paper` end to end and the three runs."""

import json

import numpy as np
import pytest

from auvtrack.cli.main import main
from auvtrack.control.settings import ObserverSettings
from auvtrack.model.vehicle import load_vehicle
from auvtrack.planning import paper_reference
from auvtrack.sim.disturbances import paper_disturbance
from auvtrack.sim.engine import simulate
from auvtrack.studies.paper import FIGURES, PaperSettings, run_study

RUN_KEYS = {"max_position_error_m", "rms_position_error_m", "max_orientation_error_rad", "max_abs_tau",
            "steps", "simulation_seconds", "diverged", "tracking_lost", "tracking_lost_at_s", "failed",
            "sound_samples", "samples"}


def assert_order_of_magnitude(value, printed, what):
    """``value`` is within half a decade of the figure ``printed`` (a factor of sqrt(10) either way)."""
    assert printed / np.sqrt(10) < value < printed * np.sqrt(10), f"{what}: {value:.3g}, printed {printed:g}"


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("paper")
    assert main(["paper", "--out", str(out)]) == 0
    return out, json.loads((out / "metrics.json").read_text())


@pytest.fixture(scope="module")
def paper_law_on_rk4(tmp_path_factory):
    """``auvtrack paper --plant rk4 --law paper``: the design as printed, on the continuous plant."""
    out = tmp_path_factory.mktemp("paper_rk4_paper_law")
    code = main(["paper", "--out", str(out), "--plant", "rk4", "--law", "paper", "--no-figures"])
    return code, out, json.loads((out / "metrics.json").read_text())


@pytest.mark.slow
def test_metrics_file_has_exactly_the_documented_keys(study):
    _, m = study
    assert set(m) == {"psi_f_rad", "vertical_duration_s", "K_P", "K_D", "plant", "runs"}
    assert set(m["runs"]) == {"nominal", "perturbed_pd", "perturbed_geso"}
    for run in m["runs"].values():
        assert set(run) == RUN_KEYS
        assert len(run["max_orientation_error_rad"]) == 3 and len(run["max_abs_tau"]) == 6


def test_paper_numbers(study):
    _, m = study
    assert m["psi_f_rad"] == pytest.approx(0.9409, abs=1e-3)                # paper §VI: psi_f = 0.9409 rad
    assert m["vertical_duration_s"] == pytest.approx(93.75, abs=1e-9)       # paper §III-A: t_f = 93.75 s
    assert m["K_P"] == pytest.approx(0.25, rel=1e-12)                       # paper §VI: K_P = 0.25
    assert m["K_D"] == pytest.approx(1.0, rel=1e-12)                        # paper §VI: K_D = 1
    assert m["plant"] == "euler"


# README table ("A 30-second tour"): the paper's study on its own discrete plant
README_TABLE = {  # run: (max position error [m], max yaw error [rad])
    "nominal": (1.8e-6, 8.6e-8),
    "perturbed_pd": (0.29, 0.66),
    "perturbed_geso": (4.4e-5, 9.9e-5),
}


@pytest.mark.parametrize("run", list(README_TABLE))
def test_readme_table_on_the_discrete_plant(study, run):
    _, m = study
    position, yaw = README_TABLE[run]
    r = m["runs"][run]
    assert not r["diverged"]
    assert_order_of_magnitude(r["max_position_error_m"], position, f"{run} max position error [m]")
    assert_order_of_magnitude(r["max_orientation_error_rad"][2], yaw, f"{run} max yaw error [rad]")


def test_three_runs_on_the_discrete_plant(study):
    _, m = study
    nominal, pd, geso = (m["runs"][k] for k in ("nominal", "perturbed_pd", "perturbed_geso"))
    assert not any(r["diverged"] for r in (nominal, pd, geso))
    # the nominal error is a start-up transient, not round-off (NOTES.md: z_d(0.1) = 2.4e-7 m
    # amplified by the double PD pole at 0.95); far below the disturbed PD error
    assert nominal["max_position_error_m"] < 1e-4
    # PD alone: tenths of a metre and tenths of a radian in yaw (NOTES.md)
    assert 0.1 < pd["max_position_error_m"] < 1.0
    assert 0.1 < pd["max_orientation_error_rad"][2] < 1.5
    assert pd["max_position_error_m"] >= 100 * geso["max_position_error_m"]
    assert pd["max_orientation_error_rad"][2] >= 100 * geso["max_orientation_error_rad"][2]
    # control effort of the same order: overall, and the GESO never needs much more in any DOF
    tau_pd, tau_geso = np.array(pd["max_abs_tau"]), np.array(geso["max_abs_tau"])
    assert 1 / 3 < tau_geso.max() / tau_pd.max() < 3
    assert np.all(tau_geso <= 3 * tau_pd + 1e-9), (tau_geso, tau_pd)
    # the mission runs until the vehicle is at rest at the last way-point (Table I: 11th)
    assert nominal["simulation_seconds"] > 554.5


def test_vehicle_ends_at_rest_at_last_waypoint():
    reference, runs = run_study(PaperSettings())
    res = runs["nominal"]
    np.testing.assert_allclose(res.eta[-1, :3], [360.0, 80.0, 40.0], atol=1e-6)
    assert np.abs(res.nu[-1]).max() < 1e-6


def test_figures_and_report_are_written(study):
    out, _ = study
    for name in FIGURES:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 20_000, name
    report = (out / "report.md").read_text()
    assert "0.9409" in report and "perturbed_geso" in report
    assert not list(out.glob(".*"))  # no temporary files left


def test_divergence_is_reported_not_hidden():
    # the paper's law and observer eigenvalues (|lambda| < 0.1, the default) on the continuous plant:
    # the loop blows up within seconds (NOTES.md: about 7 s; README: within 8 s)
    res = simulate(paper_reference(), load_vehicle("paper-auv"), plant="rk4", law="paper",
                   observer=ObserverSettings(), disturbance=paper_disturbance())
    # paper §VI: observer eigenvalues all real with absolute value less than 0.1
    eig = np.asarray(res.observer.eigenvalues)
    assert np.all(np.abs(eig.imag) < 1e-12) and np.all(np.abs(eig) < 0.1)
    assert res.diverged
    assert res.message.startswith("diverged at t = ")
    assert res.t[-1] < 10.0
    assert np.all(np.isfinite(res.eta[:-1]))  # recorded up to the last sound state, no NaN flood
    assert res.metrics()["diverged"] is True


def test_paper_law_on_the_continuous_plant_diverges_before_10_s(paper_law_on_rk4):
    # `auvtrack paper --plant rk4 --law paper`: README "Where the paper's design breaks": within 8 s
    code, out, m = paper_law_on_rk4
    assert code == 1
    geso = m["runs"]["perturbed_geso"]
    assert geso["diverged"] is True
    assert geso["simulation_seconds"] < 10.0
    # the report says when: the time of the last step, as metrics.json counts it
    report = (out / "report.md").read_text()
    assert "## Divergences" in report
    line = next(x for x in report.splitlines() if x.startswith("- **perturbed_geso** diverged at t = "))
    stated = float(line.split("diverged at t = ")[1].split(" s")[0])
    assert stated == pytest.approx(geso["simulation_seconds"], abs=1e-9)
    assert stated < 10.0
    # the runs without observer do not diverge: the observer is the cause (NOTES.md)
    assert not m["runs"]["nominal"]["diverged"] and not m["runs"]["perturbed_pd"]["diverged"]


def test_continuous_plant_uses_safe_defaults(tmp_path):
    # issue: on RK4 no divergence, GESO max position error >= 10x and yaw error >= 100x smaller than PD
    assert main(["paper", "--out", str(tmp_path), "--plant", "rk4", "--no-figures"]) == 0
    m = json.loads((tmp_path / "metrics.json").read_text())
    assert m["plant"] == "rk4"
    pd, geso = m["runs"]["perturbed_pd"], m["runs"]["perturbed_geso"]
    assert not any(r["diverged"] for r in m["runs"].values())
    assert pd["max_position_error_m"] >= 10 * geso["max_position_error_m"]
    assert pd["max_orientation_error_rad"][2] >= 100 * geso["max_orientation_error_rad"][2]
    # README "Where the paper's design breaks": the sampled law's GESO 3.8e-5 m vs 0.30 m for PD alone
    assert geso["max_position_error_m"] < 1e-4
    assert_order_of_magnitude(pd["max_position_error_m"], 0.30, "PD alone on rk4, max position error [m]")


def test_out_that_is_a_file_fails_before_any_work(tmp_path, capsys):
    target = tmp_path / "afile"
    target.write_text("keep me")
    assert main(["paper", "--out", str(target), "--no-figures"]) == 2
    assert "exists and is not a folder" in capsys.readouterr().err
    assert target.read_text() == "keep me"


def test_diverged_metrics_are_finite_or_null_in_strict_json(paper_law_on_rk4):
    _, out, _ = paper_law_on_rk4
    text = (out / "metrics.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    geso = json.loads(text)["runs"]["perturbed_geso"]
    # a diverged run did not track: its errors are null (+inf), the figures up to the divergence kept apart
    assert geso["diverged"] is True and geso["failed"] is True and geso["max_position_error_m"] is None
    assert geso["errors_until_divergence"]["max_position_error_m"] > 0
    assert geso["sound_samples"] < geso["samples"] or geso["diverged"]
