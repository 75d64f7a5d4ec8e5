"""The online example runs end to end and stops at its last way-point."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def test_online_waypoints_example_from_stdin():
    lines = "1 30 10 20\n20 60 30 20\n"
    out = subprocess.run([sys.executable, str(ROOT / "examples" / "online_waypoints.py"), "-"], input=lines,
                         capture_output=True, text=True, timeout=300, check=True).stdout
    assert "way-point 2 arrives" in out
    last = out.strip().splitlines()[-1]
    assert "at rest at [60.0, 30.0, 20.0]" in last
    error = float(last.split("max tracking error ")[1].split(" m")[0])
    assert error < 1e-3


def test_online_waypoints_example_rejects_bad_lines():
    res = subprocess.run([sys.executable, str(ROOT / "examples" / "online_waypoints.py"), "-"],
                         input="1 30 ten 20\n", capture_output=True, text=True, timeout=120)
    assert res.returncode != 0 and "line 1" in res.stderr


def _example(*args, stdin=""):
    return subprocess.run([sys.executable, str(ROOT / "examples" / "online_waypoints.py"), *args], input=stdin,
                          capture_output=True, text=True, timeout=120)


@pytest.mark.slow
def test_online_waypoints_example_bad_input_is_one_line(tmp_path):
    (tmp_path / "bad.txt").write_text("# t x y z\n1 30 10 20\n2 40 nan 20\n", encoding="utf-8")
    (tmp_path / "binary.txt").write_bytes(b"1 30 10 20\n\xff\xfe\n")
    (tmp_path / "folder").mkdir()
    cases = [
        ((str(tmp_path / "absent.txt"),), "", f"{tmp_path / 'absent.txt'}: cannot read the way-point file: "
                                             "No such file or directory"),
        ((str(tmp_path / "folder"),), "", f"{tmp_path / 'folder'}: cannot read the way-point file: Is a directory"),
        ((str(tmp_path / "bad.txt"),), "", f"{tmp_path / 'bad.txt'}: line 3 = '2 40 nan 20'; "
                                          "allowed: 4 or 5 finite numbers 't x y z [speed]'"),
        ((str(tmp_path / "binary.txt"),), "", f"{tmp_path / 'binary.txt'}: not a UTF-8 text file"),
        (("-",), "5 30 10 20\n1 60 30 20\n", "standard input: the arrival times [5.0, 1.0] decrease"),
        (("-", "--duration", "nan"), "1 30 10 20\n", "--duration = nan; allowed: a finite number > 0 [s]"),
        (("-", "--plot", str(tmp_path / "absent" / "p.png")), "1 30 10 20\n", "--plot = "),
    ]
    for args, stdin, text in cases:
        res = _example(*args, stdin=stdin)
        lines = res.stderr.splitlines()
        assert res.returncode == 2 and len(lines) == 1, (args, res.stderr)
        assert lines[0].startswith(f"online_waypoints.py: error: {text}"), (args, lines[0])
