"""Parts added by registration: a toy control law, a toy plant, a toy observer and a toy output format.

Nothing in the package is touched: the parts are defined and registered from the
tests (tests/toy_parts.py), a scenario names them, and the schema, the CLI
choices and the simulator find them through the registries.  The toy law is
eq. (31) of the paper written out again from the printed formula; the toy plant
is the forward-Euler model (26)-(27) written out again.  Run through the same
scenario they must give what the shipped ``paper`` law on the ``euler`` plant gives.

The toy run happens in a subprocess with its own numba cache folder: numba's
cache index of the simulation loop records the classes of the parts it was
compiled for, and a process that cannot import the tests' module must not find
them in the shared cache.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import toy_parts

from auvtrack.cli.main import build_parser
from auvtrack.control.laws import LAWS
from auvtrack.control.observers import OBSERVERS
from auvtrack.io.scenario import parse_scenario
from auvtrack.plants import PLANTS

SCENARIO = toy_parts.SCENARIO
HERE = Path(__file__).resolve().parent


@pytest.fixture
def toy_parts_registered():
    toy_parts.register()
    yield
    LAWS.unregister("toy-pd")
    PLANTS.unregister("toy-euler")
    OBSERVERS.unregister("toy-count")


@pytest.mark.slow
def test_a_registered_law_and_plant_run_a_scenario(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), PYTHONPATH=str(HERE))
    proc = subprocess.run([sys.executable, str(HERE / "toy_parts.py")], env=env, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    r = json.loads(proc.stdout.strip().splitlines()[-1])
    assert r["diverged"] == [False, False]
    assert r["steps"][0] == r["steps"][1] > 500
    # the same equations written twice: equal to rounding, over a disturbed mission with the GESO on
    assert r["eta_diff"] <= 1e-9 * r["eta_scale"]
    assert r["tau_diff"] <= 1e-9 * r["tau_scale"]
    assert r["d_hat_max"] > 1.0          # the observer did act: the comparison is not trivial
    assert r["law"] == "toy-pd" and r["plant"] == "toy-euler"
    # the toy observer, named by [controller.observer] kind: started once, updated once per step,
    # its estimate read before each update (d_hat = 0, 1, 2, ...), gamma untouched (PD alone's run)
    assert r["counting_steps"] > 500
    assert r["counting_dhat_is_count"] and r["counting_eta_equal"]


def test_registered_parts_are_offered_by_the_cli(toy_parts_registered):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    paper = sub.choices["paper"]
    plant_choices = next(a.choices for a in paper._actions if a.dest == "plant")
    law_choices = next(a.choices for a in paper._actions if a.dest == "law")
    assert "toy-euler" in plant_choices and "euler" in plant_choices
    assert "toy-pd" in law_choices and "sampled" in law_choices


def test_a_registered_part_passes_the_scenario_schema(toy_parts_registered):
    scenario = parse_scenario(SCENARIO.format(law="toy-pd", plant="toy-euler"))
    assert scenario.control_law == "toy-pd" and scenario.plant.kind == "toy-euler"
    counting = parse_scenario(SCENARIO.format(law="paper", plant="euler").replace("order = 4",
                                                                               'order = 4\nkind = "toy-count"'))
    assert counting.observer_settings.kind == "toy-count"


def test_an_unknown_part_names_what_is_registered():
    from auvtrack.io.scenario import ScenarioError

    with pytest.raises(ScenarioError) as err:
        parse_scenario(SCENARIO.format(law="nonesuch", plant="euler"))
    assert "controller.law" in str(err.value)
    assert "'paper'" in str(err.value) and "'sampled'" in str(err.value)


def test_a_registered_output_format_is_written_by_run(tmp_path):
    import json

    from auvtrack.cli.main import main
    from auvtrack.io.results import load_result
    from auvtrack.io.writers import WRITERS, register_writer

    def write_json_positions(result, path, scenario):
        path.write_text(json.dumps({"t": result.t.tolist(), "x": result.eta[:, 0].tolist()}))
        return path

    register_writer("toy-json", "positions.json", write_json_positions, description="x(t) as JSON, from a test")
    try:
        scenario = tmp_path / "s.toml"
        scenario.write_text(SCENARIO.format(law="paper", plant="euler"))
        out = tmp_path / "out"
        assert main(["run", str(scenario), "--out", str(out), "--no-figures", "--formats", "toy-json", "netcdf"]) == 0
    finally:
        WRITERS.unregister("toy-json")
    data = json.loads((out / "positions.json").read_text())
    reference = load_result(out / "result.nc")                       # the shipped format, read back
    assert data["x"] == reference.eta[:, 0].tolist() and data["t"] == reference.t.tolist()
    assert not (out / "result.csv").exists()                          # only the formats asked for
