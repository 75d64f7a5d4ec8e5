"""Monte Carlo: seeded runs, local processes and a Dask cluster give the same results."""

import json

import pytest

from auvtrack.cli.main import main
from auvtrack.errors import ConfigurationError, SimulationError
from auvtrack.studies import montecarlo
from auvtrack.studies.montecarlo import Distributions, StudySpec, run_montecarlo

SPEC = StudySpec(distributions=Distributions(uncertainty=0.01, current_speed=0.1))


def _strip(data):
    return [{k: r[k] for k in ("run", "options", "pd", "geso")} for r in data["runs"]]


@pytest.fixture(scope="module")
def serial():
    return run_montecarlo(SPEC, 6, seed=11, workers=1, progress=False)


def test_serial_runs_are_reproducible_and_distinct(serial):
    again = run_montecarlo(SPEC, 6, seed=11, workers=1, progress=False)
    assert _strip(again) == _strip(serial)
    other = run_montecarlo(SPEC, 6, seed=12, workers=1, progress=False)
    assert _strip(other) != _strip(serial)
    factors = [tuple(r["options"]["factors_M_D_g"]) for r in serial["runs"]]
    assert len(set(factors)) == 6
    assert all(0.99 <= f <= 1.01 for fs in factors for f in fs)


def test_local_processes_equal_serial(serial):
    parallel = run_montecarlo(SPEC, 6, seed=11, workers=2, progress=False)
    assert _strip(parallel) == _strip(serial)
    assert parallel["study"]["engine"].startswith("local processes")


@pytest.mark.slow
def test_dask_local_cluster_equals_serial(serial):
    distributed = pytest.importorskip("distributed")
    import dask

    before = dask.config.get("scheduler", None)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, host="127.0.0.1", processes=True,
                                  dashboard_address=None) as cluster:
        data = run_montecarlo(SPEC, 6, seed=11, scheduler=cluster.scheduler_address, progress=False)
        # the study's client is not the default: later xarray writes (NetCDF results) must not go to it
        assert dask.config.get("scheduler", None) == before
        with pytest.raises(ValueError):
            distributed.default_client()
    assert _strip(data) == _strip(serial)
    assert data["study"]["engine"].startswith("dask tcp://127.0.0.1")


def test_aggregate_percentiles_and_counts(serial):
    s = serial["summary"]
    for c in ("pd", "geso"):
        ok = [r[c]["max_position_error_m"] for r in serial["runs"] if not r[c]["diverged"]]
        assert s[c]["diverged"] == 6 - len(ok)
        if ok:
            assert min(ok) <= s[c]["max_position_error_m"]["p50"] <= max(ok)
    # the GESO helps under the paper's disturbance with a near-exact model
    assert s["geso"]["max_position_error_m"]["p50"] < s["pd"]["max_position_error_m"]["p50"] / 10


def test_unreachable_scheduler_is_an_error():
    # the connection is given up after connect_timeout (not timed here: timings belong in benchmarks)
    with pytest.raises(SimulationError, match="cannot reach the Dask scheduler at tcp://127.0.0.1:9"):
        run_montecarlo(SPEC, 2, scheduler="tcp://127.0.0.1:9", connect_timeout=2.0, progress=False)


def test_failure_keeps_finished_runs(tmp_path, monkeypatch):
    real = montecarlo.run_one

    def failing(spec, seed, index):
        if index == 3:
            raise RuntimeError("worker lost")
        return real(spec, seed, index)

    monkeypatch.setattr(montecarlo, "run_one", failing)
    out = tmp_path / "mc.json"
    with pytest.raises(RuntimeError, match="worker lost"):
        run_montecarlo(SPEC, 6, seed=1, workers=1, out=out, progress=False)
    data = json.loads(out.read_text())
    assert data["study"]["complete"] is False
    assert [r["run"] for r in data["runs"]] == [0, 1, 2]


def test_bad_input():
    with pytest.raises(ConfigurationError, match="--runs 0"):
        run_montecarlo(SPEC, 0)
    with pytest.raises(ConfigurationError, match="uncertainty"):
        Distributions(uncertainty=1.5)
    with pytest.raises(ConfigurationError, match="current_speed"):
        Distributions(current_speed=-1)


def test_cli_writes_file_and_plot(tmp_path, capsys):
    assert main(["montecarlo", "--runs", "3", "--workers", "1", "--out", str(tmp_path)]) == 0
    data = json.loads((tmp_path / "montecarlo.json").read_text())
    assert data["study"]["runs_done"] == 3 and data["study"]["complete"] is True
    assert (tmp_path / "montecarlo.png").read_bytes()[:4] == b"\x89PNG"
    assert "vehicle-steps/s" in capsys.readouterr().out
    assert main(["montecarlo", "--runs", "0", "--out", str(tmp_path)]) == 2


def test_bad_scheduler_address_and_workers():
    with pytest.raises(SimulationError, match="cannot reach the Dask scheduler at garbage"):
        run_montecarlo(SPEC, 2, scheduler="garbage", connect_timeout=2.0, progress=False)
    with pytest.raises(ConfigurationError, match="--workers 0"):
        run_montecarlo(SPEC, 2, workers=0, progress=False)


def test_a_failed_connection_leaves_no_client_to_be_finalised_later():
    # a Client left to a later garbage collection closes its loop from __del__: inside a LocalCluster's start
    # that deadlocked a test process
    import gc

    distributed = pytest.importorskip("distributed")
    with pytest.raises(SimulationError, match="cannot reach the Dask scheduler at garbage"):
        run_montecarlo(SPEC, 2, scheduler="garbage", connect_timeout=2.0, progress=False)
    assert not [o for o in gc.get_objects() if isinstance(o, distributed.Client)]


def test_scheduler_without_workers_is_an_error():
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, host="127.0.0.1", processes=True, dashboard_address=None) as cluster:
        with pytest.raises(SimulationError, match="has no workers"):
            run_montecarlo(SPEC, 2, scheduler=cluster.scheduler_address, connect_timeout=2.0, progress=False)

