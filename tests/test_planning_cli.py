"""Tests of ``auvtrack path`` (src/auvtrack/planning/cli_path.py)."""

from __future__ import annotations

import argparse
import csv
import os

import numpy as np
import pytest
from scipy.interpolate import make_interp_spline

from auvtrack.cli import path as cli_path
from auvtrack.errors import ConfigurationError, PlanningError

# Table I, way-points 2..11, with the surge speeds u of the table [m/s].
TABLE_I_CSV = """x,y,z,u
0,0,20,0
40,60,20,1
80,80,20,1
120,60,20,1
160,80,20,1
200,80,20,1
240,80,30,1
280,80,40,1
320,80,50,1
360,80,40,0
"""


def parse(argv):
    parser = argparse.ArgumentParser(prog="auvtrack")
    sub = parser.add_subparsers(dest="command", required=True)
    cli_path.add_parser(sub)
    return parser.parse_args(argv)


def read_output(path):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return rows[0], np.array(rows[1:], dtype=float)


@pytest.fixture
def table_csv(tmp_path):
    p = tmp_path / "waypoints.csv"
    p.write_text(TABLE_I_CSV)
    return p


def test_path_command_writes_sampled_path(tmp_path, table_csv, capsys):
    out = tmp_path / "path.csv"
    args = parse(["path", str(table_csv), "--out", str(out), "--samples-per-segment", "8"])
    assert args.func is cli_path.run
    assert cli_path.run(args) == 0
    header, data = read_output(out)
    assert header == ["theta", "x", "y", "z", "dx", "dy", "dz"]
    assert data.shape == (9 * 8 + 1, 7)
    wp = np.loadtxt(table_csv, delimiter=",", skiprows=1)[:, :3]
    at_wp = data[::8]
    np.testing.assert_array_equal(at_wp[:, 0], np.arange(10.0))  # Θ = k at way-point k
    np.testing.assert_allclose(at_wp[:, 1:4], wp, atol=1e-9)
    np.testing.assert_allclose(data[[0, -1], 4:], 0.0, atol=1e-9)  # starts and ends at rest
    # independent check of the first window against scipy's quintic spline (NOTES.md)
    zero = np.zeros(3)
    spline = make_interp_spline(np.arange(4.0), wp[:4], k=5, bc_type=([(1, zero), (2, zero)], [(1, zero), (2, zero)]))
    first = data[:8]
    np.testing.assert_allclose(first[:, 1:4], spline(first[:, 0]), atol=1e-9)
    np.testing.assert_allclose(first[:, 4:], spline(first[:, 0], nu=1), atol=1e-9)
    assert "73 samples" in capsys.readouterr().out


def test_default_samples_and_plot(tmp_path, table_csv):
    out, png = tmp_path / "path.csv", tmp_path / "path.png"
    args = parse(["path", str(table_csv), "--out", str(out), "--plot", str(png)])
    assert args.samples_per_segment == 20
    assert cli_path.run(args) == 0
    assert read_output(out)[1].shape == (9 * 20 + 1, 7)
    data = png.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 10_000
    assert sorted(os.listdir(tmp_path)) == ["path.csv", "path.png", "waypoints.csv"]  # no temp files


def test_speed_column_is_optional_and_extra_columns_ignored(tmp_path):
    src = tmp_path / "w.csv"
    src.write_text("name, Z ,X,Y\na,20,0,0\n\nb,20,40,60\nc,25,80,80\n")
    points, speeds = cli_path.read_waypoints_csv(src)
    np.testing.assert_array_equal(points, [[0, 0, 20], [40, 60, 20], [80, 80, 25]])
    assert speeds is None
    _, speeds = cli_path.read_waypoints_csv(_write(tmp_path, TABLE_I_CSV))
    np.testing.assert_array_equal(speeds, [0, 1, 1, 1, 1, 1, 1, 1, 1, 0])


def _write(tmp_path, text, name="bad.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    "text, pattern",
    [
        ("x,y\n0,0\n1,1\n", r"line 1: missing column 'z'"),
        ("x,y,z\n0,0,0\n1,abc,1\n", r"line 3 \(way-point 1\), column 'y': 'abc' is not a number"),
        ("x,y,z\n0,0,0\n1,1,nan\n", r"line 3 \(way-point 1\), column 'z': 'nan' is not finite"),
        ("x,y,z\n0,0,0\n1,1\n", r"line 3 \(way-point 1\): no value in column 'z'"),
        ("x,y,z\n0,0,0\n", r"1 way-point rows, a path needs at least 2"),
        ("", r"empty file"),
        ("x,y,z,u\n0,0,0,1\n1,1,1,-0.5\n", r"line 3 \(way-point 1\), column 'u': speed must be >= 0"),
        ("x,y,z,u\n0,0,0,1\n1,1,1,inf\n", r"line 3 \(way-point 1\), column 'u': 'inf' is not finite"),
        ("x,y,z\n0,0,0\n0,0,0\n", r"way-point 1 = \[0\.0, 0\.0, 0\.0\] is 0 m from way-point 0 \(a zero-length leg\)"),
    ],
)
def test_malformed_csv_names_row_and_column_and_writes_nothing(tmp_path, text, pattern):
    src = _write(tmp_path, text)
    out = tmp_path / "path.csv"
    out.write_text("old content\n")
    with pytest.raises(PlanningError, match=pattern):
        cli_path.run(parse(["path", str(src), "--out", str(out), "--plot", str(tmp_path / "p.png")]))
    assert out.read_text() == "old content\n"  # previous output untouched
    assert sorted(os.listdir(tmp_path)) == ["bad.csv", "path.csv"]


def test_missing_input_file(tmp_path):
    with pytest.raises(PlanningError, match="cannot read way-point file"):
        cli_path.run(parse(["path", str(tmp_path / "nope.csv"), "--out", str(tmp_path / "o.csv")]))


def test_unwritable_output_leaves_nothing(tmp_path, table_csv):
    with pytest.raises(ConfigurationError, match="--out"):
        cli_path.run(parse(["path", str(table_csv), "--out", str(tmp_path / "missing_dir" / "o.csv")]))
    assert sorted(os.listdir(tmp_path)) == ["waypoints.csv"]


def test_unsupported_plot_format_writes_nothing(tmp_path, table_csv):
    out = tmp_path / "o.csv"
    with pytest.raises(ConfigurationError, match="--plot.*unsupported image format 'xyz'"):
        cli_path.run(parse(["path", str(table_csv), "--out", str(out), "--plot", str(tmp_path / "p.xyz")]))
    assert not out.exists()


@pytest.mark.parametrize("value", ["0", "-3", "two"])
def test_samples_per_segment_must_be_positive(value, table_csv, capsys):
    with pytest.raises(SystemExit):
        parse(["path", str(table_csv), "--out", "o.csv", "--samples-per-segment", value])
    assert "integer >= 1" in capsys.readouterr().err


def test_run_validates_namespace_built_by_hand(tmp_path, table_csv):
    args = argparse.Namespace(waypoints=table_csv, out=tmp_path / "o.csv", samples_per_segment=0, plot=None)
    with pytest.raises(ConfigurationError, match="--samples-per-segment"):
        cli_path.run(args)


def test_row_longer_than_header_and_missing_plot_folder(tmp_path):
    import argparse

    from auvtrack.cli import path as cli_path
    from auvtrack.errors import ConfigurationError, PlanningError

    parser = argparse.ArgumentParser()
    cli_path.add_parser(parser.add_subparsers())
    bad = tmp_path / "wp.csv"
    bad.write_text("x,y,z\n0,0,0\n1,0,0,5\n2,0,0\n")
    with pytest.raises(PlanningError, match="line 3 .*4 fields"):
        cli_path.run(parser.parse_args(["path", str(bad), "--out", str(tmp_path / "o.csv")]))
    good = tmp_path / "good.csv"
    good.write_text("x,y,z\n0,0,0\n10,0,0\n20,5,0\n")
    out = tmp_path / "o.csv"
    with pytest.raises(ConfigurationError, match="does not exist"):
        cli_path.run(parser.parse_args(["path", str(good), "--out", str(out), "--plot", str(tmp_path / "no" / "p.png")]))
    assert not out.exists()  # nothing half-done: the CSV is not written either
