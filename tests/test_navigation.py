"""The navigation filter against statistics and its own definition: NEES and NIS of a Monte Carlo inside their
chi-square bounds, a delayed fix equal to the same fix on time, a scripted outlier rejected, a DVL dropout inside
3 sigma with a growing covariance; the sensor file and bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.stats import chi2

from auvtrack.errors import ConfigurationError, SensorFileError
from auvtrack.io.scenario import find_scenario
from auvtrack.navigation.ekf import euler_from_quat, quat_exp, quat_from_euler, quat_multiply, rotation_from_quat
from auvtrack.navigation.loop import FilterSettings, build_filter, run_navigation
from auvtrack.navigation.sensors import DVL, USBL, SensorSuite, load_sensors, realize, sample_steps
from auvtrack.sim.engine import simulate


@pytest.fixture(scope="module")
def truth():
    """200 s of the paper's mission on the continuous plant, flown on the true state: eta, nu, T."""
    sc = find_scenario("paper_perturbed_geso").replace({"plant.kind": "rk4", "controller.law": "sampled",
                                                        "mission.duration": 200.0, "mission.until_rest": None,
                                                        "mission.tail": None})
    inputs = sc.build()
    res = simulate(inputs.reference, inputs.vehicle, **{**inputs.kwargs, "progress": False})
    assert not res.diverged
    return res.eta, res.nu, res.T


def test_quaternion_helpers_match_the_rotation_matrix_of_the_euler_angles():
    from auvtrack.model.kinematics import rotation_matrix

    rng = np.random.default_rng(1)
    q, R, e, r, qr = np.zeros(4), np.zeros((3, 3)), np.zeros(3), np.zeros(4), np.zeros(4)
    for _ in range(50):
        ang = rng.uniform([-math.pi, -1.4, -math.pi], [math.pi, 1.4, math.pi])
        quat_from_euler(*ang, q)
        rotation_from_quat(q, R)
        np.testing.assert_allclose(R, rotation_matrix(*ang), atol=1e-12)
        euler_from_quat(q, e)
        np.testing.assert_allclose(e, ang, atol=1e-10)
        w = rng.normal(size=3)
        quat_exp(*w, r)                       # Exp(w) = the rotation by |w| about w / |w| (scipy's rotation vector)
        from scipy.spatial.transform import Rotation
        np.testing.assert_allclose(np.roll(r, -1), Rotation.from_rotvec(w).as_quat(), atol=1e-12)
        quat_multiply(q, r, qr)
        rotation_from_quat(qr, R)
        np.testing.assert_allclose(R, rotation_matrix(*ang) @ Rotation.from_rotvec(w).as_matrix(), atol=1e-12)


@pytest.mark.timeout(600)
def test_nees_and_nis_of_a_monte_carlo_lie_inside_their_chi_square_bounds(truth):
    eta, nu, T = truth
    suite, runs = SensorSuite(), 50
    nees, nis = [], {s: [] for s in range(4)}
    gates = (chi2.ppf(0.999, 3), chi2.ppf(0.999, 1), chi2.ppf(0.999, 3), chi2.ppf(0.999, 3))
    for r in range(runs):
        run = run_navigation(eta, nu, T, suite, seed=[5, r])
        e = run.errors(eta, nu)
        nees.append(np.einsum("ki,kij,kj->k", e, np.linalg.inv(run.P), e))
        for s in range(4):
            v = run.nis[:, s]
            v = v[np.isfinite(v)]
            nis[s].append(v[v <= gates[s]])          # the accepted innovations (the gate drops 1 in 1000 good ones)
    # the ensemble average of the 16-state NEES at each step, averaged over the run: if the filter is consistent
    # its expectation is 16, and it lies within the 95 % bounds of the average of 16 x 50 chi-square dof
    average = np.mean(nees, axis=0)
    lo, hi = chi2.ppf([0.025, 0.975], 16 * runs) / runs
    assert lo <= average.mean() <= hi, (average.mean(), lo, hi)
    # at most a few per cent of the single steps outside the per-step bounds (95 % expected inside)
    assert np.mean((average >= lo) & (average <= hi)) >= 0.85
    for s, dim in enumerate((3, 1, 3, 3)):
        v = np.concatenate(nis[s])
        assert len(v) > 5000
        # the mean NIS of a consistent filter is the dimension; 50 runs of correlated steps: within 3 %
        assert v.mean() == pytest.approx(dim, rel=0.03), (s, v.mean())


def test_a_delayed_fix_gives_the_estimate_of_the_same_fix_on_time(truth):
    eta, nu, T = truth
    late = SensorSuite()                                      # fixes at 1 Hz, 0.5 s late
    on_time = SensorSuite(usbl=dataclasses.replace(late.usbl, latency=0.0))
    a = run_navigation(eta, nu, T, late, seed=3)
    b = run_navigation(eta, nu, T, on_time, seed=3)           # the same draws, the fix processed when measured
    L = a.filter.latency_steps
    assert L == 5
    fixes = np.flatnonzero(a.noise.available[:, 3])
    assert len(fixes) == 201                                 # t = 0, 1, ..., 200 s
    # every step with no fix in flight (measured but not yet arrived) has the on-time filter's estimate
    in_flight = np.zeros(len(eta), dtype=bool)
    for j in fixes:
        in_flight[j:j + L] = True
    settled = ~in_flight
    assert settled.sum() > 900
    np.testing.assert_allclose(a.x[settled], b.x[settled], rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.P[settled], b.P[settled], rtol=0, atol=1e-9)
    # the NIS of each fix is recorded at its measurement step, as on time (the last fix arrives after the run)
    arrived = fixes[fixes + L < len(eta)]
    assert np.isnan(a.nis[fixes[-1], 3]) and len(arrived) == 200
    np.testing.assert_allclose(a.nis[arrived, 3], b.nis[arrived, 3], rtol=1e-9)
    # and while a fix is in flight the estimates do differ (the test is not of two equal filters)
    assert np.abs(a.x[in_flight, :3] - b.x[in_flight, :3]).max() > 1e-3


def test_a_scripted_outlier_is_rejected(truth):
    eta, nu, T = truth
    suite = SensorSuite(usbl=dataclasses.replace(SensorSuite().usbl, outlier_probability=0.0))
    filt = build_filter(suite, FilterSettings(), T)
    noise = realize(suite, len(eta), T, 11, filt.initial_std)
    k = 1000                                                 # a fix step (1 Hz at T = 0.1 s)
    assert noise.available[k, 3]
    clean = run_navigation(eta, nu, T, suite, noise=noise)
    noise.usbl_outlier[k] = True
    noise.usbl[k] = [2.0, -1.5, 0.5]                         # 10 m outlier std: the fix is 26 m off
    bad = run_navigation(eta, nu, T, suite, noise=noise)
    gate = chi2.ppf(0.999, 3)
    assert bad.nis[k, 3] > 100 * gate
    assert clean.nis[k, 3] <= gate
    dropped = dataclasses.replace(noise, available=noise.available.copy())
    dropped.available[k, 3] = False                          # the same run without that fix at all
    without = run_navigation(eta, nu, T, suite, noise=dropped)
    after = slice(k + filt.latency_steps, None)
    np.testing.assert_allclose(bad.x[after], without.x[after], rtol=0, atol=1e-12)
    assert np.abs(bad.x[after, :3] - clean.x[after, :3]).max() > 1e-4   # the fix, had it been good, mattered


def test_a_dvl_dropout_of_30_s_stays_inside_three_sigma_and_the_covariance_grows(truth):
    eta, nu, T = truth
    suite = SensorSuite()
    filt = build_filter(suite, FilterSettings(), T)
    start, stop = 800, 1100                                  # 30 s without the DVL
    ratios = []
    for seed in range(5):
        noise = realize(suite, len(eta), T, [21, seed], filt.initial_std)
        noise.available[start:stop, 2] = False
        run = run_navigation(eta, nu, T, suite, noise=noise)
        e = run.errors(eta, nu)
        sigma = np.sqrt(np.einsum("kii->ki", run.P[:, :3, :3]))
        ratios.append(np.abs(e[start:stop, :3]) / sigma[start:stop])
        sv = np.sqrt(np.einsum("kii->ki", run.P[:, 3:6, 3:6]))
        # the velocity's reported std grows while the DVL is out, and falls back once it returns
        assert np.all(sv[stop - 1, :2] > 3 * sv[start - 1, :2])
        assert np.all(sv[stop + 20, :2] < sv[stop - 1, :2] / 2)
        # the position's reported std grows too (the fixes alone hold it)
        assert np.all(sigma[stop - 1, :2] > 2 * sigma[start - 1, :2])
    r = np.concatenate(ratios)
    # inside 3 sigma as a Gaussian error is: beyond it at 0.27 % of the samples (1 % allowed), never far beyond
    assert np.mean(r > 3.0) <= 0.01 and r.max() <= 4.5, (np.mean(r > 3.0), r.max())


#: the numbers of each sensor that make it imperfect (the IMU and the AHRS's attitude are one record, ``ahrs``)
_IMPERFECTIONS = {
    "imu": ("ahrs", ("gyro_noise", "gyro_bias_walk", "gyro_bias", "accel_noise", "accel_bias_walk", "accel_bias")),
    "attitude": ("ahrs", ("attitude_noise", "heading_noise", "heading_error")),
    "depth": ("depth", ("noise", "resolution")),
    "dvl": ("dvl", ("noise", "noise_proportional", "dropout_probability")),
    "usbl": ("usbl", ("noise", "noise_per_range", "outlier_probability")),
}


def _better(sensors, k: float) -> SensorSuite:
    """The typical suite with the named sensors' every noise, bias, dropout and outlier scaled by k (0: ideal)."""
    typical, updates = SensorSuite(), {}
    for name in sensors:
        key, numbers = _IMPERFECTIONS[name]
        record = getattr(typical, key)
        updates.setdefault(key, {}).update({n: k * getattr(record, n) for n in numbers})
    return typical.replace(updates)


@pytest.mark.parametrize("sensors", [(n,) for n in _IMPERFECTIONS]
                         + [(a, b) for i, a in enumerate(_IMPERFECTIONS) for b in list(_IMPERFECTIONS)[i + 1:]]
                         + [tuple(_IMPERFECTIONS)], ids="+".join)
def test_sensors_made_ideal_are_the_limit_of_ever_better_ones(truth, sensors):
    """Noise -> 0 on each sensor, each pair and all: every run stays consistent (its errors within 8 sigma of its
    own covariance, no measurement of the better sensors gated out), and the estimate converges to the run with
    the ideal sensors as the noise does (the filter's floors, FilterSettings, keep it a filter)."""
    eta, nu, T = truth
    runs = {k: run_navigation(eta, nu, T, _better(sensors, k), seed=5) for k in (1e-2, 1e-4, 1e-6, 1e-8, 0.0)}
    column = {"attitude": 0, "imu": 0, "depth": 1, "dvl": 2, "usbl": 3}
    settled = int(round(20.0 / T))                   # after the initial error of 1 m and 0.02 rad is corrected
    for k, run in runs.items():
        e = run.errors(eta, nu)[settled:, :9]
        std = np.sqrt(np.einsum("kii->ki", run.P[settled:, :9, :9]))
        # a filter that collapsed was 1e5 sigma off; the heading with an ideal IMU and DVL peaks at 6.9 sigma (the
        # typical compass's slow error is then all that moves it: few independent samples, and its model's edge)
        assert np.all(np.isfinite(std)) and np.max(np.abs(e) / std) < 8.0, (k, np.max(np.abs(e) / std))
        for name in sensors:
            if name == "imu":
                continue
            i = column[name]
            made = np.isfinite(run.nis[:, i]).sum()
            rejected = np.sum(run.nis[:, i] > run.filter.gates[0 if i == 1 else 1])
            assert made > 50 and rejected <= 0.01 * made, (k, name, rejected, made)
    ideal = runs[0.0].eta_hat
    # the largest difference of position [m] or angle [rad] over the run, falling with the noise to nothing
    d = [np.abs(runs[k].eta_hat - ideal)[settled:].max() for k in (1e-2, 1e-4, 1e-6, 1e-8)]
    assert d[3] < d[2] < d[1] < d[0] and d[3] < 1e-5, d


def test_a_floor_must_be_a_positive_number():
    with pytest.raises(ConfigurationError, match="navigation.min_fix_noise = 0.0; allowed: a finite number > 0"):
        FilterSettings(min_fix_noise=0.0)


def test_the_shipped_sensor_file_is_the_default_suite_and_says_where_every_number_comes_from():
    typical = load_sensors("typical")
    assert typical == SensorSuite()
    assert len(typical.sources) == 25 and all(s.strip() for s in typical.sources.values())
    assert "Nortek DVL1000" in typical.sources["dvl.noise_proportional"]


def test_a_bad_sensor_file_names_its_key(tmp_path):
    from auvtrack.model.shipped import shipped_file

    text = shipped_file("sensors", "typical").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('gyro_noise = { value = 1.22e-4, unit = "rad/s/sqrt(Hz)"',
                                'gyro_noise = { value = 1.22e-4, unit = "deg/s"'))
    with pytest.raises(SensorFileError) as exc:
        load_sensors(bad)
    assert exc.value.field == "ahrs.gyro_noise" and "rad/s/sqrt(Hz)" in str(exc.value)
    bad.write_text(text.replace("max_altitude = { value = 75.0", "max_altitude = { value = -1.0"))
    with pytest.raises(SensorFileError, match="dvl.max_altitude"):
        load_sensors(bad)
    bad.write_text(text + "\n[sonar]\n")
    with pytest.raises(SensorFileError, match="sonar"):
        load_sensors(bad)
    with pytest.raises(SensorFileError, match="unknown sensor suite"):
        load_sensors("nosuch")


@pytest.mark.parametrize("updates, field", [
    ({"dvl": {"noise": -0.01}}, "dvl.noise"),
    ({"usbl": {"outlier_probability": 1.0}}, "usbl.outlier_probability"),
    ({"ahrs": {"gyro_noise": math.nan}}, "ahrs.gyro_noise"),
    ({"depth": {"rate": 0.0}}, "depth.rate"),
    ({"dvl": {"mounting": ((1, 0, 0), (0, 1, 0), (0, 0.5, 1))}}, "dvl.mounting"),
    ({"dvl": {"mounting": ((1, 0, 0), (0, 1, 0), (0, 0, -1))}}, "dvl.mounting"),     # a reflection
    ({"dvl": {"pings": 3}}, "dvl.pings"),
    ({"sonar": {}}, "sonar"),
    ({"ahrs": None}, "ahrs"),
])
def test_bad_sensor_settings_are_one_line_naming_the_key(updates, field):
    with pytest.raises(ConfigurationError) as exc:
        SensorSuite().replace(updates)
    assert exc.value.field == field and "\n" not in str(exc.value) and "allowed" in str(exc.value)


def test_a_rate_above_the_control_rate_or_a_latency_beyond_the_history_is_refused(truth):
    eta, nu, T = truth
    with pytest.raises(ConfigurationError, match="above the control rate") as exc:
        run_navigation(eta[:50], nu[:50], T, SensorSuite().replace({"usbl": {"rate": 20.0}}))
    assert exc.value.field == "usbl.rate"
    with pytest.raises(ConfigurationError, match="history") as exc:
        build_filter(SensorSuite().replace({"usbl": {"latency": 6.0}}), FilterSettings(history=5.0), T)
    assert exc.value.field == "usbl.latency"
    with pytest.raises(ConfigurationError) as exc:
        FilterSettings(gate=1.0)
    assert exc.value.field == "navigation.gate"


def test_sensors_sample_at_their_rate():
    # 4 Hz at T = 0.1 s: 4 samples a second, at steps 0, 3, 5, 8 (floor(k T rate) steps up)
    s = sample_steps(4.0, 0.1, 100)
    assert s.sum() == 40 and list(np.flatnonzero(s[:10])) == [0, 3, 5, 8]
    assert sample_steps(None, 0.1, 7).all() and sample_steps(10.0, 0.1, 30).all()
    assert sample_steps(1.0, 0.1, 100).sum() == 10
    assert DVL().rate == 4.0 and USBL().latency == 0.5
