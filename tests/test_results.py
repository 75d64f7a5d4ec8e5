"""Saved results: NetCDF and CSV round trips, attributes, atomic writes, ``auvtrack plot`` / ``compare``."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os

import numpy as np
import pytest
import xarray as xr

import auvtrack
from auvtrack.cli.main import main as cli_main
from auvtrack.cli import results as results_cli
from auvtrack.io import results as R
from auvtrack.sim.disturbances import paper_disturbance
from auvtrack.errors import AuvtrackError, ConfigurationError
from auvtrack.planning import paper_reference
from auvtrack.sim.engine import ObserverSettings, simulate

ARRAYS = ("t", "eta", "nu", "eta_d", "eta_d_dot", "eta_d_ddot", "tau", "d", "d_hat", "K_P", "K_D")
SCENARIO = {
    "name": "table-i",
    "waypoints": [[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 20.0, 0.0], [40.0, 60.0, 20.0, 0.4]],
    "T": 0.1,
    "observer": {"order": 4, "eigenvalues": None, "clutch": [10, 6.0]},
    "notes": "grüße, ψ_f = 0.9409 rad",
    "flags": [True, False],
}


def bits(a):
    """The IEEE bit patterns of a float array (distinguishes -0.0, NaN payloads)."""
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


@pytest.fixture(scope="module")
def geso_run(paper_auv):
    return simulate(paper_reference(), paper_auv, observer=ObserverSettings(), disturbance=paper_disturbance())


@pytest.fixture(scope="module")
def pd_run(paper_auv):
    return simulate(paper_reference(), paper_auv, disturbance=paper_disturbance())


@pytest.fixture(scope="module")
def diverged_run(paper_auv):
    res = simulate(paper_reference(), paper_auv, plant="rk4", law="paper", observer=ObserverSettings(eigenvalues=0.05),
                   disturbance=paper_disturbance())
    assert res.diverged and not np.all(np.isfinite(res.eta))     # precondition of the tests below
    return res


def assert_same_result(a, b):
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert y.dtype == np.float64, name
        assert x.shape == y.shape, name
        assert np.array_equal(bits(x), bits(y)), f"{name} differs after the round trip"
    for name in ("T", "plant", "steps", "diverged", "message", "wall_seconds", "settings"):
        assert getattr(a, name) == getattr(b, name), name


# ---------------------------------------------------------------------------------------------
# NetCDF round trip
# ---------------------------------------------------------------------------------------------


def test_netcdf_round_trip_is_bit_for_bit(tmp_path, geso_run):
    path = R.save_result(geso_run, tmp_path / "run.nc", scenario=SCENARIO)
    assert path == tmp_path / "run.nc"
    loaded = R.load_result(path)
    assert_same_result(geso_run, loaded)
    # the observer design comes back exactly, field by field
    assert loaded.observer is not None
    for f in dataclasses.fields(geso_run.observer):
        x, y = getattr(geso_run.observer, f.name), getattr(loaded.observer, f.name)
        if isinstance(x, np.ndarray):
            assert x.dtype == y.dtype and np.array_equal(x, y), f.name
        else:
            assert x == y, f.name
    assert loaded.observer.q_index == 2 and loaded.observer.q_scale == geso_run.observer.q_scale
    # derived quantities agree as well (error wraps angles, nu_d transforms the reference)
    assert np.array_equal(loaded.error, geso_run.error)
    assert np.array_equal(loaded.nu_d, geso_run.nu_d)
    assert loaded.metrics() == geso_run.metrics()


def test_reloaded_run_plots_the_geso_estimate(tmp_path, geso_run):
    from auvtrack.plots import figures as F

    loaded = R.load_result(R.save_result(geso_run, tmp_path / "run.nc"))
    fig = F.plot_control_input(loaded, "reloaded")
    labels = {line.get_label() for ax in fig.axes for line in ax.get_lines()}
    F.plt.close(fig)
    assert "d estimate (GESO)" in labels
    # the estimate drawn is the stored one: X channel of the first axis
    line = next(ln for ln in fig.axes[0].get_lines() if ln.get_label() == "d estimate (GESO)")
    assert np.array_equal(line.get_ydata(), geso_run.d_hat[:, 0])


def test_run_without_observer_round_trips_with_observer_none(tmp_path, pd_run):
    path = R.save_result(pd_run, tmp_path / "pd.nc")
    loaded = R.load_result(path)
    assert_same_result(pd_run, loaded)
    assert loaded.observer is None
    meta = R.load_metadata(path)
    assert meta["observer"] is None and meta["scenario"] is None
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert ds.attrs["observer"] == "none"
        assert "scenario" not in ds.attrs
        assert np.all(ds["d_hat"].values == 0.0)          # PD only: no estimate
        assert np.abs(ds["d"].values[:, 0]).max() > 9.0    # the paper's 10 N surge disturbance


def test_diverged_run_round_trips_with_flag_message_and_nan(tmp_path, diverged_run):
    path = R.save_result(diverged_run, tmp_path / "diverged.nc")
    loaded = R.load_result(path)
    assert_same_result(diverged_run, loaded)
    assert loaded.diverged is True
    assert loaded.message == diverged_run.message and loaded.message.startswith("diverged at t = ")
    assert np.array_equal(np.isnan(loaded.eta), np.isnan(diverged_run.eta))
    assert np.isnan(loaded.eta[-1]).all() and np.isfinite(loaded.eta[:-1]).all()
    assert loaded.steps == diverged_run.steps == len(loaded.tau)
    with xr.open_dataset(path, engine="h5netcdf") as ds:
        assert int(ds.attrs["diverged"]) == 1
        assert int(ds.attrs["steps"]) == diverged_run.steps


def test_attributes_units_and_layout(tmp_path, geso_run):
    path = R.save_result(geso_run, tmp_path / "run.nc", scenario=SCENARIO)
    with xr.open_dataset(path, engine="h5netcdf", decode_times=False) as ds:
        n = geso_run.steps
        assert dict(ds.sizes) == {"time": n + 1, "step": n, "dof": 6, "nv": 2}
        assert list(ds["dof"].values) == ["x", "y", "z", "phi", "theta", "psi"]
        a = ds.attrs
        assert a["auvtrack_version"] == auvtrack.__version__
        assert a["Conventions"] == "CF-1.10"
        assert a["plant"] == "euler" and a["T"] == 0.1 and int(a["diverged"]) == 0
        assert a["message"] == "completed"
        assert "auvtrack" in a["history"] and a["title"].endswith("scenario table-i")
        assert json.loads(a["settings"]) == geso_run.settings
        assert json.loads(a["scenario"]) == SCENARIO
        obs = json.loads(a["observer"])
        assert obs["order"] == 4 and obs["last_row"] == "integrator" and obs["model"] == "position"
        assert obs["eigenvalues_real"] == geso_run.observer.eigenvalues.real.tolist()
        assert obs["eigenvalues_imag"] == [0.0] * 6
        assert ds["time"].attrs["units"] == "s" and ds["time"].attrs["standard_name"] == "time"
        assert ds["step"].attrs["units"] == "s"
        assert ds["eta"].attrs["units_per_dof"] == "m, m, m, rad, rad, rad"
        assert ds["nu"].attrs["units_per_dof"] == "m s-1, m s-1, m s-1, rad s-1, rad s-1, rad s-1"
        assert ds["nu"].attrs["components"] == "u, v, w, p, q, r"
        assert ds["eta_d_ddot"].attrs["units_per_dof"].startswith("m s-2")
        assert ds["tau"].attrs["units_per_dof"] == "N, N, N, N m, N m, N m"
        assert ds["tau"].attrs["components"] == "X, Y, Z, K, M, N"
        assert ds["K_P"].attrs["units"] == "s-2" and ds["K_D"].attrs["units"] == "s-1"
        # the paper's gains for lambda = 0.95, T = 0.1 s: K_P = 0.25, K_D = 1 (section VI)
        np.testing.assert_allclose(ds["K_P"].values, 0.25, rtol=1e-12)
        np.testing.assert_allclose(ds["K_D"].values, 1.0, rtol=1e-12)
        for name in ("eta", "nu", "eta_d", "eta_d_dot", "eta_d_ddot", "tau", "d", "d_hat"):
            assert ds[name].attrs["long_name"], name
            assert "_FillValue" not in ds[name].encoding, name
        assert ds["tau"].dims == ("step", "dof") and ds["eta"].dims == ("time", "dof")
        # each step is the interval [t_k, t_k+1] over which tau(k) is held
        assert ds["step"].attrs["bounds"] == "step_bounds"
        assert np.array_equal(ds["step_bounds"].values[:, 0], geso_run.t[:-1])
        assert np.array_equal(ds["step_bounds"].values[:, 1], geso_run.t[1:])
        # the file's own coordinates agree with the result's arrays
        assert np.array_equal(ds["eta"].sel(dof="psi").values, geso_run.eta[:, 5])


def test_metadata_decodes_scenario_with_numpy_values(tmp_path, pd_run):
    scenario = {"waypoints": np.array([[0.0, 0.0, 0.0], [1.5, -2.0, 3.25]]), "speed": np.float64(0.4),
                "count": np.int64(3)}
    path = R.save_result(pd_run, tmp_path / "s.nc", scenario=scenario)
    meta = R.load_metadata(path)
    assert meta["scenario"] == {"waypoints": [[0.0, 0.0, 0.0], [1.5, -2.0, 3.25]], "speed": 0.4, "count": 3}
    assert meta["diverged"] is False and meta["steps"] == pd_run.steps
    np.testing.assert_array_equal(R.scenario_waypoints(meta["scenario"]), scenario["waypoints"])


def test_scenario_that_json_cannot_store_is_refused(tmp_path, pd_run):
    with pytest.raises(ConfigurationError, match="scenario cannot be stored as JSON.*object"):
        R.save_result(pd_run, tmp_path / "s.nc", scenario={"bad": object()})
    assert list(tmp_path.iterdir()) == []


def test_to_dataset_refuses_inconsistent_result(geso_run):
    broken = dataclasses.replace(geso_run, tau=geso_run.tau[:-1])
    with pytest.raises(ConfigurationError, match=r"result.tau must have shape \(5846, 6\).*\(5845, 6\)"):
        R.to_dataset(broken)
    with pytest.raises(ConfigurationError, match="result.steps = 3"):
        R.to_dataset(dataclasses.replace(geso_run, steps=3))


# ---------------------------------------------------------------------------------------------
# Bad files
# ---------------------------------------------------------------------------------------------


def test_missing_file_names_the_file(tmp_path):
    missing = tmp_path / "nowhere.nc"
    with pytest.raises(R.ResultsFileError, match=r"nowhere\.nc.*does not exist"):
        R.load_result(missing)
    assert issubclass(R.ResultsFileError, AuvtrackError) and issubclass(R.ResultsFileError, ValueError)


def test_garbage_file_is_not_netcdf(tmp_path):
    garbage = tmp_path / "garbage.nc"
    garbage.write_bytes(b"this is not a NetCDF file\n" * 20)
    with pytest.raises(R.ResultsFileError, match=r"garbage\.nc.*not a readable NetCDF-4 file"):
        R.load_result(garbage)
    with pytest.raises(R.ResultsFileError, match="garbage.nc"):
        R.load_metadata(garbage)


def test_netcdf_missing_variables_names_them(tmp_path, geso_run):
    path = tmp_path / "partial.nc"
    R.to_dataset(geso_run).drop_vars(["tau", "d_hat"]).to_netcdf(path, engine="h5netcdf")
    with pytest.raises(R.ResultsFileError, match=r"partial\.nc.*missing variables \['tau', 'd_hat'\]"):
        R.load_result(path)
    other = tmp_path / "other.nc"
    xr.Dataset({"x": ("a", np.arange(3.0))}).to_netcdf(other, engine="h5netcdf")
    with pytest.raises(R.ResultsFileError, match=r"other\.nc' is not an auvtrack results file.*'eta'.*"
                                                 r"global attributes \['T'"):
        R.load_result(other)


def test_inconsistent_or_newer_file_is_refused(tmp_path, pd_run):
    ds = R.to_dataset(pd_run)
    ds.attrs["steps"] = 7
    ds.to_netcdf(tmp_path / "steps.nc", engine="h5netcdf")
    with pytest.raises(R.ResultsFileError, match="steps = 7 but time has"):
        R.load_result(tmp_path / "steps.nc")
    ds = R.to_dataset(pd_run)
    ds.attrs["auvtrack_results_format"] = np.int32(R.FORMAT_VERSION + 1)
    ds.to_netcdf(tmp_path / "newer.nc", engine="h5netcdf")
    with pytest.raises(R.ResultsFileError, match="results format 2 is newer"):
        R.load_result(tmp_path / "newer.nc")
    ds = R.to_dataset(pd_run)
    ds.attrs["settings"] = "{not json"
    ds.to_netcdf(tmp_path / "json.nc", engine="h5netcdf")
    with pytest.raises(R.ResultsFileError, match="'settings' is not valid JSON"):
        R.load_result(tmp_path / "json.nc")
    # reordered degrees of freedom would silently swap columns: refused
    ds = R.to_dataset(pd_run).assign_coords(dof=["y", "x", "z", "phi", "theta", "psi"])
    ds.to_netcdf(tmp_path / "dof.nc", engine="h5netcdf")
    with pytest.raises(R.ResultsFileError, match=r"coordinate 'dof' is \['y', 'x'"):
        R.load_result(tmp_path / "dof.nc")


# ---------------------------------------------------------------------------------------------
# Atomic writes
# ---------------------------------------------------------------------------------------------


class WriteFailure(RuntimeError):
    pass


def test_failed_netcdf_write_leaves_no_file(tmp_path, monkeypatch, geso_run):
    def failing(self, path, *args, **kwargs):
        with open(path, "wb") as f:            # half a file, then the failure
            f.write(b"\x89HDF\r\n\x1a\n partial")
        raise WriteFailure("disk full")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", failing)
    with pytest.raises(WriteFailure):
        R.save_result(geso_run, tmp_path / "run.nc")
    assert list(tmp_path.iterdir()) == []


def test_failed_netcdf_write_keeps_the_old_file(tmp_path, monkeypatch, pd_run, geso_run):
    target = R.save_result(pd_run, tmp_path / "run.nc")
    old = target.read_bytes()

    def failing(self, path, *args, **kwargs):
        with open(path, "wb") as f:
            f.write(b"partial")
        raise WriteFailure("interrupted")

    monkeypatch.setattr(xr.Dataset, "to_netcdf", failing)
    with pytest.raises(WriteFailure):
        R.save_result(geso_run, target)
    assert [p.name for p in tmp_path.iterdir()] == ["run.nc"]
    assert target.read_bytes() == old
    monkeypatch.undo()
    assert R.load_result(target).observer is None          # still the PD run


def test_failed_csv_write_keeps_the_old_file(tmp_path, monkeypatch, pd_run, geso_run):
    target = R.save_csv(pd_run, tmp_path / "run.csv")
    old = target.read_bytes()
    calls = {"n": 0}

    def failing_repr(x):
        calls["n"] += 1
        if calls["n"] > 1000:                  # some rows are written, then the failure
            raise WriteFailure("disk full")
        return repr(x)

    monkeypatch.setattr(R, "repr", failing_repr, raising=False)
    with pytest.raises(WriteFailure):
        R.save_csv(geso_run, target)
    assert calls["n"] > 1000
    assert [p.name for p in tmp_path.iterdir()] == ["run.csv"]
    assert target.read_bytes() == old


# ---------------------------------------------------------------------------------------------
# CSV
# ---------------------------------------------------------------------------------------------


def read_csv(path):
    with open(path, newline="", encoding="utf-8") as f:
        rows = list(csv.reader(f))
    return rows[0], rows[1:], np.genfromtxt(path, delimiter=",", skip_header=1)


def test_csv_header_and_values(tmp_path, geso_run):
    header, rows, table = read_csv(R.save_csv(geso_run, tmp_path / "run.csv"))
    assert len(header) == 49 and tuple(header) == R.CSV_COLUMNS
    assert header[:8] == ["t [s]", "x [m]", "y [m]", "z [m]", "phi [rad]", "theta [rad]", "psi [rad]", "u [m/s]"]
    assert header[13] == "x_d [m]" and header[25] == "x_d_ddot [m/s^2]"
    assert header[31] == "tau_X [N]" and header[34] == "tau_K [N m]" and header[-1] == "d_hat_N [N m]"
    n = geso_run.steps
    assert table.shape == (n + 1, 49)
    blocks = [geso_run.t[:, None], geso_run.eta, geso_run.nu, geso_run.eta_d, geso_run.eta_d_dot,
              geso_run.eta_d_ddot]
    expected = np.hstack(blocks)
    np.testing.assert_allclose(table[:, :31], expected, rtol=1e-15, atol=0)
    assert np.array_equal(bits(table[:, :31]), bits(expected))                 # repr is exact
    held = np.hstack([geso_run.tau, geso_run.d, geso_run.d_hat])
    assert np.array_equal(bits(table[:-1, 31:]), bits(held))
    # no interval starts at the last sample: its tau, d, d_hat fields are empty
    assert rows[-1][31:] == [""] * 18 and all(rows[-1][:31])
    assert all(len(r) == 49 for r in rows)


def test_csv_of_diverged_run_keeps_nan(tmp_path, diverged_run):
    _header, rows, table = read_csv(R.save_csv(diverged_run, tmp_path / "div.csv"))
    assert table.shape == (diverged_run.steps + 1, 49)
    assert rows[-1][1:7] == ["nan"] * 6
    assert np.array_equal(np.isnan(table[:, 1:7]), np.isnan(diverged_run.eta))
    assert np.array_equal(table[:-1, 1:7], diverged_run.eta[:-1])
    assert np.array_equal(table[:-1, 31:37], diverged_run.tau)


# ---------------------------------------------------------------------------------------------
# Metrics table and way-points
# ---------------------------------------------------------------------------------------------


def table_row(text, label):
    line = [ln for ln in text.splitlines() if ln.startswith(label)]
    assert len(line) == 1, label
    return line[0][len(label):].split()


def test_compare_metrics_table(geso_run, pd_run, diverged_run):
    text = R.compare_metrics({"geso": geso_run, "pd": pd_run, "rk4": diverged_run})
    assert text.splitlines()[0].split() == ["metric", "geso", "pd", "rk4"]
    mg, mp = geso_run.metrics(), pd_run.metrics()
    assert table_row(text, "max position error [m]")[:2] == [f"{mg['max_position_error_m']:.4g}",
                                                             f"{mp['max_position_error_m']:.4g}"]
    assert table_row(text, "RMS position error [m]")[1] == f"{mp['rms_position_error_m']:.4g}"
    assert table_row(text, "max yaw error [rad]")[1] == f"{mp['max_orientation_error_rad'][2]:.4g}"
    assert table_row(text, "max |tau_N| [N m]")[0] == f"{np.abs(geso_run.tau[:, 5]).max():.4g}"
    assert table_row(text, "steps") == [str(geso_run.steps), str(pd_run.steps), str(diverged_run.steps)]
    assert table_row(text, "diverged") == ["no", "no", "yes"]
    # a run that blew up reports its errors up to the last sound state, finite
    md = diverged_run.metrics()
    assert table_row(text, "max position error [m]")[2] == f"{md['max_position_error_m']:.4g}"
    assert np.isfinite(md["max_position_error_m"])
    # the GESO removes most of the PD error under the disturbance (section VI)
    assert mg["max_position_error_m"] < 0.1 * mp["max_position_error_m"]
    with pytest.raises(ConfigurationError, match="at least one run"):
        R.compare_metrics({})


def test_scenario_waypoints():
    w = R.scenario_waypoints(SCENARIO)
    np.testing.assert_array_equal(w, [[0, 0, 0], [0, 0, 20], [40, 60, 20]])
    w = R.scenario_waypoints({"way_points": [{"x": 1, "y": 2, "z": 3}]})
    np.testing.assert_array_equal(w, [[1, 2, 3]])
    assert R.scenario_waypoints(None).shape == (0, 3)
    assert R.scenario_waypoints({"name": "x"}).shape == (0, 3)
    with pytest.raises(ConfigurationError, match="way-points"):
        R.scenario_waypoints({"waypoints": [[1, 2]]})
    with pytest.raises(ConfigurationError, match="way-points"):
        R.scenario_waypoints({"waypoints": [["a", 2, 3]]})


# ---------------------------------------------------------------------------------------------
# Commands
# ---------------------------------------------------------------------------------------------


def own_parser():
    parser = argparse.ArgumentParser(prog="auvtrack")
    sub = parser.add_subparsers(dest="command")
    results_cli.add_parser(sub)
    return parser


@pytest.fixture
def main():
    """The ``auvtrack`` command line."""
    return cli_main


def is_png(path):
    return path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 10_000


def test_plot_command_writes_six_figures(tmp_path, capsys, geso_run, main):
    nc = R.save_result(geso_run, tmp_path / "geso.nc", scenario=SCENARIO)
    out = tmp_path / "figs"
    assert main(["plot", str(nc), "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(results_cli.PLOT_FIGURES)
    assert all(is_png(out / name) for name in results_cli.PLOT_FIGURES)
    text = capsys.readouterr().out
    assert "wrote 6 figures" in text and "path.png" in text
    assert table_row(text, "max position error [m]") == [f"{geso_run.metrics()['max_position_error_m']:.4g}"]
    assert table_row(text, "steps") == [str(geso_run.steps)]
    assert "no scenario way-points" not in text


def test_plot_command_through_own_parser_and_default_folder(tmp_path, capsys, diverged_run):
    nc = R.save_result(diverged_run, tmp_path / "div.nc")
    args = own_parser().parse_args(["plot", str(nc)])
    assert args.func is results_cli.run_plot
    assert results_cli.run(args) == 0
    out = tmp_path / "div_figures"
    assert all(is_png(out / name) for name in results_cli.PLOT_FIGURES)
    text = capsys.readouterr().out
    assert diverged_run.message.split(" (step")[0] in text and "no scenario way-points" in text
    assert table_row(text, "diverged") == ["yes"]


def test_compare_command_table_and_overlays(tmp_path, capsys, pd_run, geso_run, main):
    a = R.save_result(pd_run, tmp_path / "a" / "run.nc")
    b = R.save_result(geso_run, tmp_path / "b" / "run.nc")
    out = tmp_path / "cmp"
    assert main(["compare", str(a), str(b), "--labels", "PD", "GESO", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.splitlines()[2].split() == ["metric", "PD", "GESO"]
    assert table_row(text, "max position error [m]") == [f"{pd_run.metrics()['max_position_error_m']:.4g}",
                                                          f"{geso_run.metrics()['max_position_error_m']:.4g}"]
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(f"compare_{q}.png" for q in results_cli.QUANTITY_TITLES)
    assert all(is_png(out / n) for n in names)
    # same file names in two folders: the labels default to the paths
    args = own_parser().parse_args(["compare", str(a), str(b)])
    assert args.func is results_cli.run_compare and results_cli.run(args) == 0
    assert text != (text2 := capsys.readouterr().out) and str(a) in text2.splitlines()[2]


def test_commands_report_bad_input_in_one_line(tmp_path, capsys, pd_run, main):
    garbage = tmp_path / "garbage.nc"
    garbage.write_text("not netcdf")
    good = R.save_result(pd_run, tmp_path / "good.nc")
    cases = [
        (["plot", str(tmp_path / "missing.nc")], r"missing\.nc' does not exist"),
        (["plot", str(garbage)], r"garbage\.nc' is not a readable NetCDF-4 file"),
        (["compare", str(good), str(garbage)], r"garbage\.nc' is not a readable NetCDF-4 file"),
        (["compare", str(good)], "compare needs two or more results files, got 1"),
        (["compare", str(good), str(good), "--labels", "only"], "got 1 label"),
    ]
    import re

    for argv, pattern in cases:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith(f"auvtrack {argv[0]}: error: "), err
        assert re.search(pattern, err), (argv, err)
        assert "Traceback" not in err and err.count("\n") == 1
    assert not (tmp_path / "missing_figures").exists()
    assert sorted(os.listdir(tmp_path)) == ["garbage.nc", "good.nc"]
