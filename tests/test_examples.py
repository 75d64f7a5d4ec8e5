"""The online example runs end to end and stops at its last way-point."""

import subprocess
import sys
from pathlib import Path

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
