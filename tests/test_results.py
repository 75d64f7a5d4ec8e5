"""Saved results: NetCDF and CSV round trips, attributes, atomic writes, ``auvtrack plot`` / ``compare``."""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import warnings

import numpy as np
import pytest
import xarray as xr

import auvtrack
from auvtrack.cli import results as results_cli
from auvtrack.cli.main import main as cli_main
from auvtrack.errors import AuvtrackError, ConfigurationError
from auvtrack.io import results as R
from auvtrack.planning import paper_reference
from auvtrack.sim.disturbances import paper_disturbance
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
        assert all(np.all(ds[f"d_hat_{c}"].values == 0.0) for c in "XYZKMN")   # PD only: no estimate
        assert np.abs(ds["d_X"].values).max() > 9.0        # the paper's 10 N surge disturbance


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
        assert dict(ds.sizes) == {"t": n + 1, "step": n, "dof": 6, "nv": 2}
        assert list(ds["dof_label"].values) == ["x", "y", "z", "phi", "theta", "psi"]
        a = ds.attrs
        assert a["auvtrack_version"] == auvtrack.__version__
        assert a["Conventions"] == "CF-1.10"
        assert int(a["auvtrack_results_format"]) == 2
        assert a["plant"] == "euler" and a["T"] == 0.1 and int(a["diverged"]) == 0
        assert a["message"] == "completed"
        assert "auvtrack" in a["history"] and a["title"].endswith("scenario table-i")
        assert json.loads(a["settings"]) == geso_run.settings
        assert json.loads(a["scenario"]) == SCENARIO
        obs = json.loads(a["observer"])
        assert obs["order"] == 4 and obs["last_row"] == "integrator" and obs["model"] == "position"
        assert obs["eigenvalues_real"] == geso_run.observer.eigenvalues.real.tolist()
        assert obs["eigenvalues_imag"] == [0.0] * 6
        assert ds["t"].attrs["units"] == "s" and ds["step"].attrs["units"] == "s"
        # one variable per component, one unit each (the units of the paper's quantities)
        expected_units = {
            "eta": ("m",) * 3 + ("rad",) * 3, "eta_d": ("m",) * 3 + ("rad",) * 3,
            "nu": ("m s-1",) * 3 + ("rad s-1",) * 3, "eta_d_dot": ("m s-1",) * 3 + ("rad s-1",) * 3,
            "eta_d_ddot": ("m s-2",) * 3 + ("rad s-2",) * 3,
            "tau": ("N",) * 3 + ("N m",) * 3, "d": ("N",) * 3 + ("N m",) * 3, "d_hat": ("N",) * 3 + ("N m",) * 3,
        }
        components = {"nu": "u v w p q r", "tau": "X Y Z K M N", "d": "X Y Z K M N", "d_hat": "X Y Z K M N"}
        seen = set()
        for vector, units in expected_units.items():
            source = getattr(geso_run, vector)
            for i, (c, u) in enumerate(zip(components.get(vector, "x y z phi theta psi").split(), units)):
                var = ds[f"{vector}_{c}"]
                seen.add(var.name)
                assert var.attrs["units"] == u, var.name
                assert var.attrs["long_name"], var.name
                assert "_FillValue" not in var.encoding, var.name
                assert var.dims == (("step",) if vector in ("tau", "d", "d_hat") else ("t",)), var.name
                assert np.array_equal(bits(var.values), bits(source[:, i])), var.name
        assert seen == set(R.VARIABLES) and len(seen) == 48
        assert not any("units_per_dof" in v.attrs for v in ds.variables.values())
        # standard names only where CF has one for the quantity (SNAME signs of the Euler angles)
        names = {v: ds[v].attrs["standard_name"] for v in ds.variables if "standard_name" in ds[v].attrs}
        assert names == {"eta_phi": "platform_roll_starboard_down", "eta_theta": "platform_pitch_fore_up",
                         "eta_psi": "platform_orientation"}
        assert ds["K_P"].attrs["units"] == "s-2" and ds["K_D"].attrs["units"] == "s-1"
        # the paper's gains for lambda = 0.95, T = 0.1 s: K_P = 0.25, K_D = 1 (section VI)
        np.testing.assert_allclose(ds["K_P"].values, 0.25, rtol=1e-12)
        np.testing.assert_allclose(ds["K_D"].values, 1.0, rtol=1e-12)
        assert ds["step"].attrs["bounds"] == "step_bounds"
        assert np.array_equal(ds["step"].values, geso_run.t[:-1])
        assert np.array_equal(ds["step_bounds"].values[:, 0], geso_run.t[:-1])
        assert np.array_equal(ds["step_bounds"].values[:, 1], geso_run.t[1:])
        assert np.array_equal(ds["t"].values, geso_run.t)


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
# CF conventions: units, standard names, the IOOS compliance checker
# ---------------------------------------------------------------------------------------------


def cf_failures(path):
    """Failed checks of the IOOS compliance checker's CF suite at the version the file declares.

    Returns (suite name, [(priority, section, messages)], {check: exception}); priority 3 is
    an error, 2 a warning, 1 information.
    """
    from compliance_checker.runner import CheckSuite

    with xr.open_dataset(path, engine="h5netcdf", decode_times=False) as ds:
        conventions = ds.attrs["Conventions"]
    assert conventions.startswith("CF-"), conventions
    suite = "cf:" + conventions[3:]
    cs = CheckSuite()
    with warnings.catch_warnings():        # the checker's own deprecation notices about its other suites
        warnings.simplefilter("ignore", DeprecationWarning)
        cs.load_all_available_checkers()
    assert suite in cs.checkers, f"the checker has no suite {suite} (it has {sorted(cs.checkers)})"
    nc = cs.load_dataset(str(path))
    try:
        groups, exceptions = cs.run_all(nc, [suite], skip_checks=[])[suite]
    finally:
        nc.close()

    def failed(results):
        out = []
        for r in results:
            out += failed(r.children or [])
            if r.value is not None and r.value[0] < r.value[1]:
                out.append((r.weight, r.name, list(r.msgs)))
        return out

    return suite, failed(groups), {name: repr(exc) for name, (exc, _tb) in exceptions.items()}


def write_format_1(result, path, scenario=None):
    """A results file of format 1 (6-vectors on a dof axis with ``units_per_dof``), written like its writer did."""
    t = result.t
    series = {"eta": ("time", "m, m, m, rad, rad, rad"), "nu": ("time", "m s-1, m s-1, m s-1, rad s-1, rad s-1, rad s-1"),
              "eta_d": ("time", "m, m, m, rad, rad, rad"),
              "eta_d_dot": ("time", "m s-1, m s-1, m s-1, rad s-1, rad s-1, rad s-1"),
              "eta_d_ddot": ("time", "m s-2, m s-2, m s-2, rad s-2, rad s-2, rad s-2"),
              "tau": ("step", "N, N, N, N m, N m, N m"), "d": ("step", "N, N, N, N m, N m, N m"),
              "d_hat": ("step", "N, N, N, N m, N m, N m")}
    data = {name: ((dim, "dof"), getattr(result, name), {"long_name": name, "units_per_dof": units})
            for name, (dim, units) in series.items()}
    data["K_P"] = (("dof",), result.K_P, {"units": "s-2"})
    data["K_D"] = (("dof",), result.K_D, {"units": "s-1"})
    data["step_bounds"] = (("step", "nv"), np.column_stack([t[:-1], t[1:]]),
                           {"long_name": "sampling interval [t_k, t_k+1] of each step", "units": "s"})
    coords = {"time": ("time", t, {"standard_name": "time", "units": "s", "axis": "T"}),
              "step": ("step", t[:-1], {"long_name": "start t_k of the interval", "units": "s",
                                        "bounds": "step_bounds"}),
              "dof": ("dof", np.array(["x", "y", "z", "phi", "theta", "psi"], dtype=object), {})}
    o = result.observer
    observer = "none" if o is None else json.dumps({
        "order": o.order, "T": o.T, "last_row": o.last_row, "model": o.model,
        "eigenvalues_real": np.real(o.eigenvalues).tolist(), "eigenvalues_imag": np.imag(o.eigenvalues).tolist(),
        "A_s": o.A_s.tolist(), "B_s": o.B_s.tolist(), "L_s": o.L_s.tolist(), "L": o.L.tolist(),
        "placed_polynomial": o.placed_polynomial.tolist()})
    attrs = {"Conventions": "CF-1.10", "title": "format 1 run", "auvtrack_results_format": np.int32(1),
             "T": result.T, "plant": result.plant, "steps": np.int64(result.steps),
             "diverged": np.int8(result.diverged), "message": result.message, "wall_seconds": result.wall_seconds,
             "settings": json.dumps(result.settings), "observer": observer}
    if scenario is not None:
        attrs["scenario"] = json.dumps(scenario)
    ds = xr.Dataset(data, coords=coords, attrs=attrs)
    ds.to_netcdf(path, engine="h5netcdf", encoding={v: {"_FillValue": None} for v in ds.variables
                                                     if ds[v].dtype.kind == "f"})
    return path


@pytest.mark.slow
@pytest.mark.parametrize("run", ["geso_run", "pd_run", "diverged_run"])
def test_written_file_passes_the_cf_checker(tmp_path, request, run):
    result = request.getfixturevalue(run)
    path = R.save_result(result, tmp_path / "run.nc", scenario=SCENARIO)
    suite, failures, exceptions = cf_failures(path)
    assert suite == "cf:1.10"
    assert failures == [], failures              # no error, no warning, no information item
    assert exceptions == {}


def test_format_1_file_fails_the_cf_checker_on_units(tmp_path, pd_run):
    """The check can fail: the old layout's time (standard name time, units s) is an error in CF 3.1/4.4."""
    _suite, failures, _exc = cf_failures(write_format_1(pd_run, tmp_path / "v1.nc"))
    errors = {(section, msg) for priority, section, msgs in failures if priority == 3 for msg in msgs}
    assert ("§3.1 Units", "time must be in a valid units format <unit> since <epoch> not s") in errors
    assert any(section == "§4.4 Time Coordinate" for section, _ in errors)


@pytest.mark.parametrize("change, message", [
    # a mixed unit string in `units` is no UDUNITS unit
    (lambda ds: ds["eta_x"].attrs.update(units="m, m, m, rad, rad, rad"),
     'units for eta_x, "m, m, m, rad, rad, rad" are not recognized by UDUNITS'),
    # an angle in metres contradicts its standard name
    (lambda ds: ds["eta_phi"].attrs.update(units="m"), 'Units "m" for variable eta_phi must be convertible'),
    # no units at all
    (lambda ds: ds["eta_theta"].attrs.pop("units"), "eta_theta"),
])
def test_cf_checker_catches_unit_errors_in_the_new_layout(tmp_path, pd_run, change, message):
    ds = R.to_dataset(pd_run)
    change(ds)
    path = tmp_path / "bad.nc"
    ds.to_netcdf(path, engine="h5netcdf", encoding=R._encoding(ds))
    _suite, failures, _exc = cf_failures(path)
    units_errors = [m for p, section, msgs in failures if p == 3 and section == "§3.1 Units" for m in msgs]
    assert any(message in m for m in units_errors), failures


def test_units_are_udunits_and_consistent_with_the_physics(tmp_path, geso_run):
    """Units parsed by UDUNITS (cf_units): derivatives divide by s, forces are kg m s-2, moments N m."""
    import cf_units

    path = R.save_result(geso_run, tmp_path / "run.nc")
    with xr.open_dataset(path, engine="h5netcdf", decode_times=False) as ds:
        unit = {name: cf_units.Unit(ds[name].attrs["units"]) for name in R.VARIABLES}
    s = cf_units.Unit("s")
    for c in ("x", "y", "z"):
        assert unit[f"eta_{c}"].convert(1000.0, "km") == pytest.approx(1.0, rel=1e-15)
        assert unit[f"eta_d_{c}"] == unit[f"eta_{c}"]
        assert unit[f"eta_d_dot_{c}"] == unit[f"eta_d_{c}"] / s
        assert unit[f"eta_d_ddot_{c}"] == unit[f"eta_d_{c}"] / (s * s)
    for c in ("phi", "theta", "psi"):
        assert unit[f"eta_{c}"].convert(np.pi, "degree") == pytest.approx(180.0, rel=1e-15)
        assert unit[f"eta_d_dot_{c}"] == unit[f"eta_d_{c}"] / s
        assert unit[f"eta_d_ddot_{c}"] == unit[f"eta_d_{c}"] / (s * s)
    for c in "uvw":
        assert unit[f"nu_{c}"] == unit["eta_x"] / s
    for c in "pqr":
        assert unit[f"nu_{c}"] == unit["eta_phi"] / s
    newton = cf_units.Unit("kg m s-2")
    for prefix in ("tau", "d", "d_hat"):
        for c in "XYZ":
            assert unit[f"{prefix}_{c}"] == newton
        for c in "KMN":
            assert unit[f"{prefix}_{c}"] == newton * cf_units.Unit("m")


def test_standard_names_are_in_the_cf_table_with_convertible_units(tmp_path, geso_run):
    import importlib.resources
    import xml.etree.ElementTree as ET

    import cf_units

    table = importlib.resources.files("compliance_checker") / "data" / "cf-standard-name-table.xml"
    root = ET.fromstring(table.read_bytes())
    canonical = {e.get("id"): e.findtext("canonical_units") for e in root.iter("entry")}
    path = R.save_result(geso_run, tmp_path / "run.nc")
    with xr.open_dataset(path, engine="h5netcdf", decode_times=False) as ds:
        named = {v: ds[v].attrs for v in ds.variables if "standard_name" in ds[v].attrs}
    assert named, "no variable has a standard name"
    for name, attrs in named.items():
        sn = attrs["standard_name"]
        assert sn in canonical, f"{name}: {sn!r} is not in the CF standard name table"
        assert cf_units.Unit(attrs["units"]).is_convertible(cf_units.Unit(canonical[sn])), name


@pytest.mark.parametrize("run", ["geso_run", "diverged_run"])
def test_format_1_file_loads_to_the_same_result(tmp_path, request, run):
    result = request.getfixturevalue(run)
    path = write_format_1(result, tmp_path / "v1.nc", scenario=SCENARIO)
    with xr.open_dataset(path, engine="h5netcdf") as ds:           # the old layout indeed
        assert ds["eta"].dims == ("time", "dof") and "units_per_dof" in ds["tau"].attrs
    loaded = R.load_result(path)
    assert_same_result(result, loaded)
    if result.observer is None:
        assert loaded.observer is None
    else:
        for f in dataclasses.fields(result.observer):
            x, y = getattr(result.observer, f.name), getattr(loaded.observer, f.name)
            assert np.array_equal(x, y) if isinstance(x, np.ndarray) else x == y, f.name
    meta = R.load_metadata(path)
    assert meta["scenario"] == SCENARIO and meta["auvtrack_results_format"] == 1
    # written again, the run is in the new layout
    again = R.load_result(R.save_result(loaded, tmp_path / "v2.nc"))
    assert_same_result(result, again)


def test_format_1_file_with_a_missing_vector_names_it(tmp_path, pd_run):
    path = write_format_1(pd_run, tmp_path / "v1.nc")
    with xr.open_dataset(path, engine="h5netcdf", decode_times=False, mask_and_scale=False) as ds:
        ds.load().drop_vars("nu").to_netcdf(tmp_path / "v1_partial.nc", engine="h5netcdf")
    with pytest.raises(R.ResultsFileError, match=r"v1_partial\.nc.*missing variables \['nu'\]"):
        R.load_result(tmp_path / "v1_partial.nc")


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
    R.to_dataset(geso_run).drop_vars(["tau_X", "d_hat_N"]).to_netcdf(path, engine="h5netcdf")
    with pytest.raises(R.ResultsFileError, match=r"partial\.nc.*missing variables \['tau_X', 'd_hat_N'\]"):
        R.load_result(path)
    other = tmp_path / "other.nc"
    xr.Dataset({"x": ("a", np.arange(3.0))}).to_netcdf(other, engine="h5netcdf")
    with pytest.raises(R.ResultsFileError, match=r"other\.nc' is not an auvtrack results file.*'eta_x'.*"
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
    with pytest.raises(R.ResultsFileError, match=f"results format {R.FORMAT_VERSION + 1} is newer"):
        R.load_result(tmp_path / "newer.nc")
    ds = R.to_dataset(pd_run)
    ds.attrs["settings"] = "{not json"
    ds.to_netcdf(tmp_path / "json.nc", engine="h5netcdf")
    with pytest.raises(R.ResultsFileError, match="'settings' is not valid JSON"):
        R.load_result(tmp_path / "json.nc")
    # reordered degrees of freedom would silently swap the gains: refused
    ds = R.to_dataset(pd_run).assign_coords(dof_label=("dof", ["y", "x", "z", "phi", "theta", "psi"]))
    ds.to_netcdf(tmp_path / "dof.nc", engine="h5netcdf")
    with pytest.raises(R.ResultsFileError, match=r"coordinate 'dof_label' is \['y', 'x'"):
        R.load_result(tmp_path / "dof.nc")
    # a component on the wrong axis
    ds = R.to_dataset(pd_run)
    ds["tau_X"] = ("t", np.zeros(pd_run.steps + 1), ds["tau_X"].attrs)
    ds.to_netcdf(tmp_path / "axis.nc", engine="h5netcdf")
    with pytest.raises(R.ResultsFileError, match=r"variable 'tau_X' has dimensions \('t',\), expected \('step',\)"):
        R.load_result(tmp_path / "axis.nc")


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
    # a run that blew up did not track: 'failed' in the table, its figures up to the last sound state apart
    md = diverged_run.metrics()
    assert table_row(text, "max position error [m]")[2] == "failed"
    assert md["max_position_error_m"] == np.inf and np.isfinite(md["errors_until_divergence"]["max_position_error_m"])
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


@pytest.mark.slow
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


@pytest.mark.slow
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


@pytest.mark.slow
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
    # same file names in two folders, no scenario: the labels default to the folder names
    args = own_parser().parse_args(["compare", str(a), str(b)])
    assert args.func is results_cli.run_compare and results_cli.run(args) == 0
    text2 = capsys.readouterr().out
    assert text2.splitlines()[2].split() == ["metric", "a", "b"]
    assert text2.splitlines()[0] == f"a: {a} (plant {pd_run.plant}, T = 0.1 s, {pd_run.message})"


@pytest.mark.slow
def test_compare_labels_runs_by_scenario_name(tmp_path, capsys, pd_run, geso_run, main):
    # `auvtrack run` writes every run as DIR/result.nc with its scenario
    a = R.save_result(pd_run, tmp_path / "a" / "result.nc", scenario={"name": "pd-only"})
    b = R.save_result(geso_run, tmp_path / "b" / "result.nc", scenario={"name": "with-geso"})
    assert main(["compare", str(a), str(b)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"pd-only: {a} (") and lines[1].startswith(f"with-geso: {b} (")
    assert lines[2].split() == ["metric", "pd-only", "with-geso"]
    # the same scenario twice: told apart by the end of their paths
    c = R.save_result(geso_run, tmp_path / "c" / "result.nc", scenario={"name": "pd-only"})
    assert main(["compare", str(a), str(c)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith(f"pd-only (a/result.nc): {a} (") and lines[1].startswith(f"pd-only (c/result.nc): {c} (")
    # overlay titles name the runs, not their paths
    out = tmp_path / "cmp"
    assert main(["compare", str(a), str(b), "--out", str(out)]) == 0
    assert "wrote 4 figures" in capsys.readouterr().out


def test_compare_labels_fall_back_to_folder_then_file_name():
    P = results_cli.Path
    # no scenario name: the folder; a file in the current folder: its name
    assert results_cli._labels([P("runs/pd/result.nc"), P("geso.nc")], None, [None, {"name": ""}]) == ["pd", "geso"]
    assert results_cli._labels([P("x/a.nc"), P("y/b.nc")], None, [{"name": 3}, {"title": "t"}]) == ["x", "y"]
    # same folder name: the shortest distinguishing end of the paths
    assert results_cli._labels([P("one/run/result.nc"), P("two/run/result.nc"), P("run/other.nc")], None,
                               [None] * 3) == ["run (one/run/result.nc)", "run (two/run/result.nc)",
                                               "run (run/other.nc)"]
    # the same file twice: numbered
    assert results_cli._labels([P("r/result.nc"), P("r/result.nc")], None, [{"name": "s"}] * 2) == ["s #1", "s #2"]
    # a scenario named like another run's disambiguated label: all numbered, still distinct
    labels = results_cli._labels([P("a/result.nc"), P("b/result.nc"), P("c/result.nc")], None,
                                 [{"name": "s"}, {"name": "s"}, {"name": "s (a/result.nc)"}])
    assert len(set(labels)) == 3
    # labels given are kept
    assert results_cli._labels([P("a.nc"), P("b.nc")], ["A", "B"], [{"name": "s"}] * 2) == ["A", "B"]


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


@pytest.mark.slow
def test_compare_says_when_the_missions_differ_and_refuses_an_out_that_is_a_file(tmp_path, capsys, pd_run, paper_auv,
                                                                                 diverged_run, main):
    from auvtrack.planning import mission_reference
    other = simulate(mission_reference(np.array([[0.0, 0, 0], [5.0, 0, 0], [10.0, 0, 0]]), np.array([0.0, 0.5, 0.0]),
                                       T=0.1), paper_auv, tail=1.0)
    a = R.save_result(pd_run, tmp_path / "a.nc")
    b = R.save_result(other, tmp_path / "b.nc")
    c = R.save_result(diverged_run, tmp_path / "c.nc")
    assert main(["compare", str(a), str(b), "--labels", "A", "B"]) == 0
    assert "note: B follows a different mission from A" in capsys.readouterr().out
    assert main(["compare", str(a), str(c), "--labels", "A", "C"]) == 0   # the same mission, stopped early: no note
    assert "note:" not in capsys.readouterr().out
    afile = tmp_path / "afile"
    afile.write_text("keep me")
    assert main(["compare", str(a), str(c), "--out", str(afile)]) == 2
    err = [x for x in capsys.readouterr().err.strip().splitlines() if "auvtrack: compiling " not in x]
    assert len(err) == 1 and "exists and is not a folder" in err[0] and afile.read_text() == "keep me"
    assert main(["plot", str(a), "--out", str(afile)]) == 2
