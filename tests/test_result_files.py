"""Results that tell the truth and keep what was computed (issue 13).

- a run whose position error exceeds a settable bound has lost track: a failure in ``run``,
  ``robustness`` and ``montecarlo``;
- the files of ``auvtrack run`` are one set: an earlier run's files never pass for the new one's,
  and ``plot`` / ``compare`` warn about a folder that holds no complete set;
- ``plot`` / ``compare`` of a malformed file or of a file name with a non-UTF-8 byte: one line or
  correct output, never a traceback (through ``python -m auvtrack`` as a user runs it);
- ``compare`` overlays draw each run's own reference;
- the robustness and Monte Carlo tables keep every cell apart, whatever the figures.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import re
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from auvtrack.cli import run as run_cli
from auvtrack.cli.main import main
from auvtrack.errors import ConfigurationError
from auvtrack.io import results as R
from auvtrack.io.scenario import parse_scenario, run_scenario
from auvtrack.planning import mission_reference
from auvtrack.sim.engine import LOST_POSITION_M, TRACKING_ANGLE_LIMIT, simulate

#: a straight line at 5 m depth with 2 N of surge thrust: the vehicle falls 93 m behind its reference while
#: its attitude error stays 0 (no turn, no pitch): only the position bound tells that it does not track
WEAK_LINE = """\
name = "straight line, weak thrust"

[vehicle]
name = "paper-auv"

[mission]
waypoints = [[0.0, 0.0, 5.0, 0.0], [60.0, 0.0, 5.0, 1.0], [120.0, 0.0, 5.0, 0.0]]
until_rest = true
tail = 5.0

[controller]
T = 0.1
pd_eigenvalues = 0.95

[plant]
kind = "euler"

[realism.saturation]
tau_max = [2.0, 100.0, 100.0, 100.0, 100.0, 100.0]
"""

#: the same line with thrust to spare: it tracks
STRONG_LINE = WEAK_LINE.replace("tau_max = [2.0,", "tau_max = [100.0,")

FIGURES = ("position.png", "orientation.png", "translational_velocity.png", "angular_velocity.png",
           "control_input.png", "path.png")


def position_errors(eta, eta_d) -> np.ndarray:
    """|p - p_d| [m] per sample, computed here from the arrays."""
    return np.sqrt(((np.asarray(eta)[:, :3] - np.asarray(eta_d)[:, :3]) ** 2).sum(axis=1))


def stderr_lines(text: str) -> list[str]:
    """The lines of stderr, without the one-time compilation notice and matplotlib's font-cache notes.

    A font cache that another installation of matplotlib wrote (one per user) makes matplotlib log
    'findfont: Font family [...] not found. Falling back to ...': its lines, not auvtrack's.
    """
    return [x for x in text.splitlines()
            if x.strip() and not x.startswith("auvtrack: compiling") and not x.startswith("findfont:")]


@pytest.fixture(scope="module")
def weak_line():
    return run_scenario(parse_scenario(WEAK_LINE, source="weak line"))


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / "line.toml"
    path.write_text(WEAK_LINE)
    return path


# ---------------------------------------------------------------------------------------------
# 1. a settable bound on the position error
# ---------------------------------------------------------------------------------------------


def test_metrics_judge_the_position_error_against_the_bound(weak_line):
    err = position_errors(weak_line.eta, weak_line.eta_d)
    angles = np.abs((weak_line.eta[:, 3:] - weak_line.eta_d[:, 3:] + np.pi) % (2 * np.pi) - np.pi)
    assert not weak_line.diverged and angles.max() < TRACKING_ANGLE_LIMIT   # the attitude bound alone: "fine"
    assert err.max() > 5 * LOST_POSITION_M                                  # ... 93 m behind its reference
    m = weak_line.metrics()
    assert m["tracking_lost"] and m["failed"] and weak_line.tracking_lost
    assert m["tracking_lost_at_s"] == pytest.approx(weak_line.t[np.argmax(err > LOST_POSITION_M)], abs=1e-12)
    assert m["max_position_error_m"] == pytest.approx(err.max(), rel=1e-12)
    # the bound is the user's: just above the largest error, the run tracks; just below, it is lost at the peak
    above, below = weak_line.metrics(lost_position_m=1.001 * err.max()), weak_line.metrics(lost_position_m=0.999 * err.max())
    assert not above["tracking_lost"] and not above["failed"] and above["tracking_lost_at_s"] is None
    assert below["tracking_lost"] and below["tracking_lost_at_s"] == pytest.approx(
        weak_line.t[np.argmax(err > 0.999 * err.max())], abs=1e-12)
    assert not weak_line.metrics(lost_position_m=math.inf)["tracking_lost"]   # inf: only the attitude decides
    for bad in (0.0, -1.0, math.nan, "far", True):
        with pytest.raises(ConfigurationError) as exc:
            weak_line.metrics(lost_position_m=bad)
        assert exc.value.field == "lost_position_m"


@pytest.mark.slow
def test_run_of_a_vehicle_left_behind_is_lost_and_exits_1(tmp_path, scenario_file, capsys, weak_line):
    out = tmp_path / "out"
    assert main(["run", str(scenario_file), "--out", str(out), "--no-figures"]) == 1
    captured = capsys.readouterr()
    assert re.search(r"tracking lost at t = [\d.]+ s: the position error reached 93\.\d m \(> 10 m\)", captured.err)
    m = json.loads((out / "metrics.json").read_text())
    assert m["tracking_lost"] is True and m["failed"] is True and m["lost_position_m"] == LOST_POSITION_M
    # the time it was lost, from the CSV alone: the first sample whose position error exceeds 10 m
    table = np.genfromtxt(out / "result.csv", delimiter=",", skip_header=1)
    err = position_errors(table[:, 1:7], table[:, 13:19])
    assert m["tracking_lost_at_s"] == pytest.approx(table[np.argmax(err > 10.0), 0], abs=1e-9)
    assert R.run_attributes(out / "result.nc")["lost_position_m"] == LOST_POSITION_M
    assert re.search(r"^tracking lost\s+yes, at [\d.]+ s$", captured.out, re.M)

    # a looser bound, the user's: the same run tracks, and plot judges the file by the bound it was written with
    assert main(["run", str(scenario_file), "--out", str(out), "--no-figures", "--lost-position", "1000"]) == 0
    m = json.loads((out / "metrics.json").read_text())
    assert m["tracking_lost"] is False and m["lost_position_m"] == 1000.0
    capsys.readouterr()
    assert main(["plot", str(out / "result.nc"), "--out", str(tmp_path / "figs")]) == 0
    assert re.search(r"^tracking lost\s+no$", capsys.readouterr().out, re.M)
    # a bound that is no bound: one line, nothing run
    assert main(["run", str(scenario_file), "--out", str(tmp_path / "never"), "--lost-position", "0"]) == 2
    err_lines = stderr_lines(capsys.readouterr().err)
    assert len(err_lines) == 1 and "--lost-position = 0.0" in err_lines[0] and not (tmp_path / "never").exists()


def _rows(text: str) -> dict[str, list[str]]:
    """The rows of the robustness table, by run, split at the two-space column gaps."""
    return {cells[0]: cells for cells in (re.split(r"\s{2,}", line.strip()) for line in text.splitlines())
            if cells[0] in ("PD only", "PD + GESO")}


def test_robustness_marks_runs_lost_by_their_position(tmp_path, capsys):
    # 15 N of thrust on the paper's mission: both runs end 68 m behind the reference, their attitude within 1 rad
    target = tmp_path / "r.json"
    argv = ["robustness", "--tau-max", "15,15,15,100,100,100", "--json", str(target)]
    assert main(argv) == 1
    rows = _rows(capsys.readouterr().out)
    assert rows["PD only"][1] == "LOST" and rows["PD + GESO"][1] == "LOST"
    assert rows["PD + GESO"][2:7] == ["failed"] * 5
    data = json.loads(target.read_text())
    for run in data.values():
        assert run["tracking_lost"] and run["lost_position_m"] == LOST_POSITION_M
        assert max(run["max_orientation_error_rad"]) < TRACKING_ANGLE_LIMIT < 10.0 < run["max_position_error_m"]
    assert main(argv + ["--lost-position", "100"]) == 0                       # above the 68 m: both track
    rows = _rows(capsys.readouterr().out)
    assert rows["PD only"][1] == "ok" and rows["PD + GESO"][1] == "ok"
    assert float(rows["PD + GESO"][2]) == pytest.approx(data["PD + GESO"]["max_position_error_m"], rel=1e-2)


def test_robustness_with_a_thrust_limit_of_a_tenth_of_a_newton_is_lost(capsys):
    assert main(["robustness", "--tau-max", "0.1"]) == 1
    text = capsys.readouterr().out
    rows = _rows(text)
    assert rows["PD only"][1] == "LOST" and rows["PD + GESO"][1] == "LOST"
    assert re.search(r"PD \+ GESO: tracking lost at t = [\d.]+ s: the position error reached 3\d\d m", text)


def test_montecarlo_counts_runs_lost_by_their_position(tmp_path, capsys):
    # 20 N of thrust, no model error, no current: the GESO falls 24 m behind (attitude within 1 rad), PD
    # loses its heading (yaw error 3.1 rad): lost beyond 10 m, tracking within 30 m
    base = ["montecarlo", "--runs", "2", "--workers", "1", "--plant", "rk4", "--tau-max", "20", "--uncertainty", "0",
            "--current", "0", "--no-plot"]
    judged = {}
    for bound in ("10", "30"):
        out = tmp_path / bound
        assert main(base + ["--out", str(out), "--lost-position", bound]) == 0
        judged[bound] = (json.loads((out / "montecarlo.json").read_text()), capsys.readouterr().out)
    data, text = judged["10"]
    for r in data["runs"]:
        assert 10.0 < r["geso"]["max_position_error_m"] < 30.0 and not r["geso"]["attitude_lost"]
        assert r["pd"]["attitude_lost"]
    assert data["study"]["lost_position_m"] == 10.0
    assert data["summary"]["geso"]["failed"] == 2 and data["summary"]["geso"]["tracking_lost"] == 2
    assert data["summary"]["geso"]["max_position_error_m"]["p50"] is None      # a failure, null in JSON
    assert re.search(r"^PD \+ GESO\s+2/2 \(100 %\)\s+0\s+2\s", text, re.M)
    data, text = judged["30"]
    assert data["summary"]["geso"]["failed"] == 0 and data["summary"]["pd"]["failed"] == 2
    assert data["summary"]["geso"]["max_position_error_m"]["p50"] == pytest.approx(
        data["runs"][0]["geso"]["max_position_error_m"], rel=0.05)
    assert re.search(r"^PD \+ GESO\s+0/2 \(0 %\)\s+0\s+0\s", text, re.M)


# ---------------------------------------------------------------------------------------------
# 2. the files of a run are one set
# ---------------------------------------------------------------------------------------------


def run_ids(out: Path) -> tuple:
    """(result.nc's run_id, metrics.json's, run.json's or None)."""
    manifest = out / "run.json"
    return (R.run_attributes(out / "result.nc")["run_id"], json.loads((out / "metrics.json").read_text())["run_id"],
            json.loads(manifest.read_text())["run_id"] if manifest.exists() else None)


@pytest.mark.slow
def test_a_rerun_replaces_the_whole_set(tmp_path, monkeypatch):
    path = tmp_path / "line.toml"
    path.write_text(STRONG_LINE)
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("mine")                 # the user's files in the folder stay
    (out / "keep").mkdir()
    assert main(["run", str(path), "--out", str(out)]) == 0
    first = run_ids(out)
    assert re.fullmatch(r"[0-9a-f]{32}", first[0]) and first[0] == first[1] == first[2]
    manifest = json.loads((out / "run.json").read_text())
    assert sorted(manifest["files"]) == sorted(p.name for p in out.iterdir() if p.is_file()
                                               and p.name not in ("run.json", "notes.txt"))
    assert set(FIGURES) <= set(manifest["files"])

    seen = []                                              # what a glob for results sees while result.nc is written
    real = R.atomic_write

    def watched(target, writer):
        def write(tmp):
            writer(tmp)
            seen.append((tmp.name, sorted(p.name for p in Path(target).parent.glob("*.nc"))))
        return real(target, write)
    monkeypatch.setattr(R, "atomic_write", watched)
    assert main(["run", str(path), "--out", str(out), "--no-figures"]) == 0
    second = run_ids(out)
    assert second[0] == second[1] == second[2] and second[0] != first[0]
    assert not list(out.glob("*.png"))                     # --no-figures leaves no figure of the earlier run
    assert sorted(p.name for p in out.iterdir()) == ["keep", "metrics.json", "notes.txt", "result.csv", "result.nc",
                                                     "run.json"]
    assert sorted(json.loads((out / "run.json").read_text())["files"]) == ["metrics.json", "result.csv", "result.nc"]
    # the temporary was hidden, ended in .part, and no '*.nc' glob took it (nor the earlier result.nc: removed)
    tmp_name, globbed = seen[0]
    assert tmp_name.startswith(".result.nc.") and tmp_name.endswith(".part") and globbed == []
    assert not list(out.glob("*.part")) and not list(out.glob(".*.part"))


@pytest.mark.parametrize("stage", ["while writing the result files", "while writing the figures"])
def test_a_run_that_fails_while_writing_keeps_the_earlier_set_whole(tmp_path, monkeypatch, stage):
    """docs/cli.md: a run that fails keeps the earlier set whole.  A disk that fills after result.nc is written
    (or during the figures): the earlier files byte for byte, its manifest, no staging folder left behind."""
    from auvtrack.io import writers

    path = tmp_path / "line.toml"
    path.write_text(STRONG_LINE)
    out = tmp_path / "out"
    assert main(["run", str(path), "--out", str(out), "--no-figures"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    assert {"run.json", "result.nc", "result.csv", "metrics.json"} <= set(before)

    def full_disk(*args, **kwargs):
        raise OSError(28, "No space left on device")
    if stage == "while writing the result files":
        real = writers.write_outputs

        def write_then_fail(result, folder, *args, **kwargs):
            real(result, folder, *args, **kwargs)             # result.nc and result.csv written, then the disk fills
            full_disk()
        monkeypatch.setattr(writers, "write_outputs", write_then_fail)
        argv = ["run", str(path), "--out", str(out), "--no-figures"]
    else:
        monkeypatch.setattr(run_cli, "write_run_figures", full_disk)
        argv = ["run", str(path), "--out", str(out)]
    with pytest.raises(OSError, match="No space left"):
        main(argv)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_scenario_whose_text_no_result_file_can_hold_is_refused_by_check(tmp_path, capsys):
    """A NUL in the name passed check, and run then failed writing result.nc (HDF5 strings end at a NUL)."""
    for field in ("name", "description"):
        path = tmp_path / f"{field}.toml"
        text = STRONG_LINE.replace('name = "straight line, weak thrust"\n', "", 1)
        path.write_text(f'{field} = "line\\u0000one"\n' + text)
        assert main(["check", str(path)]) == 2
        err = capsys.readouterr().err.strip()
        assert err.count("\n") == 0 and f"field {field} holds the control character '\\x00'" in err, err


def test_a_killed_runs_staging_folder_goes_and_a_running_ones_stays(tmp_path):
    """A run writes into .auvtrack-staging-<id>: one left by a killed run a day ago is removed by the next run; a
    younger one may be another run's still writing, and is left alone."""
    path = tmp_path / "line.toml"
    path.write_text(STRONG_LINE)
    out = tmp_path / "out"
    out.mkdir()
    old, young = out / f"{run_cli.STAGING_PREFIX}killed", out / f"{run_cli.STAGING_PREFIX}running"
    for folder in (old, young):
        folder.mkdir()
        (folder / "result.nc").write_text("half written")
    two_days = time.time() - 2 * 24 * 3600
    os.utime(old, (two_days, two_days))
    assert main(["run", str(path), "--out", str(out), "--no-figures"]) == 0
    assert not old.exists() and (young / "result.nc").read_text() == "half written"
    assert [p.name for p in out.glob(f"{run_cli.STAGING_PREFIX}*")] == [young.name]   # its own staging is gone


def test_a_manifest_never_removes_what_is_not_a_file_of_the_folder(tmp_path):
    path = tmp_path / "line.toml"
    path.write_text(STRONG_LINE)
    out = tmp_path / "out"
    out.mkdir()
    (tmp_path / "outside.txt").write_text("not the run's")
    (out / ".hidden").write_text("not the run's")
    (out / "sub").mkdir()
    (out / "run.json").write_text(json.dumps({"run_id": "x", "files": ["../outside.txt", ".hidden", "sub", "/etc/hosts",
                                                                        "old.dat"]}))
    (out / "old.dat").write_text("an earlier run's output in a format registered then")
    assert main(["run", str(path), "--out", str(out), "--no-figures"]) == 0
    assert (tmp_path / "outside.txt").exists() and (out / ".hidden").exists() and (out / "sub").is_dir()
    assert not (out / "old.dat").exists()


@pytest.mark.slow
def test_plot_warns_about_files_that_are_not_one_set(tmp_path, scenario_file, capsys, monkeypatch):
    out = tmp_path / "out"
    assert main(["run", str(scenario_file), "--out", str(out), "--no-figures"]) == 1
    old_metrics, old_manifest = (out / "metrics.json").read_text(), (out / "run.json").read_text()
    old_id = json.loads(old_manifest)["run_id"]
    capsys.readouterr()
    figs = str(tmp_path / "figs")
    assert main(["plot", str(out / "result.nc"), "--out", figs]) == 0          # a complete set: no warning
    assert stderr_lines(capsys.readouterr().err) == []

    # a run killed after result.nc and metrics.json, before run.json (the manifest is written last)
    def killed(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(run_cli, "_write_manifest", killed)
    assert main(["run", str(scenario_file), "--out", str(out), "--no-figures"]) == 130
    monkeypatch.undo()
    new_id = R.run_attributes(out / "result.nc")["run_id"]
    assert not (out / "run.json").exists() and new_id != old_id
    capsys.readouterr()
    assert main(["plot", str(out / "result.nc"), "--out", figs]) == 0
    warning = stderr_lines(capsys.readouterr().err)
    assert len(warning) == 1 and warning[0].startswith(f"auvtrack plot: warning: results file {str(out / 'result.nc')!r}")
    assert "no run.json" in warning[0]

    # the earlier run's metrics.json beside the new result.nc (a mixed set)
    (out / "metrics.json").write_text(old_metrics)
    assert main(["compare", str(out / "result.nc"), str(out / "result.nc")]) == 0
    warning = stderr_lines(capsys.readouterr().err)
    assert len(warning) == 2 and all(f"metrics.json there is of run {old_id}" in w for w in warning)
    assert warning[0].startswith("auvtrack compare: warning: ")

    # the earlier run's manifest beside the new result.nc and its metrics.json
    (out / "run.json").write_text(old_manifest)
    (out / "metrics.json").write_text(json.dumps({**json.loads(old_metrics), "run_id": new_id}))
    lone = R.save_result(R.load_result(out / "result.nc"), tmp_path / "lone" / "a.nc")
    assert main(["compare", str(out / "result.nc"), str(lone)]) == 0
    warning = stderr_lines(capsys.readouterr().err)
    assert len(warning) == 1 and f"run.json there is of run {old_id}, the file of run {new_id}" in warning[0]
    # (a file save_result wrote without a run id, elsewhere, is part of no run: no warning about it)


# ---------------------------------------------------------------------------------------------
# 3. plot / compare of malformed files and of non-UTF-8 file names: one line, or the right output
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def small_run(paper_auv):
    ref = mission_reference(np.array([[0.0, 0, 0], [5.0, 0, 0], [10.0, 0, 0]]), np.array([0.0, 0.5, 0.0]), T=0.1)
    return simulate(ref, paper_auv, tail=1.0)


def corrupt(path: Path, **attrs) -> Path:
    """Overwrite global attributes of a NetCDF file with h5py (as another tool could write them)."""
    import h5py

    with h5py.File(path, "a") as f:
        for name, value in attrs.items():
            f.attrs[name] = value
    return path


def cli(*argv, cwd=None) -> subprocess.CompletedProcess:
    """``python -m auvtrack ARGV`` as a user runs it (arguments may be bytes: non-UTF-8 file names)."""
    env = {**os.environ, "PYTHONIOENCODING": "utf-8"}
    return subprocess.run([sys.executable, "-m", "auvtrack", *argv], capture_output=True, cwd=cwd, env=env,
                          timeout=300)


BAD_ATTRIBUTES = [
    ("T", "abc", r"'T' = 'abc' is not a number"),
    ("T", np.array([0.1, 0.2]), r"'T' = \[0\.1, 0\.2\] is not a number"),
    ("steps", "many", r"'steps' = 'many' is not an integer"),
    ("steps", 12.5, r"'steps' = 12\.5 is not an integer"),
    ("diverged", "no", r"'diverged' = 'no' is not an integer"),
    ("diverged", 3, r"'diverged' = 3; expected 0 or 1"),
    ("wall_seconds", "fast", r"'wall_seconds' = 'fast' is not a number"),
    ("plant", 3, r"'plant' = 3 is not a text"),
    ("message", np.array([1, 2]), r"'message' = \[1, 2\] is not a text"),
    ("scenario", "[1, 2]", r"'scenario' is a JSON list; expected a JSON object"),
    ("settings", 7, r"'settings' is not valid JSON"),
    ("auvtrack_results_format", "two", r"auvtrack_results_format = 'two' is not an integer"),
    ("lost_position_m", "far", r"'lost_position_m' = 'far' is not a number"),
    ("lost_position_m", -1.0, r"'lost_position_m' = -1\.0; expected a number > 0"),
    ("run_id", 7, r"'run_id' = 7 is not a text"),
]


@pytest.mark.parametrize("name, value, message", BAD_ATTRIBUTES, ids=[f"{n}-{type(v).__name__}" for n, v, _ in
                                                                      BAD_ATTRIBUTES])
def test_a_malformed_attribute_is_one_line(tmp_path, capsys, small_run, name, value, message):
    bad = corrupt(R.save_result(small_run, tmp_path / "bad.nc"), **{name: value})
    good = R.save_result(small_run, tmp_path / "good.nc")
    commands = [["plot", str(bad), "--out", str(tmp_path / "figs")]]
    if name in ("T", "scenario", "run_id"):            # compare reads the files as plot does: a few suffice
        commands.append(["compare", str(good), str(bad)])
    for argv in commands:
        assert main(argv) == 2, argv
        err = stderr_lines(capsys.readouterr().err)
        assert len(err) == 1 and err[0].startswith(f"auvtrack {argv[0]}: error: results file {str(bad)!r}"), err
        assert re.search(message, err[0]), err[0]
    assert not (tmp_path / "figs").exists() or not list((tmp_path / "figs").iterdir())


def test_a_variable_that_holds_no_numbers_is_one_line(tmp_path, capsys, small_run):
    import xarray as xr

    ds = R.to_dataset(small_run)
    ds["eta_x"] = ("t", np.array(["north"] * ds.sizes["t"], dtype=object), ds["eta_x"].attrs)
    ds.to_netcdf(tmp_path / "text.nc", engine="h5netcdf")
    assert main(["plot", str(tmp_path / "text.nc")]) == 2
    err = stderr_lines(capsys.readouterr().err)
    assert len(err) == 1 and "variable 'eta_x' does not hold numbers" in err[0]
    assert xr.open_dataset(tmp_path / "text.nc", engine="h5netcdf")["eta_x"].dtype.kind in "OU"   # as written


@pytest.mark.slow
def test_attributes_the_reader_does_not_know_are_left_alone(tmp_path, capsys, small_run):
    path = corrupt(R.save_result(small_run, tmp_path / "extra.nc"), calibration=np.arange(3), operator="me",
                   blob=np.bytes_(b"\x00\xff"))
    assert main(["plot", str(path), "--out", str(tmp_path / "figs")]) == 0
    out = capsys.readouterr().out
    expected = small_run.metrics()["max_position_error_m"]
    assert re.search(rf"^max position error \[m\]\s+{re.escape(f'{expected:.4g}')}$", out, re.M)
    assert R.load_metadata(path)["operator"] == "me"


def test_cli_refuses_a_malformed_attribute_in_one_line(tmp_path, small_run):
    bad = corrupt(R.save_result(small_run, tmp_path / "bad.nc"), T="abc")
    done = cli("plot", str(bad), "--out", str(tmp_path / "figs"))
    err = stderr_lines(done.stderr.decode())
    assert done.returncode == 2 and len(err) == 1 and "Traceback" not in done.stderr.decode()
    assert err[0] == (f"auvtrack plot: error: results file {str(bad)!r}: global attribute 'T' = 'abc' is not a number; "
                      "expected the sampling time [s], a finite number > 0")


@pytest.mark.slow
def test_cli_reads_and_prints_a_file_name_with_a_non_utf8_byte(tmp_path, small_run):
    name = os.fsdecode(b"r\xff.nc")                          # the byte 0xff is no UTF-8
    R.save_result(small_run, tmp_path / name)
    R.save_result(small_run, tmp_path / "good.nc")
    done = cli("plot", name, cwd=tmp_path)
    assert done.returncode == 0, done.stderr.decode()
    assert "Traceback" not in done.stderr.decode() and stderr_lines(done.stderr.decode()) == []
    out = done.stdout.decode()
    assert out.startswith("r\\xff.nc: plant euler") and "wrote 6 figures to r\\xff_figures:" in out
    assert sorted(os.listdir(tmp_path / os.fsdecode(b"r\xff_figures"))) == sorted(FIGURES)
    done = cli("compare", name, "good.nc", cwd=tmp_path)
    assert done.returncode == 0 and done.stdout.decode().splitlines()[0].startswith("r\\xff: r\\xff.nc (plant euler")
    done = cli("plot", os.fsdecode(b"missing\xfe.nc"), cwd=tmp_path)
    err = stderr_lines(done.stderr.decode())
    assert done.returncode == 2 and len(err) == 1 and err[0].endswith("does not exist")


# ---------------------------------------------------------------------------------------------
# 4. compare draws each run's own reference
# ---------------------------------------------------------------------------------------------


def test_compare_overlays_draw_each_runs_reference(tmp_path, paper_auv, monkeypatch, capsys):
    from auvtrack.plots import figures as F

    east = simulate(mission_reference(np.array([[0.0, 0, 0], [0.0, 8.0, 0], [0.0, 16.0, 0]]), np.array([0.0, 0.5, 0.0]),
                                      T=0.1), paper_auv, tail=1.0)
    north = simulate(mission_reference(np.array([[0.0, 0, 0], [5.0, 0, 0], [10.0, 0, 0]]), np.array([0.0, 0.5, 0.0]),
                                       T=0.1), paper_auv, tail=1.0)
    north_long = simulate(mission_reference(np.array([[0.0, 0, 0], [5.0, 0, 0], [10.0, 0, 0]]),
                                            np.array([0.0, 0.5, 0.0]), T=0.1), paper_auv, tail=4.0)
    assert not np.allclose(east.eta_d[:, 1], 0.0) and np.allclose(north.eta_d[:, 1], 0.0)   # they differ
    paths = [R.save_result(r, tmp_path / f"{n}.nc") for n, r in (("N", north), ("E", east), ("NL", north_long))]
    drawn = {}

    def keep(fig, target, dpi=110):
        drawn[Path(target).name] = {line.get_label(): (line.get_xdata(), line.get_ydata())
                                    for line in fig.axes[0].get_lines() + fig.axes[2].get_lines()
                                    + fig.axes[4].get_lines()}
        F.plt.close(fig)
        return Path(target)
    monkeypatch.setattr(F, "save", keep)
    assert main(["compare", *map(str, paths), "--labels", "N", "E", "NL", "--out", str(tmp_path / "cmp")]) == 0
    assert "note: E follows a different mission from N" in capsys.readouterr().out
    lines = drawn["compare_position.png"]
    # one reference per mission: N and NL share one (the longer run's), E has its own
    assert sorted(k for k in lines if k.startswith("reference")) == ["reference (E)", "reference (N, NL)"]
    t, y = lines["reference (E)"]
    np.testing.assert_array_equal(t, east.t)
    np.testing.assert_array_equal(y, east.eta_d[:, 2])   # the x, y, z panels' lines by label: the last is z
    assert set(drawn) == {f"compare_{q}.png" for q in ("position", "orientation", "translational_velocity",
                                                        "angular_velocity")}
    assert all({"reference (E)", "reference (N, NL)"} <= set(v) for v in drawn.values())
    fig = F.plot_quantity("position", [("N", north), ("E", east), ("NL", north_long)], "t")
    for i in range(3):
        refs = {line.get_label(): line for line in fig.axes[2 * i].get_lines() if line.get_label().startswith("ref")}
        np.testing.assert_array_equal(refs["reference (E)"].get_ydata(), east.eta_d[:, i])
        np.testing.assert_array_equal(refs["reference (N, NL)"].get_ydata(), north_long.eta_d[:, i])
        np.testing.assert_array_equal(refs["reference (N, NL)"].get_xdata(), north_long.t)
    F.plt.close(fig)
    # runs of one mission: one black reference, as before
    fig = F.plot_quantity("orientation", [("N", north), ("NL", north_long)], "t")
    refs = [line for line in fig.axes[0].get_lines() if line.get_label().startswith("ref")]
    assert [r.get_label() for r in refs] == ["reference"] and refs[0].get_color() == "black"
    F.plt.close(fig)


# ---------------------------------------------------------------------------------------------
# 5. tables keep their columns apart
# ---------------------------------------------------------------------------------------------


def test_the_robustness_table_keeps_every_cell_apart(small_run):
    from auvtrack.studies.robustness import effort_table

    offsets = {"huge": 1e150, "negative": -3.13e5, "small": 3.13}
    runs = {}
    for name, off in offsets.items():
        eta = small_run.eta.copy()
        eta[:, :3] += off                                   # a position error of |off| sqrt(3)
        eta[:, 5] += 1e-3
        runs[name] = dataclasses.replace(small_run, eta=eta, tau=small_run.tau * 3.88e3)
    runs["run with  spaces"] = dataclasses.replace(small_run, tau=np.full_like(small_run.tau, -np.inf))
    runs["nan"] = dataclasses.replace(small_run, tau=np.full_like(small_run.tau, np.nan))
    runs["1e300"] = dataclasses.replace(small_run, tau=np.full_like(small_run.tau, -1e300))
    text = effort_table(runs, lost_position_m=math.inf)
    lines = text.splitlines()
    head = re.split(r"\s{2,}", lines[0])
    assert len(head) == 14 and set(lines[1]) == {"-"}
    table = {}
    for line in lines[2:2 + len(runs)]:
        cells = re.split(r"\s{2,}", line.strip())
        assert len(cells) == len(head), line
        table[cells[0]] = cells
    assert list(table) == ["huge", "negative", "small", "run with spaces", "nan", "1e300"]
    assert float(table["huge"][2]) == pytest.approx(1e150 * math.sqrt(3), rel=1e-2)
    assert float(table["small"][2]) == pytest.approx(3.13 * math.sqrt(3), rel=1e-2)
    assert table["small"][7] == f"{3.88e3 * np.abs(small_run.tau[:, 0]).max():.3g}"
    assert table["run with spaces"][7:13] == ["inf"] * 6 and table["nan"][7:14] == ["nan"] * 7
    assert table["1e300"][7] == "1e+300" and table["1e300"][13] == "inf"      # the RMS overflows: inf, not a warning
    # and the columns line up: text starts where its header starts, numbers end where theirs ends
    def spans(line):
        return [m.span() for m in re.finditer(r"\S+(?: \S+)*", line)]
    header = spans(lines[0])
    for line in lines[2:2 + len(runs)]:
        cells = spans(line)
        assert [c[0] for c in cells[:2]] == [h[0] for h in header[:2]], line
        assert [c[1] for c in cells[2:]] == [h[1] for h in header[2:]], line


def test_the_montecarlo_table_keeps_every_cell_apart():
    from auvtrack.studies import montecarlo

    def entry(failed, runs, diverged, lost, p50, p95):
        return {"failed": failed, "runs": runs, "failure_rate": failed / runs, "diverged": diverged,
                "tracking_lost": lost, "max_position_error_m": {"p50": p50, "p95": p95},
                "max_yaw_error_rad": {"p50": -p50, "p95": math.nan}}
    data = {"summary": {"pd": entry(1234567, 1234567, 1000000, 234567, 3.13e300, math.inf),
                        "geso": entry(0, 1234567, 0, 0, 3.13, 3.88e3)}}
    text = montecarlo._summary_table(data)
    rows = [re.split(r"\s{2,}", line.strip()) for line in text.splitlines()]
    assert all(len(r) == 6 for r in rows[1:]) and len(rows[0]) == 5          # the header's first cell is empty
    assert rows[1] == ["PD only", "1234567/1234567 (100 %)", "1000000", "234567", "3.13e+300 / failed",
                       "-3.13e+300 / n/a"]
    assert rows[2] == ["PD + GESO", "0/1234567 (0 %)", "0", "0", "3.13 / 3.88e+03", "-3.13 / n/a"]
