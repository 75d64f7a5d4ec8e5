"""``auvtrack robustness``: the table, and a divergence reported in full."""

import json

import numpy as np

from auvtrack.cli.main import main
from auvtrack.control.settings import ObserverSettings
from auvtrack.model.vehicle import load_vehicle
from auvtrack.planning import paper_reference
from auvtrack.sim.disturbances import paper_disturbance
from auvtrack.sim.engine import simulate


def test_divergence_message_is_printed_whole(tmp_path, capsys):
    # The paper's law and observer eigenvalues on the continuous plant diverge within seconds
    # (NOTES.md); the same run through the API gives the message the command must print.
    expected = simulate(paper_reference(), load_vehicle("paper-auv"), plant="rk4", law="paper",
                        observer=ObserverSettings(), disturbance=paper_disturbance())
    assert expected.diverged
    whole = " ".join(expected.message.split())
    assert whole.startswith("diverged at t = ") and whole.endswith("]")  # ends with the nu array

    target = tmp_path / "robustness.json"
    assert main(["robustness", "--plant", "rk4", "--law", "paper", "--json", str(target)]) == 1
    out = capsys.readouterr().out
    assert f"PD + GESO: {whole}" in out.splitlines()
    row = next(line for line in out.splitlines() if line.startswith("PD + GESO "))
    assert row.split()[3] == "DIVERGED" and row.split()[4] == "failed"     # status first; its errors are no result
    data = json.loads(target.read_text())
    assert data["PD + GESO"]["message"] == whole and data["PD + GESO"]["diverged"] is True
    assert data["PD only"]["message"] == "completed" and data["PD only"]["diverged"] is False
    # the diverged run's errors are null (it did not track), the figures up to the divergence kept apart
    assert data["PD + GESO"]["max_position_error_m"] is None and expected.metrics()["max_position_error_m"] == np.inf
    assert np.isclose(data["PD + GESO"]["errors_until_divergence"]["max_position_error_m"],
                      expected.metrics()["errors_until_divergence"]["max_position_error_m"])
