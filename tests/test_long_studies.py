"""Long studies: stopped by a signal within seconds with no orphan, resumed to the uninterrupted result, and
the tasks of a worker that died run again (local processes and Dask), a lost Dask cluster reported in one line.

Every process a test starts it also ends; every wait is bounded (pytest-timeout as a backstop).
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from auvtrack.errors import ConfigurationError, SimulationError
from auvtrack.io.files import write_json
from auvtrack.studies.montecarlo import StudySpec, run_montecarlo
from auvtrack.studies.tasks import JOURNAL, Journal, run_study, run_tasks, study_folder

sys.path.insert(0, str(Path(__file__).parent))
import task_functions  # noqa: E402

COMPILE_NOTICE = "auvtrack: compiling"


def _lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.strip() and not line.startswith(COMPILE_NOTICE)]


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid`` (from /proc)."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                stat = (entry / "stat").read_text()
                parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    found, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parents.items() if pp in frontier} - found
        found |= frontier
    return found


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"          # a zombie has exited


def _journal_tasks(folder: Path) -> int:
    path = folder / JOURNAL
    return max(0, len(path.read_text().splitlines()) - 1) if path.exists() else 0


def _wait_for_tasks(proc: subprocess.Popen, folder: Path, n: int, timeout: float = 240.0) -> None:
    deadline = time.monotonic() + timeout
    while _journal_tasks(folder) < n:
        assert proc.poll() is None, f"the study ended (exit {proc.returncode}) before {n} runs were recorded"
        assert time.monotonic() < deadline, f"fewer than {n} runs recorded after {timeout} s"
        time.sleep(0.05)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


# ------------------------------------------------------------------------------------------------ journal

def test_journal_resumes_skips_a_cut_line_and_refuses_another_study(tmp_path):
    path = tmp_path / JOURNAL
    with Journal(path, {"runs": 4, "seed": 1}) as j:
        j.add(0, {"x": 1.5, "worst": float("inf")})
        j.add(2, {"x": -0.1, "worst": 3.0})
    with open(path, "a") as fh:                      # a kill in the middle of a line
        fh.write('{"result": {"x": 7')
    resumed = Journal(path, {"runs": 4, "seed": 1}, resume=True)
    # floats (an infinity too) come back exactly; the cut line's task is simply missing
    assert resumed.done == {0: {"x": 1.5, "worst": float("inf")}, 2: {"x": -0.1, "worst": 3.0}}
    resumed.add(1, {"x": 2.0, "worst": 0.0})
    resumed.close()
    again = Journal(path, {"runs": 4, "seed": 1}, resume=True)
    assert sorted(again.done) == [0, 1, 2]           # the appended line did not join the cut one
    again.close()

    with pytest.raises(ConfigurationError) as exc:
        Journal(path, {"runs": 4, "seed": 2}, resume=True)
    assert "another study" in str(exc.value) and "'seed'" in str(exc.value) and "\n" not in str(exc.value)
    with pytest.raises(ConfigurationError, match="no study to resume"):
        Journal(tmp_path / "elsewhere.jsonl", {}, resume=True)
    (tmp_path / "junk.jsonl").write_text("not json\n")
    with pytest.raises(ConfigurationError, match="not a study journal"):
        Journal(tmp_path / "junk.jsonl", {}, resume=True)


def test_a_new_study_never_replaces_an_interrupted_one(tmp_path):
    path = tmp_path / JOURNAL
    with Journal(path, {"runs": 4}) as j:             # interrupted: two runs finished, never marked finished
        j.add(0, 1.0)
        j.add(1, 2.0)
    kept = path.read_bytes()
    with pytest.raises(ConfigurationError) as exc:
        Journal(path, {"runs": 5})
    assert exc.value.field == "--out" and "2 runs finished" in str(exc.value) and f"--resume {tmp_path}" in str(exc.value)
    assert path.read_bytes() == kept                  # nothing of it was touched
    # the study's own API refuses the folder too, before it removes anything
    out = tmp_path / "montecarlo.json"
    out.write_text("{}")
    with pytest.raises(ConfigurationError, match="interrupted study"):
        run_montecarlo(StudySpec(plant="rk4"), 4, seed=0, workers=1, out=out)
    assert path.read_bytes() == kept and out.read_text() == "{}"
    # resumed to its end, it is marked finished, and a new study may then take the folder
    with Journal(path, {"runs": 4}, resume=True) as j:
        j.add(2, 3.0)
        j.add(3, 4.0)
        j.finish()
    Journal(path, {"runs": 5}).close()
    # a journal with no finished run holds nothing to lose
    Journal(path, {"runs": 6}).close()
    Journal(path, {"runs": 7}).close()


def test_study_folder_of_out_and_resume(tmp_path):
    assert study_folder(None, None, Path("results/x")) == Path("results/x")
    assert study_folder(tmp_path, None, Path("results/x")) == tmp_path
    assert study_folder(None, tmp_path, Path("results/x")) == tmp_path
    with pytest.raises(ConfigurationError, match="writes into its own folder"):
        study_folder(tmp_path / "a", tmp_path, Path("results/x"))
    with pytest.raises(ConfigurationError, match="no such folder"):
        study_folder(None, tmp_path / "missing", Path("results/x"))


def test_run_study_takes_the_journal_and_runs_only_the_rest(tmp_path):
    tasks = [(i,) for i in range(12)]
    with Journal(tmp_path / JOURNAL, "squares") as j:
        j.add(3, 9)
        j.add(5, 999)        # a recorded result is taken as it is: proof that task 5 did not run again
    results: dict = {}
    with Journal(tmp_path / JOURNAL, "squares", resume=True) as j:
        run_study(task_functions.square, tasks, results, journal=j, workers=1)
    assert results == {i: (999 if i == 5 else i * i) for i in range(12)}
    with Journal(tmp_path / JOURNAL, "squares", resume=True) as j:
        assert j.done == results


# ----------------------------------------------------------------------------------------- dead workers

@pytest.mark.timeout(120)
def test_a_dead_local_worker_has_its_task_run_again(tmp_path):
    marker = tmp_path / "died"
    tasks = [(i, str(marker), 7, 0.02) for i in range(30)]
    got = dict(run_tasks(task_functions.square, tasks, workers=2))
    assert marker.exists(), "the worker did not die: the test proves nothing"
    assert got == {i: i * i for i in range(30)}


@pytest.mark.timeout(180)
def test_a_dead_dask_worker_has_its_task_run_again(tmp_path):
    distributed = pytest.importorskip("distributed")
    marker = tmp_path / "died"
    tasks = [(i, str(marker), 7, 0.02) for i in range(30)]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cl, \
            distributed.Client(cl, set_as_default=False) as client:
        got = dict(run_tasks(task_functions.square, tasks, scheduler=client, stall_timeout=60))
    assert marker.exists(), "the worker did not die: the test proves nothing"
    assert got == {i: i * i for i in range(30)}


@contextlib.contextmanager
def _dask_cluster(tmp_path, workers: int = 1):
    """A scheduler and workers as processes of their own (no nanny: a killed worker stays dead)."""
    port = _free_port()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(Path(__file__).parent), os.environ.get("PYTHONPATH", "")])}
    log = open(tmp_path / "dask.log", "w")
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                              "--port", str(port), "--no-dashboard"], stdout=log, stderr=log, env=env)
    procs = [sched]
    try:
        address = f"tcp://127.0.0.1:{port}"
        for _ in range(workers):
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--no-nanny",
                                           "--nthreads", "1", "--no-dashboard"], stdout=log, stderr=log, env=env))
        yield address, sched, procs[1:]
    finally:
        for p in procs:
            p.kill()
        for p in procs:
            p.wait(10)
        log.close()


@pytest.mark.slow
@pytest.mark.timeout(180)
def test_no_dask_worker_left_is_one_error_not_a_hang(tmp_path):
    pytest.importorskip("distributed")
    tasks = [(i, None, -1, 0.3) for i in range(200)]
    with _dask_cluster(tmp_path) as (address, _, workers):
        got = {}
        with pytest.raises(SimulationError) as exc:
            for i, r in run_tasks(task_functions.square, tasks, scheduler=address, connect_timeout=60,
                                  stall_timeout=3):
                got[i] = r
                if len(got) == 3:
                    workers[0].kill()
                    killed = time.monotonic()
    waited = time.monotonic() - killed
    assert "no worker" in str(exc.value) and "for 3 s" in str(exc.value) and "\n" not in str(exc.value)
    assert 3 <= waited < 30, waited          # the stall bound, then the message (a worker's task is 0.3 s)
    assert all(r == i * i for i, r in got.items()) and len(got) >= 3
    assert "continue with --resume" in str(exc.value)


@pytest.mark.timeout(60)
def test_a_study_without_a_journal_is_not_told_to_resume(tmp_path):
    # tune's confirmation keeps no journal: --resume could not continue it, so the message says to run it again
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=None) as cl, \
            distributed.Client(cl, set_as_default=False) as client:
        for journal, advice in ((None, "run it again"), (Journal(tmp_path / JOURNAL, "s"), "continue with --resume")):
            with pytest.raises(SimulationError, match="no worker") as exc:
                run_study(task_functions.square, [(1,), (2,)], {}, journal=journal, scheduler=client,
                          stall_timeout=0.5)
            assert advice in str(exc.value) and "\n" not in str(exc.value)
            if journal is not None:
                journal.close()


@pytest.mark.slow
@pytest.mark.timeout(300)
def test_a_lost_dask_scheduler_is_one_line_and_keeps_the_finished_runs(tmp_path):
    pytest.importorskip("distributed")
    out = tmp_path / "mc"
    with _dask_cluster(tmp_path, workers=1) as (address, sched, _):
        proc = subprocess.Popen([sys.executable, "-m", "auvtrack", "montecarlo", "--runs", "300", "--plant", "rk4",
                                 "--scheduler", address, "--out", str(out), "--no-plot"],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        try:
            _wait_for_tasks(proc, out, 3)
            sched.kill()
            stdout, stderr = proc.communicate(timeout=60)
        finally:
            proc.kill()
    assert proc.returncode == 2
    lines = _lines(stderr)
    assert len(lines) == 1 and "lost the Dask scheduler" in lines[0], stderr
    data = json.loads((out / "montecarlo.json").read_text())
    assert data["study"]["complete"] is False
    assert data["study"]["runs_done"] == _journal_tasks(out) >= 3


# ---------------------------------------------------------------------------------- stop, then resume

MC = ["--runs", "40", "--plant", "rk4", "--workers", "2", "--no-plot"]


def _stop_montecarlo(out: Path, send) -> tuple[subprocess.CompletedProcess, float, set[int]]:
    """Start the study, wait for a few runs, call ``send(proc)``; (result, seconds to stop, its workers)."""
    proc = subprocess.Popen([sys.executable, "-m", "auvtrack", "montecarlo", *MC, "--out", str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, start_new_session=True)
    try:
        _wait_for_tasks(proc, out, 4)
        workers = _descendants(proc.pid)
        assert len(workers) >= 2, "no worker processes: the test proves nothing"
        t0 = time.monotonic()
        send(proc)
        stdout, stderr = proc.communicate(timeout=30)
        took = time.monotonic() - t0
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
    return subprocess.CompletedProcess(proc.args, proc.returncode, stdout, stderr), took, workers


def _no_orphans(workers: set[int]) -> None:
    deadline = time.monotonic() + 3.0
    while any(_alive(p) for p in workers) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not [p for p in workers if _alive(p)], "worker processes outlived the study"


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The study of MC, run here in one process: what every stopped-and-resumed study must end with."""
    path = tmp_path_factory.mktemp("uninterrupted") / "montecarlo.json"
    write_json(path, run_montecarlo(StudySpec(plant="rk4"), 40, seed=0, workers=1))
    return json.loads(path.read_text())


def _same_study(a: dict, b: dict) -> None:
    assert a["runs"] == b["runs"]
    assert a["summary"] == b["summary"]


@pytest.mark.slow
@pytest.mark.timeout(600)
@pytest.mark.parametrize("how", ["SIGINT to the group", "SIGTERM to the parent"])
def test_a_signal_stops_the_study_in_seconds_and_resume_finishes_it(tmp_path, how, uninterrupted):
    out = tmp_path / "mc"
    if how == "SIGINT to the group":
        stopped, took, workers = _stop_montecarlo(out, lambda p: os.killpg(p.pid, signal.SIGINT))
        assert stopped.returncode == 130
    else:
        stopped, took, workers = _stop_montecarlo(out, lambda p: p.send_signal(signal.SIGTERM))
        assert stopped.returncode == 143
    assert took < 5.0, f"stopped after {took:.1f} s"
    _no_orphans(workers)
    assert _lines(stopped.stderr) == [f"auvtrack montecarlo: stopped by {how.split()[0]}"], stopped.stderr
    part = json.loads((out / "montecarlo.json").read_text())
    assert part["study"]["complete"] is False
    n_done = part["study"]["runs_done"]
    assert 4 <= n_done < 40 and n_done == _journal_tasks(out)
    assert not list(out.glob("*.part")), "a temporary file was left behind"

    resumed = subprocess.run([sys.executable, "-m", "auvtrack", "montecarlo", *MC, "--resume", str(out)],
                             capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    data = json.loads((out / "montecarlo.json").read_text())
    assert data["study"]["complete"] is True and data["study"]["runs_done"] == 40
    _same_study(data, uninterrupted)


def test_resume_of_another_study_is_refused_in_one_line(tmp_path):
    out = tmp_path / "mc"
    out.mkdir()
    with Journal(out / JOURNAL, {"study": "montecarlo", "runs": 3}):
        pass
    r = subprocess.run([sys.executable, "-m", "auvtrack", "montecarlo", "--runs", "4", "--resume", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    lines = _lines(r.stderr)
    assert len(lines) == 1 and "holds another study" in lines[0], r.stderr


class _Counted:
    """A Tasks-like sequence of a billion squares that counts the tasks made (in this process, where they are)."""

    def __init__(self):
        from auvtrack.studies.tasks import Tasks

        self.made = 0
        self.tasks = Tasks(10**9, self._make)

    def _make(self, i):
        self.made += 1
        return (i,)


@pytest.mark.timeout(60)
@pytest.mark.parametrize("workers", [1, 2])
def test_a_study_of_a_billion_tasks_makes_them_as_they_go_out(workers):
    """10^9 tasks were built up front (MemoryError): now a study makes each as it is sent, at most IN_FLIGHT per
    worker ahead, so the first results come at once whatever the study's size."""
    from auvtrack.studies.tasks import IN_FLIGHT

    counted = _Counted()
    stream = run_tasks(task_functions.square, counted.tasks, workers=workers)
    got = {}
    with contextlib.closing(stream):
        for i, r in stream:
            got[i] = r
            if len(got) == 50:
                break
    assert all(r == i * i for i, r in got.items())
    assert 50 <= counted.made <= 50 + 1 + IN_FLIGHT * workers, counted.made


def test_a_study_beyond_a_million_runs_is_refused_before_anything_runs(tmp_path):
    from auvtrack.studies.benchmark import find_suite, run_benchmark
    from auvtrack.studies.tasks import MAX_STUDY_RUNS

    with pytest.raises(ConfigurationError, match=r"--runs 1000000000 make 1,000,000,000 runs; allowed: at most "
                                                 r"1,000,000 runs in one study") as exc:
        run_montecarlo(StudySpec(), 10**9, out=tmp_path / "mc.json")
    assert exc.value.field == "--runs" and not (tmp_path / "mc.json").exists()
    suite = find_suite("paper-auv")
    draws = MAX_STUDY_RUNS // (len(suite.scenarios) * len(suite.controllers)) + 1
    with pytest.raises(ConfigurationError, match=rf"x {draws:,} draws make .* runs; allowed: at most 1,000,000"):
        run_benchmark(suite, draws=draws, out=tmp_path / "bench", figures=False, progress=False)
    assert not (tmp_path / "bench").exists()


@pytest.mark.timeout(120)
def test_a_worker_that_dies_while_the_caller_handles_a_result_has_its_task_run_again(tmp_path):
    """Tasks go out as results come in: a worker that dies while the caller is busy (a journal write, a slow
    progress bar) breaks the pool before the next submit, which must restart it, not end the study."""
    tasks = [(i, str(tmp_path / "died"), 6) for i in range(40)]
    got = {}
    stream = run_tasks(task_functions.square, tasks, workers=2)
    with contextlib.closing(stream):
        for i, r in stream:
            got[i] = r
            time.sleep(0.05)                                  # the caller busy while task 6's worker dies
    assert (tmp_path / "died").exists()                       # the worker did die
    assert got == {i: i * i for i in range(40)}
