"""Controller benchmark (``auvtrack benchmark``): suite checks, metric definitions, statistics, draws, engines.

The metric definitions are checked on hand-made runs whose metrics have a closed form (a constant
force, a ramp, a sampled sinusoid); the statistics on hand-made results, against numpy's
percentiles; the model draws against their bounds and the eigenvalue bounds of a congruence; a
small suite (the paper's mission cut to 40 s, two controllers, four draws) runs on one process,
on two and on a Dask cluster, which must agree to the bit.
"""

from __future__ import annotations

import copy
import csv
import dataclasses
import io
import itertools
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

from auvtrack.cli.main import main
from auvtrack.errors import ConfigurationError
from auvtrack.io.files import output_folder
from auvtrack.model.vehicle import load_vehicle
from auvtrack.sim.realism import ParameterUncertainty
from auvtrack.studies.benchmark import (
    METRICS,
    leaderboard_csv,
    leaderboard_markdown,
    run_benchmark,
    run_draw,
    run_metrics,
    suite_from_dict,
    summarise,
    write_outputs,
)

# ------------------------------------------------------------------------------------ suite bad input

#: a valid suite; each bad-input case below changes one entry of a copy
VALID = {"name": "checks", "draws": 2,
         "scenarios": [{"name": "nominal", "scenario": "paper_nominal"}],
         "controllers": [{"name": "PD + GESO", "law": "paper", "observer": {"order": 4}}]}


def _remove_scenarios(d):
    del d["scenarios"]


@pytest.mark.parametrize("change, key, words", [
    (lambda d: d["controllers"][0].update(law="lqr"), "controllers.0.law", ["'lqr'", "unknown control law", "'pid'"]),
    (lambda d: d.update(metrics=["max_position_error_m", "itae"]), "metrics", ["'itae'", "allowed:"]),
    (lambda d: d.update(uncertainty={"mass": 1.0}), "uncertainty.mass", ["mass = 1.0", "[0, 1)"]),   # 100 %
    (lambda d: d.update(uncertainty={"added_mass": 1.5}), "uncertainty.added_mass", ["added_mass = 1.5", "[0, 1)"]),
    (lambda d: d.update(uncertainty={"linear_damping": -0.1}), "uncertainty.linear_damping",
     ["linear_damping = -0.1", "[0, 1)"]),
    (lambda d: d.update(uncertainty={"cg_offset": -0.01}), "uncertainty.cg_offset", ["cg_offset = -0.01", ">= 0"]),
    (lambda d: d.update(uncertainty={"mass": "0.1"}), "uncertainty.mass", ["'0.1'", "valid number"]),
    (lambda d: d.update(draws=True), "draws", ["draws = True", "valid integer"]),
    (lambda d: d.update(uncertainty={"inertia": 0.1}), "uncertainty", ["'inertia'", "allowed:", "mass"]),
    (lambda d: d.update(scenarios=[]), "scenarios", ["scenarios", "at least 1"]),
    (_remove_scenarios, "scenarios", ["scenarios", "required"]),
    (lambda d: d.update(seeds=3), "seeds", ["seeds", "not permitted"]),
    (lambda d: d.update(draws=0), "draws", ["draws = 0", "greater than or equal to 1"]),
], ids=["unknown law", "unknown metric", "bound 100 %", "bound 150 %", "negative bound", "negative cg offset",
        "bound as text", "draws as boolean", "unknown uncertainty key", "empty scenarios", "missing scenarios", "unknown top-level key", "draws 0"])
def test_a_bad_suite_is_one_line_naming_the_key(change, key, words):
    data = copy.deepcopy(VALID)
    change(data)
    with pytest.raises(ConfigurationError) as info:
        suite_from_dict(data, source="my-suite.toml")
    text = str(info.value)
    assert "\n" not in text
    assert text.startswith(f"my-suite.toml: {key}")
    assert info.value.field == key
    for word in words:
        assert word in text


def test_the_valid_suite_is_accepted():
    # the cases above fail for their one change, not for something in the base
    suite = suite_from_dict(copy.deepcopy(VALID))
    assert [c.law for c in suite.controllers] == ["paper"] and suite.draws == 2


def test_draws_and_seed_given_to_run_benchmark_are_checked_before_any_run():
    suite = suite_from_dict(copy.deepcopy(VALID))
    with pytest.raises(ConfigurationError, match="--draws 0; allowed: an integer >= 1"):
        run_benchmark(suite, draws=0, workers=1, progress=False)
    with pytest.raises(ConfigurationError, match="--seed -1; allowed: an integer >= 0"):
        run_benchmark(suite, seed=-1, workers=1, progress=False)


def _error_lines(capsys) -> list[str]:
    return [x for x in capsys.readouterr().err.strip().splitlines() if "auvtrack: compiling " not in x]


def test_cli_bad_suite_exits_2_with_one_line(tmp_path, capsys):
    assert main(["benchmark", "/nonexistent.toml", "--out", str(tmp_path / "out")]) == 2
    err = _error_lines(capsys)
    assert len(err) == 1
    assert err[0].startswith("auvtrack benchmark: error: /nonexistent.toml: no such suite file")
    assert "paper-auv" in err[0]                                      # the shipped suites are listed
    assert not (tmp_path / "out").exists()                            # refused before any output

    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\n[[scenarios]]\nname = "a"\nscenario = "paper_nominal"\n'
                   '[[controllers]]\nname = "c"\nlaw = "lqr"\n', encoding="utf-8")
    assert main(["benchmark", str(bad), "--out", str(tmp_path / "out")]) == 2
    err = _error_lines(capsys)
    assert len(err) == 1 and f"{bad}: controllers.0.law = 'lqr'" in err[0]

    good = tmp_path / "good.toml"
    good.write_text(bad.read_text().replace('"lqr"', '"pid"'), encoding="utf-8")
    assert main(["benchmark", str(good), "--draws", "0", "--out", str(tmp_path / "out")]) == 2
    err = _error_lines(capsys)
    assert len(err) == 1 and "--draws 0" in err[0]


# ------------------------------------------------------------------------------ metric definitions

NOMINAL_LOST_M = 5.0


def fake_run(T, eta, eta_d=None, tau=None, pwm=None, diverged=False, tracking_lost=False):
    """What run_metrics reads of a SimulationResult: N steps, N + 1 samples of eta, N of tau (as simulate gives)."""
    eta = np.asarray(eta, dtype=float)
    n = len(eta) - 1
    eta_d = np.zeros_like(eta) if eta_d is None else np.asarray(eta_d, dtype=float)
    tau = np.zeros((n, 6)) if tau is None else np.asarray(tau, dtype=float)
    pwm = np.zeros((len(tau), 0)) if pwm is None else np.asarray(pwm, dtype=float)
    metrics = {"diverged": diverged, "tracking_lost": tracking_lost, "steps": n}
    return SimpleNamespace(T=T, t=T * np.arange(n + 1), eta=eta, eta_d=eta_d, tau=tau, pwm=pwm, hold={},
                           metrics=lambda lost_position_m=None: dict(metrics))   # the engine's judgement, fixed


def test_control_energy_of_a_constant_force_is_N_T_c_squared(paper_auv):
    # int_0^{N T} |c|^2 dt for a constant c, |c|^2 = 1 + 4 + 9 + 0 + 0.25 + 16
    T, N = 0.05, 80
    c = np.array([1.0, -2.0, 3.0, 0.0, 0.5, -4.0])
    m = run_metrics(fake_run(T, np.zeros((N + 1, 6)), tau=np.tile(c, (N, 1))), NOMINAL_LOST_M, vehicle=paper_auv)
    assert m["control_energy"] == pytest.approx(N * T * 30.25, rel=1e-12)
    assert m["tau_total_variation"] == 0.0                            # a constant force does not vary
    assert m["steps"] == N and not m["failed"]


def test_iae_of_a_linear_ramp_is_the_right_rectangle_sum(paper_auv):
    # |p - p_d| = a t_k along (0.6, 0, 0.8) (a unit vector): sum_{k=1..N} a k T * T = a T^2 N (N + 1) / 2,
    # and the rectangle rule overshoots int_0^{t_end} a t dt = a t_end^2 / 2 by exactly a T t_end / 2
    T, N, a = 0.1, 300, 0.02
    t = T * np.arange(N + 1)
    eta = np.zeros((N + 1, 6))
    eta[:, 0], eta[:, 2] = 0.6 * a * t, 0.8 * a * t
    m = run_metrics(fake_run(T, eta), NOMINAL_LOST_M, vehicle=paper_auv)
    t_end = N * T
    assert m["iae_position_m_s"] == pytest.approx(a * T**2 * N * (N + 1) / 2, rel=1e-12)
    assert m["iae_position_m_s"] - a * t_end**2 / 2 == pytest.approx(a * T * t_end / 2, rel=1e-9)
    assert m["max_position_error_m"] == pytest.approx(a * t_end, rel=1e-12)


def test_total_variation_of_a_sampled_sinusoid_is_4A_per_period(paper_auv):
    # over whole periods A sin(2 pi t / P) rises and falls by 4 A; sampled, each extreme is missed by at
    # most A (1 - cos(pi T / P)) (the nearest sample is within T / 2 of it), so 4 A n cos(pi T / P) <= TV <= 4 A n
    T, A0, A5, n = 0.1, 3.0, 0.5, 10
    for P in (20 * T, 7.3 * T):                     # samples on the extremes, and between them
        steps = round(n * P / T)
        t = T * np.arange(steps + 1)
        tau = np.zeros((steps + 1, 6))
        tau[:, 0], tau[:, 5] = A0 * np.sin(2 * np.pi * t / P), A5 * np.sin(2 * np.pi * t / P)
        m = run_metrics(fake_run(T, np.zeros((steps + 2, 6)), tau=tau), NOMINAL_LOST_M, vehicle=paper_auv)
        whole = 4 * (A0 + A5) * n
        tv = m["tau_total_variation"]
        if P == 20 * T:
            assert tv == pytest.approx(whole, rel=1e-12)
        else:
            assert whole * math.cos(math.pi * T / P) - 1e-9 <= tv <= whole + 1e-9
            assert tv < whole * (1 - 1e-3)          # the peaks are missed here: strictly less


def test_max_and_rms_position_error_of_a_sinusoid(paper_auv):
    # p - p_d = A sin(2 pi k / K) (3, 4, 0): |e| = 5 A |sin|, max 5 A (k = K/4 is a peak),
    # RMS 5 A / sqrt(2) since sum_{k<K} sin^2(2 pi k / K) = K / 2 for K >= 3
    T, K, A = 0.1, 40, 0.7
    s = A * np.sin(2 * np.pi * np.arange(K) / K)
    eta = np.zeros((K, 6))
    eta[:, 0], eta[:, 1] = 3 * s, 4 * s
    m = run_metrics(fake_run(T, eta), NOMINAL_LOST_M, vehicle=paper_auv)
    assert m["max_position_error_m"] == pytest.approx(5 * A, rel=1e-12)
    assert m["rms_position_error_m"] == pytest.approx(5 * A / math.sqrt(2), rel=1e-12)
    assert m["max_attitude_error_rad"] == 0.0 and m["rms_attitude_error_rad"] == 0.0


def test_attitude_error_wraps_angles(paper_auv):
    T = 0.1
    eta, eta_d = np.zeros((3, 6)), np.zeros((3, 6))
    eta[1, 5] = 2 * np.pi - 0.1                      # yaw a turn less 0.1 rad: an error of 0.1
    eta[2, 3], eta[2, 5] = -(2 * np.pi - 0.2), 3.1   # roll -(2 pi - 0.2): 0.2; yaw 3.1 against -3.1: 2 pi - 6.2
    eta_d[2, 5] = -3.1
    m = run_metrics(fake_run(T, eta, eta_d), NOMINAL_LOST_M, vehicle=paper_auv)
    last = math.hypot(0.2, 2 * np.pi - 6.2)
    assert m["max_attitude_error_rad"] == pytest.approx(last, rel=1e-9)
    assert m["rms_attitude_error_rad"] == pytest.approx(math.sqrt((0.1**2 + last**2) / 3), rel=1e-9)
    assert m["max_position_error_m"] == 0.0 and not m["failed"]
    half = np.zeros((2, 6))
    half[1, 4] = np.pi - 0.05                        # below half a turn: not wrapped
    m = run_metrics(fake_run(T, half), NOMINAL_LOST_M, vehicle=paper_auv)
    assert m["max_attitude_error_rad"] == pytest.approx(np.pi - 0.05, rel=1e-12)


def test_saturation_time_counts_steps_with_any_force_at_its_limit(paper_auv):
    T, N = 0.05, 10
    tau_max = np.array([10.0, 10.0, 10.0, 1.0, 1.0, np.inf])
    tau = np.zeros((N, 6))
    tau[2, 0] = 10.0                 # at the limit: counts
    tau[4, 3] = -1.0                 # at the negative limit: counts
    tau[5, 1] = 15.0                 # beyond: counts
    tau[7, 0] = 9.99                 # below: does not
    tau[8, 5] = 1e6                  # no limit on yaw: does not
    tau[9, 0], tau[9, 4] = -10.0, 1.0  # two at once: one step
    res = fake_run(T, np.zeros((N + 1, 6)), tau=tau)
    assert run_metrics(res, NOMINAL_LOST_M, tau_max, vehicle=paper_auv)["saturation_time_s"] == pytest.approx(4 * T)
    assert run_metrics(res, NOMINAL_LOST_M, None, vehicle=paper_auv)["saturation_time_s"] == 0.0


def test_saturation_time_of_a_thruster_vehicle_counts_pwm_at_its_ends():
    heavy = load_vehicle("bluerov2-heavy")
    lo, hi = heavy.thrusters[0].pwm_min, heavy.thrusters[0].pwm_max
    T, N = 0.05, 6
    pwm = np.full((N, len(heavy.thrusters)), 0.5 * (lo + hi))
    pwm[1, 3] = hi                   # at the top: counts
    pwm[3, 0] = lo                   # at the bottom: counts
    pwm[4, 2] = hi - 1.0             # 1 us inside: does not
    m = run_metrics(fake_run(T, np.zeros((N + 1, 6)), pwm=pwm), NOMINAL_LOST_M, vehicle=heavy)
    assert m["saturation_time_s"] == pytest.approx(2 * T)


def test_run_metrics_works_with_its_default_vehicle():
    res = fake_run(0.1, np.zeros((5, 6)), tau=np.ones((4, 6)))
    assert run_metrics(res, NOMINAL_LOST_M)["control_energy"] == pytest.approx(4 * 0.1 * 6)


def test_failure_flags(paper_auv):
    T, lost_m = 0.1, 5.0

    def flags(**kw):
        m = run_metrics(fake_run(T, **kw), lost_m, vehicle=paper_auv)
        return m["failed"], m["diverged"], m["lost"]

    def eta_with(x):
        e = np.zeros((4, 6))
        e[2, 0] = x
        return e

    assert flags(eta=eta_with(4.99)) == (False, False, False)
    assert flags(eta=eta_with(5.0)) == (False, False, False)          # "exceeds": at the limit is not lost
    assert flags(eta=eta_with(5.01)) == (True, False, True)           # beyond lost_position_m: lost
    assert flags(eta=eta_with(np.nan)) == (True, False, True)         # a position error that is not a number
    inf_tau = np.zeros((3, 6))
    inf_tau[1, 2] = np.inf
    assert flags(eta=eta_with(0.1), tau=inf_tau) == (True, False, False)  # a non-finite metric fails the run
    assert flags(eta=eta_with(0.1), tracking_lost=True) == (True, False, True)
    assert flags(eta=eta_with(0.1), diverged=True) == (True, True, False)
    assert flags(eta=eta_with(50.0), diverged=True) == (True, True, False)  # diverged, not also "lost"


# ------------------------------------------------------------------------------------ statistics

#: per scenario and controller, the max position error of draws 0..19 (None: a failed run).  Suite order
#: A, C, B, D.  Scenario "first": D and B never fail (D's p95 the smaller), C fails 1 of 20 (the inverted CDF's
#: p95 of 20 runs is the 19th smallest, so C's p95 is finite, and far below B's), A fails 15 of 20
DRAWS = 20
ERRORS = {
    0: {"A": [0.001 * (i + 1) for i in range(5)] + [None] * 15,
        "C": [0.01 * (i + 1) for i in range(19)] + [None],
        "B": [float(20 - i) for i in range(20)],
        "D": [0.5 + 0.1 * i for i in range(20)]},
    1: {"A": [0.01] * 20, "C": [1.0] * 20, "B": [0.1] * 18 + [5.0] * 2, "D": [None] * 20},
}
#: scenario "second": nobody fails but D; B's p50 (0.1) is below C's (1.0) but its p95 (5.0) above: C ranks first
#: the failed runs of A in scenario "first": draws 5..14 diverged, draws 15..19 lost track
A_DIVERGED = set(range(5, 15))


def _stats_suite():
    return suite_from_dict({
        "name": "hand-made", "description": "results written by hand", "draws": DRAWS, "seed": 5,
        "lost_position_m": 2.5,
        "scenarios": [{"name": "first", "scenario": "paper_nominal"}, {"name": "second", "scenario": "paper_nominal"}],
        "controllers": [{"name": "A", "law": "paper"}, {"name": "C", "law": "pid"}, {"name": "B", "law": "ismc"},
                        {"name": "D", "law": "adrc"}]})


def _one(err, diverged=False, steps=100):
    failed = err is None
    value = 1e-6 if failed else err              # a failed run's last finite value is tiny: never to be used
    lost = failed and not diverged
    return {**{m: value for m in METRICS}, "failed": failed, "diverged": diverged, "lost": lost, "steps": steps}


def _hand_results(draws=range(DRAWS)):
    suite = _stats_suite()
    results = []
    for s in ERRORS:
        for i in draws:
            ctrls = [_one(ERRORS[s][c.name][i], diverged=(s == 0 and c.name == "A" and i in A_DIVERGED),
                          steps=100 + i) for c in suite.controllers]
            results.append({"scenario": s, "draw": i, "factors": {"mass": [1.0 + 0.01 * i], "cg_offset": [0.0] * 3},
                            "current": [0.01 * i, 0.0, 0.0], "controllers": ctrls})
    return suite, results


def _with_inf(values):
    return np.array([math.inf if v is None else v for v in values])


def test_summary_counts_every_run_and_ranks_failure_rate_first():
    suite, results = _hand_results()
    data = summarise(suite, results, 1.0, "test", True)
    first = {r["controller"]: r for r in data["summary"]["first"]}
    a = first["A"]
    assert (a["runs"], a["failed"], a["diverged"], a["lost"]) == (20, 15, 10, 5)
    assert a["failure_rate"] == 0.75
    assert a["max_position_error_m"] == {"p50": math.inf, "p95": math.inf}   # 5 successes, then 15 x inf
    for name in ("B", "C", "D"):
        expected = np.percentile(_with_inf(ERRORS[0][name]), [50, 95], method="inverted_cdf")
        for m in METRICS:
            assert [first[name][m]["p50"], first[name][m]["p95"]] == expected.tolist(), (name, m)
    # the inverted CDF of 20 runs: p50 is the 10th smallest, p95 the 19th (C's one failure is the 20th)
    assert first["B"]["max_position_error_m"] == {"p50": 10.0, "p95": 19.0}
    assert first["C"]["max_position_error_m"] == {"p50": 0.01 * 10, "p95": 0.01 * 19}
    assert first["C"]["failure_rate"] == 0.05
    # lower failure rate first, although B's errors are far larger than C's
    assert first["C"]["max_position_error_m"]["p95"] < first["B"]["max_position_error_m"]["p50"]
    assert [r["controller"] for r in data["summary"]["first"]] == ["D", "B", "C", "A"]
    # each scenario ranked on its own: in the second, D failed every run, A did best, and at equal failure
    # rates the p95 decides before the p50
    assert [r["controller"] for r in data["summary"]["second"]] == ["A", "C", "B", "D"]
    assert data["summary"]["second"][-1]["failure_rate"] == 1.0
    assert data["runs_done"] == 2 * DRAWS * 4
    assert data["vehicle_steps"] == 2 * 4 * sum(100 + i for i in range(DRAWS))


def test_a_failed_percentile_reads_failed_in_the_tables_and_null_in_json(tmp_path):
    suite, results = _hand_results()
    data = summarise(suite, results, 1.0, "test", True)
    md = leaderboard_markdown(data)
    lines = md.splitlines()
    start = lines.index("## first")
    header = [x.strip() for x in lines[start + 2].strip("|").split("|")]
    rows = {}
    for line in lines[start + 4:start + 8]:
        cells = [x.strip() for x in line.strip("|").split("|")]
        rows[cells[1]] = dict(zip(header, cells))
    col = "max_position_error p50 / p95 [m]"
    assert rows["A"]["rank"] == "4" and rows["A"]["failure rate"] == "75.0 % (15/20)"
    assert rows["A"][col] == "failed / failed"
    assert rows["C"][col] == "0.1 / 0.19" and rows["C"]["failure rate"] == "5.0 % (1/20)"
    assert rows["B"][col] == "10 / 19" and rows["B"]["failure rate"] == "0.0 % (0/20)"
    assert rows["D"]["rank"] == "1"
    assert "Incomplete" not in md

    table = list(csv.DictReader(io.StringIO(leaderboard_csv(data))))
    assert [(r["scenario"], r["rank"], r["controller"]) for r in table[:4]] == [
        ("first", "1", "D"), ("first", "2", "B"), ("first", "3", "C"), ("first", "4", "A")]
    a = next(r for r in table if r["scenario"] == "first" and r["controller"] == "A")
    assert a["failure_rate"] == "0.75" and a["failed"] == "15" and a["diverged"] == "10" and a["lost"] == "5"
    assert a["max_position_error_m_p50"] == "failed" and a["control_energy_p95"] == "failed"
    assert {f"{m}_p{p}" for m in METRICS for p in (50, 95)} <= set(table[0])

    write_outputs(suite, results, tmp_path, 1.0, "test", True, figures=False)
    back = json.loads((tmp_path / "benchmark.json").read_text())
    a = next(r for r in back["summary"]["first"] if r["controller"] == "A")
    assert a["max_position_error_m"]["p50"] is None and a["failure_rate"] == 0.75
    b = next(r for r in back["summary"]["first"] if r["controller"] == "B")
    assert b["max_position_error_m"] == {"p50": 10.0, "p95": 19.0}


def test_an_incomplete_study_counts_the_runs_it_finished():
    suite, results = _hand_results(draws=range(6))
    data = summarise(suite, results, 1.0, "test", False)
    first = {r["controller"]: r for r in data["summary"]["first"]}
    assert first["A"]["runs"] == 6 and first["A"]["failure_rate"] == 1 / 6        # draws 0..4 succeed, 5 fails
    assert first["B"]["max_position_error_m"]["p50"] == 17.0                     # the 3rd of 15 .. 20
    assert "Incomplete: the study stopped early" in leaderboard_markdown(data)


# ---------------------------------------------------------------------------- ParameterUncertainty

BOUNDS = {"mass": 0.2, "added_mass": 0.3, "linear_damping": 0.1, "quadratic_damping": 0.25, "weight": 0.01,
          "buoyancy": 0.02, "cg_offset": 0.001}


def test_draws_lie_within_their_bounds_and_fill_them():
    u = ParameterUncertainty(**BOUNDS)
    rng = np.random.default_rng(2024)
    n = 4000
    draws = [u.draw(rng) for _ in range(n)]
    for key, bound in BOUNDS.items():
        x = np.array([np.atleast_1d(d[key]) for d in draws])        # (n, 1, 6 or 3)
        centre = 0.0 if key == "cg_offset" else 1.0
        assert np.all(np.abs(x - centre) <= bound), key
        # uniform on [centre - b, centre + b]: the extremes of 4000 draws lie within 1 % of the ends
        # (P(miss) = 0.995^4000 < 1e-8), the mean within 5 sigma = 5 (2 b / sqrt(12)) / sqrt(n)
        assert np.all(x.min(axis=0) < centre - 0.99 * bound) and np.all(x.max(axis=0) > centre + 0.99 * bound), key
        assert np.all(np.abs(x.mean(axis=0) - centre) < 5 * 2 * bound / math.sqrt(12 * n)), key
    # each parameter drawn on its own: the six added-mass factors are uncorrelated with each other and with mass
    x = np.array([np.concatenate([[d["mass"]], d["added_mass"]]) for d in draws])
    corr = np.corrcoef(x.T)
    assert np.all(np.abs(corr[np.triu_indices(7, 1)]) < 5 / math.sqrt(n))
    nominal = ParameterUncertainty().draw(rng)
    assert nominal["mass"] == 1.0 and np.all(nominal["added_mass"] == 1.0) and np.all(nominal["cg_offset"] == 0.0)


def test_vertices_are_both_ends_all_at_once_and_of_each_fraction_alone():
    # the docstring: every fraction at +- all at once (2), and each (nonzero) fraction alone at its two ends
    u = ParameterUncertainty(mass=0.2, linear_damping=0.1, cg_offset=0.001)
    vertices = u.vertices()
    assert len(vertices) == 2 + 2 * 2

    def key(f):
        return tuple((k, tuple(np.round(np.atleast_1d(f[k]), 12))) for k in sorted(f))

    nominal = {"mass": 1.0, "added_mass": np.ones(6), "linear_damping": np.ones(6), "quadratic_damping": np.ones(6),
               "weight": 1.0, "buoyancy": 1.0, "cg_offset": np.zeros(3)}
    expected = []
    for s in (1.0, -1.0):
        expected.append({**nominal, "mass": 1 + 0.2 * s, "linear_damping": np.full(6, 1 + 0.1 * s),
                         "cg_offset": np.full(3, 0.001 * s)})
        expected.append({**nominal, "mass": 1 + 0.2 * s})
        expected.append({**nominal, "linear_damping": np.full(6, 1 + 0.1 * s)})
    assert sorted(map(key, vertices)) == sorted(map(key, expected))
    assert len(ParameterUncertainty().vertices()) == 2


def test_apply_scales_the_model_and_keeps_added_mass_positive_definite(paper_auv):
    # a coupled added-mass matrix (sway-yaw, heave-pitch, as a slender hull has), symmetric positive definite
    M_A = paper_auv.M_A.copy()
    M_A[1, 5] = M_A[5, 1] = 30.0
    M_A[2, 4] = M_A[4, 2] = -30.0
    lam = np.linalg.eigvalsh(M_A)
    assert lam[0] > 0
    vehicle = dataclasses.replace(paper_auv, M_A=M_A)
    before = {k: np.copy(getattr(vehicle, k)) for k in ("M_RB", "M_A", "d_linear", "d_quadratic", "r_g")}
    b = 0.99                                            # the largest bound allowed: factors 0.01 .. 1.99
    for corner in itertools.product((1 - b, 1 + b), repeat=6):
        fa = np.array(corner)
        factors = {"mass": 1 - b, "added_mass": fa, "linear_damping": np.full(6, 1 + b),
                   "quadratic_damping": np.linspace(0.5, 1.5, 6), "weight": 1.01, "buoyancy": 0.98,
                   "cg_offset": np.array([1e-3, -1e-3, 5e-4])}
        v = ParameterUncertainty.apply(vehicle, factors)
        np.testing.assert_array_equal(v.M_A, v.M_A.T)
        # diagonal by its factor, an off-diagonal entry by the root of its row's and column's
        np.testing.assert_allclose(np.diag(v.M_A), fa * np.diag(M_A), rtol=1e-14)
        np.testing.assert_allclose(v.M_A[1, 5], math.sqrt(fa[1] * fa[5]) * 30.0, rtol=1e-14)
        # S M_A S with S = diag(sqrt(fa)): Ostrowski's theorem puts every eigenvalue within [min fa, max fa] x its own
        # (to eigvalsh's absolute accuracy, a few eps |M_A|)
        mu = np.linalg.eigvalsh(v.M_A)
        eps = 1e-13 * fa.max() * lam[-1]
        assert mu[0] > 0
        assert np.all(mu >= fa.min() * lam - eps) and np.all(mu <= fa.max() * lam + eps)
        assert np.linalg.eigvalsh(v.M_RB + v.M_A)[0] > 0
        np.testing.assert_allclose(v.M_RB, (1 - b) * vehicle.M_RB, rtol=1e-15)
        np.testing.assert_allclose(v.d_linear, (1 + b) * vehicle.d_linear, rtol=1e-15)
        np.testing.assert_allclose(v.d_quadratic, factors["quadratic_damping"] * vehicle.d_quadratic, rtol=1e-15)
        assert v.weight == pytest.approx(1.01 * vehicle.weight) and v.buoyancy == pytest.approx(0.98 * vehicle.buoyancy)
        np.testing.assert_allclose(v.r_g, vehicle.r_g + factors["cg_offset"], rtol=0, atol=1e-15)
        np.testing.assert_array_equal(v.r_b, vehicle.r_b)
    for k, value in before.items():                     # the plant's vehicle is left as it was
        np.testing.assert_array_equal(getattr(vehicle, k), value)


def test_cg_offset_moves_the_centre_of_gravity_by_at_most_its_bound():
    remus = load_vehicle("remus100")                    # r_g = (0, 0, 0.02) m: an offset from a nonzero CG
    u = ParameterUncertainty(cg_offset=0.002)
    rng = np.random.default_rng(7)
    moves = np.array([ParameterUncertainty.apply(remus, u.draw(rng)).r_g - remus.r_g for _ in range(500)])
    assert np.all(np.abs(moves) <= 0.002) and np.abs(moves).max() > 0.0019
    np.testing.assert_array_equal(ParameterUncertainty.apply(remus, u.draw(rng)).M_RB, remus.M_RB)


@pytest.mark.parametrize("bounds, field", [({"mass": 1.0}, "mass"), ({"added_mass": 2.0}, "added_mass"),
                                           ({"buoyancy": -0.01}, "buoyancy"), ({"weight": math.nan}, "weight"),
                                           ({"cg_offset": math.inf}, "cg_offset"), ({"mass": True}, "mass")])
def test_bounds_outside_their_range_are_refused(bounds, field):
    with pytest.raises(ConfigurationError) as info:
        ParameterUncertainty(**bounds)
    assert info.value.field == field and field in str(info.value) and "\n" not in str(info.value)


# ------------------------------------------------------------------- a small suite on every engine

#: the paper's mission and disturbance on its discrete plant, cut to 40 s (400 steps); the paper's
#: PD + GESO diverges for some draws of a 4 % mass error (docs/continuous-plant.md, the Monte Carlo
#: section: its fast observer has no margin for a model error), Fossen's PID for none
SMALL = {
    "name": "small", "description": "40 s of the paper's mission", "draws": 4, "seed": 1, "lost_position_m": 5.0,
    "scenarios": [{"name": "paper, first 40 s", "scenario": "paper_perturbed_geso",
                   "set": {"mission.until_rest": None, "mission.tail": None, "mission.duration": 40.0}}],
    "controllers": [{"name": "PD + GESO (paper)", "law": "paper", "observer": {"order": 4}},
                    {"name": "PID (Fossen MIMO)", "law": "pid", "law_settings": {"omega": 2.0}}],
    "uncertainty": {"mass": 0.04, "linear_damping": 0.2},
    "random": {"current_speed": 0.1, "noise_position": 0.001},
}


@pytest.fixture(scope="module")
def small_suite():
    return suite_from_dict(copy.deepcopy(SMALL))


@pytest.fixture(scope="module")
def serial(small_suite, tmp_path_factory):
    out = tmp_path_factory.mktemp("serial")
    return run_benchmark(small_suite, draws=4, workers=1, progress=False, out=out, figures=False), out


def _rows(data):
    return data["summary"]


def _runs(out):
    import xarray as xr

    with xr.open_dataset(out / "runs.nc", engine="h5netcdf") as ds:
        return ds.load()


@pytest.mark.slow
def test_local_processes_and_dask_give_the_serial_numbers(small_suite, serial, tmp_path):
    distributed = pytest.importorskip("distributed")
    one, one_out = serial
    assert one["complete"] and one["engine"] == "local" and one["runs_done"] == 8
    failures = {r["controller"]: r["failed"] for r in one["summary"]["paper, first 40 s"]}
    assert failures["PID (Fossen MIMO)"] == 0 and 0 < failures["PD + GESO (paper)"] < 4   # a mix of outcomes

    two = run_benchmark(small_suite, draws=4, workers=2, progress=False, out=output_folder(tmp_path / "two"),
                        figures=False)
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, host="127.0.0.1",
                                  dashboard_address=None) as cluster, \
            distributed.Client(cluster, set_as_default=False) as client:
        # a client of the caller's (not the default one), and an address as --scheduler gives it
        on_dask = run_benchmark(small_suite, draws=4, scheduler=client, progress=False,
                                out=output_folder(tmp_path / "dask"), figures=False)
        by_address = run_benchmark(small_suite, draws=4, scheduler=cluster.scheduler_address, progress=False)
    assert on_dask["engine"] == "dask" and on_dask["complete"]
    assert by_address["engine"] == f"dask {cluster.scheduler_address}" and by_address["complete"]
    np.testing.assert_equal(_rows(two), _rows(one))
    np.testing.assert_equal(_rows(on_dask), _rows(one))
    np.testing.assert_equal(_rows(by_address), _rows(one))
    assert two["vehicle_steps"] == on_dask["vehicle_steps"] == one["vehicle_steps"]
    runs = _runs(one_out)
    for out in (tmp_path / "two", tmp_path / "dask"):               # every run, not only the percentiles
        other = _runs(out)
        for name in [*METRICS, "failed", "diverged", "lost", "done", "drawn_mass", "drawn_current_ned"]:
            np.testing.assert_array_equal(other[name].values, runs[name].values, err_msg=name)


def test_every_controller_meets_the_same_draw():
    # two copies of one controller: if each met its own draw their runs would differ
    twins = copy.deepcopy(SMALL)
    twins["controllers"] = [{"name": "P1", "law": "paper", "observer": {"order": 4}},
                            {"name": "P2", "law": "paper", "observer": {"order": 4}}]
    text = json.dumps(suite_from_dict(twins).model_dump(by_alias=True), sort_keys=True)
    draws = [run_draw(text, 0, i) for i in range(4)]
    for d in draws:
        np.testing.assert_equal(d["controllers"][0], d["controllers"][1])
    for a, b in itertools.combinations(draws, 2):                  # different draws differ
        assert a["factors"]["mass"] != b["factors"]["mass"] and a["current"] != b["current"]
        assert a["controllers"][0]["max_position_error_m"] != b["controllers"][0]["max_position_error_m"]
    for d in draws:
        # U(0, 0.1 m/s) at a random heading, horizontal (the scenario has no current of its own)
        assert math.hypot(*d["current"][:2]) <= 0.1 and d["current"][2] == 0.0
        assert 0.96 <= d["factors"]["mass"][0] <= 1.04 and d["factors"]["added_mass"] == [1.0] * 6
    # draw i is a function of (seed, scenario, i): the same in a suite of 8 draws, another with another seed
    more = copy.deepcopy(twins)
    more["draws"] = 8
    text8 = json.dumps(suite_from_dict(more).model_dump(by_alias=True), sort_keys=True)
    np.testing.assert_equal(run_draw(text8, 0, 3), draws[3])
    more["seed"] = 2
    text_seed = json.dumps(suite_from_dict(more).model_dump(by_alias=True), sort_keys=True)
    assert run_draw(text_seed, 0, 3)["factors"]["mass"] != draws[3]["factors"]["mass"]


def test_outputs_hold_every_run_and_their_statistics(serial):
    data, out = serial
    for name in ("leaderboard.md", "leaderboard.csv", "benchmark.json", "runs.nc"):
        assert (out / name).stat().st_size > 0
    assert not list(out.glob("*.png"))                               # figures=False
    ds = _runs(out)
    names = [c["name"] for c in SMALL["controllers"]]
    assert ds["max_position_error_m"].dims == ("scenario", "controller", "draw")
    assert ds["max_position_error_m"].shape == (1, 2, 4)
    assert list(ds["controller"].values) == names and list(ds["scenario"].values) == ["paper, first 40 s"]
    assert np.all(ds["done"].values == 1) and ds.attrs["complete"] == 1
    rows = {r["controller"]: r for r in data["summary"]["paper, first 40 s"]}
    for c, name in enumerate(names):
        failed = ds["failed"].values[0, c].astype(bool)
        assert rows[name]["failure_rate"] == failed.mean() and rows[name]["failed"] == failed.sum()
        for m in METRICS:
            v = ds[m].values[0, c]
            counted = np.where(failed | ~np.isfinite(v), np.inf, v)
            expected = np.percentile(counted, [50, 95], method="inverted_cdf")
            assert [rows[name][m]["p50"], rows[name][m]["p95"]] == expected.tolist(), (name, m)
    # each stored run is the run of its draw (the suite as it ran is in the file)
    for i in range(4):
        again = run_draw(ds.attrs["suite"], 0, i)
        for c in range(2):
            for m in METRICS:
                np.testing.assert_equal(ds[m].values[0, c, i], again["controllers"][c][m])
        np.testing.assert_array_equal(ds["drawn_mass"].values[0, i], again["factors"]["mass"])
        np.testing.assert_array_equal(ds["drawn_current_ned"].values[0, i], again["current"])
    assert np.all(np.abs(ds["drawn_linear_damping"].values - 1.0) <= 0.2)
    assert np.all(ds["drawn_cg_offset"].values == 0.0)

    back = json.loads((out / "benchmark.json").read_text())
    assert back["complete"] is True and back["draws"] == 4
    assert back["suite_file"]["controllers"][1]["law_settings"] == {"omega": 2.0}
    for got, row in zip(back["summary"]["paper, first 40 s"], data["summary"]["paper, first 40 s"]):
        assert got["controller"] == row["controller"] and got["failed"] == row["failed"]
        for m in METRICS:
            for p in ("p50", "p95"):
                assert got[m][p] == (None if row[m][p] == math.inf else row[m][p])
    table = list(csv.DictReader(io.StringIO((out / "leaderboard.csv").read_text())))
    assert [r["controller"] for r in table] == [r["controller"] for r in data["summary"]["paper, first 40 s"]]
    assert table[0]["controller"] == "PID (Fossen MIMO)"               # no failures: first
    md = (out / "leaderboard.md").read_text()
    assert md.startswith("# Benchmark: small") and "## paper, first 40 s" in md


def test_run_benchmark_makes_a_new_output_folder(tmp_path):
    suite = suite_from_dict({**copy.deepcopy(VALID), "scenarios": [
        {"name": "5 s", "scenario": "paper_nominal",
         "set": {"mission.until_rest": None, "mission.tail": None, "mission.duration": 5.0}}]})
    run_benchmark(suite, draws=1, workers=1, progress=False, out=tmp_path / "new", figures=False)
    assert (tmp_path / "new" / "leaderboard.md").is_file() and (tmp_path / "new" / "runs.nc").is_file()


@pytest.mark.slow
def test_figures_are_written_when_asked(small_suite, tmp_path):
    run_benchmark(small_suite, draws=2, workers=1, progress=False, out=tmp_path, figures=True)
    for pattern in ("boxplots-*.png", "median-run-*.png"):
        found = list(tmp_path.glob(pattern))
        assert len(found) == 1 and found[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", pattern
