"""Statistics that count every run: failed runs are +inf in every percentile, never dropped."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from auvtrack.io.files import write_json
from auvtrack.studies.montecarlo import PERCENTILES, aggregate
from auvtrack.studies.robustness import effort_table
from auvtrack.studies.statistics import cell, percentiles_counting_failures


def test_a_failed_run_is_an_infinite_error_in_the_order_statistics():
    values = [0.4, 0.1, 0.3, 0.2, 0.001]
    failed = [False, False, False, False, True]      # the smallest value belongs to a failed run
    p = percentiles_counting_failures(values, failed, [20, 40, 60, 80, 100])
    assert p == [0.1, 0.2, 0.3, 0.4, math.inf]       # sorted successes, then the failure: the inverted CDF
    assert percentiles_counting_failures([1.0, math.nan], [False, False], [100])[0] == math.inf
    assert math.isnan(percentiles_counting_failures([], [], [50])[0])
    assert cell(math.inf) == "failed" and cell(0.01234) == "0.0123"


def _run(i, err, failed):
    s = {"max_position_error_m": err, "rms_position_error_m": err / 2, "max_yaw_error_rad": err / 10,
         "max_abs_tau": 10.0, "rms_tau": 1.0, "diverged": failed, "tracking_lost": False, "failed": failed, "steps": 10}
    return {"run": i, "pd": s, "geso": s}


def test_montecarlo_summary_counts_every_run(tmp_path):
    from auvtrack.studies.montecarlo import StudySpec
    # 20 runs: 18 succeed with errors 0.01 .. 0.18, 2 fail (their last finite error is tiny: never to be used)
    runs = [_run(i, 0.01 * (i + 1), False) for i in range(18)] + [_run(18, 1e-6, True), _run(19, 1e-6, True)]
    data = aggregate(StudySpec(), 0, 20, runs, 1.0, "test", True)
    e = data["summary"]["geso"]
    assert e["failed"] == 2 and e["failure_rate"] == pytest.approx(0.1) and e["runs"] == 20
    p = e["max_position_error_m"]
    assert p["p50"] == pytest.approx(0.10)           # the 10th of 20 sorted: 0.10, the failures sort last
    assert p["p95"] == math.inf                       # the 19th of 20 falls on a failed run
    assert list(p) == [f"p{x}" for x in PERCENTILES]
    write_json(tmp_path / "mc.json", data)
    back = json.loads((tmp_path / "mc.json").read_text())
    assert back["summary"]["geso"]["max_position_error_m"]["p95"] is None
    assert "counts as +inf" in back["study"]["statistics"]


class _Run:
    """What the robustness table reads of a run."""

    def __init__(self, diverged, lost, err, tau):
        self.diverged, self.tracking_lost = diverged, lost
        self.tau = np.full((3, 6), tau)
        self.message = "diverged at t = 1 s: state is not finite" if diverged else "completed"
        self._m = {"max_position_error_m": err, "rms_position_error_m": err, "max_orientation_error_rad": [err] * 3,
                   "max_abs_tau": [tau] * 6, "diverged": diverged, "tracking_lost": lost,
                   "tracking_lost_at_s": 5.0 if lost else None}

    def metrics(self):
        return self._m


def test_the_robustness_table_marks_failures_and_keeps_columns_apart():
    table = effort_table({"ok run": _Run(False, False, 3.13, 3.88e3), "bad run": _Run(True, False, 0.0, 1e300),
                          "lost run": _Run(False, True, 2.0, 5.0)})
    lines = table.splitlines()
    assert lines[2].split()[2] == "ok" and lines[2].split()[3] == "3.13"
    assert "3.133.88e+03" not in table and "3.88e+03" in lines[2]
    bad = lines[3].split()
    assert bad[2] == "DIVERGED" and bad[3:8] == ["failed"] * 5    # its 0.0 error is not a result
    assert lines[4].split()[2] == "LOST" and "failed" in lines[4]
    assert any("tracking lost at t = 5 s" in x for x in lines)


def test_temporaries_are_hidden_part_files_and_stale_ones_are_swept(tmp_path):
    import os
    import time

    from auvtrack.io.files import STALE_SECONDS, atomic_write, output_folder
    seen = []
    atomic_write(tmp_path / "result.nc", lambda p: (seen.append(p.name), p.write_bytes(b"x")))
    assert seen[0].startswith(".result.nc.") and seen[0].endswith(".part")
    assert not list(tmp_path.glob("*.nc.*")) and [p.name for p in tmp_path.glob("*.nc")] == ["result.nc"]
    old, fresh, mine = (tmp_path / ".result.nc.abcd1234.part", tmp_path / ".result.csv.efgh5678.part",
                        tmp_path / "notes.part")
    for f in (old, fresh, mine):
        f.write_text("left behind")
    t = time.time() - 2 * STALE_SECONDS
    os.utime(old, (t, t))
    output_folder(tmp_path)
    assert not old.exists() and fresh.exists() and mine.exists()   # a live writer's and the user's files stay


def test_an_output_folder_that_cannot_take_a_file_is_refused_before_work(tmp_path, monkeypatch):
    import tempfile

    from auvtrack.errors import ConfigurationError
    from auvtrack.io.files import output_folder

    def refuse(*args, **kwargs):
        raise PermissionError(13, "Permission denied")
    monkeypatch.setattr(tempfile, "mkstemp", refuse)
    with pytest.raises(ConfigurationError, match="cannot write there") as err:
        output_folder(tmp_path / "out")
    assert err.value.field == "--out" and "\n" not in str(err.value)


def test_a_run_that_diverges_at_once_is_not_a_zero_error():
    """A diverged run's metrics skip no sample silently: its errors are +inf, its sound figures apart."""
    from auvtrack.model.vehicle import load_vehicle
    from auvtrack.planning import mission_reference
    from auvtrack.sim.engine import simulate
    ref = mission_reference(np.array([[0.0, 0, 0], [5.0, 0, 0], [10.0, 0, 0]]), np.array([0.0, 0.5, 0.0]), T=0.1)
    run = simulate(ref, load_vehicle("paper-auv"), tail=1.0, disturbance=None,
                   nu0=np.array([1e9, 0, 0, 0, 0, 0]))                 # absurd from the first step
    m = run.metrics()
    assert run.diverged and m["failed"]
    assert m["max_position_error_m"] == math.inf and m["max_orientation_error_rad"] == [math.inf] * 3
    assert m["sound_samples"] <= m["samples"] and "errors_until_divergence" in m
    from auvtrack.io.results import compare_metrics
    table = compare_metrics({"absurd": run}).splitlines()
    assert next(line for line in table if line.startswith("max position error")).split()[-1] == "failed"
