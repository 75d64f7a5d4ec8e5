"""Every loader of a TOML data file through the same hostile files: a one-line error naming the file, in bounded
time and memory (auvtrack.model.datafile, the one reader they share)."""

from __future__ import annotations

import os
import tracemalloc

import numpy as np
import pytest

from auvtrack.errors import AuvtrackError
from auvtrack.io.scenario import MAX_FILE_BYTES, load_scenario
from auvtrack.model.thrusters import MAX_CURVE_FILE_BYTES, load_curve
from auvtrack.model.vehicle import MAX_VEHICLE_FILE_BYTES, load_vehicle
from auvtrack.navigation.sensors import MAX_SENSOR_FILE_BYTES, load_sensors
from auvtrack.studies.benchmark import MAX_SUITE_FILE_BYTES, load_suite

LOADERS = {"scenario": (load_scenario, MAX_FILE_BYTES), "vehicle": (load_vehicle, MAX_VEHICLE_FILE_BYTES),
           "thrust curve": (load_curve, MAX_CURVE_FILE_BYTES), "sensors": (load_sensors, MAX_SENSOR_FILE_BYTES),
           "suite": (load_suite, MAX_SUITE_FILE_BYTES)}


def _hostile(kind: str, folder, limit: int):
    """The file of one hostile kind (always named *.toml, as a user's would be) and what its error must say."""
    path = folder / "file.toml"
    if kind == "fifo":
        os.mkfifo(path)                                   # opened for reading, it blocks until a writer comes
        return path, "a FIFO"
    if kind == "device":
        path.symlink_to("/dev/zero")                     # read to its end, it never ends
        return path, "a device"
    if kind == "folder":
        path.mkdir()
        return path, "a folder"
    if kind == "oversize":
        path.write_bytes(b"# a comment\n" * (limit // 12 + 1))
        return path, f"allowed: at most {limit:,} bytes"
    if kind == "latin-1":
        path.write_bytes('name = "café"\n'.encode("latin-1"))
        return path, "not UTF-8 text (invalid continuation byte at byte 11)"
    if kind == "deep":
        path.write_text("a = " + "[" * 100_000 + "]" * 100_000 + "\n")
        return path, "nested too deep to parse; allowed: at most 32 levels"
    if kind == "nested":                                 # parses, but deeper than any loader walks
        path.write_text("a = " + "[" * 40 + "]" * 40 + "\n")
        return path, "nested 33 levels deep; allowed: at most 32"
    if kind == "nul":
        path.write_text('name = "a\\u0000b"\n')
        return path, "field name holds the control character '\\x00' at position 1"
    raise AssertionError(kind)


@pytest.mark.timeout(10)
@pytest.mark.parametrize("kind", ["fifo", "device", "folder", "oversize", "latin-1", "deep", "nested", "nul"])
@pytest.mark.parametrize("loader", list(LOADERS))
def test_every_loader_refuses_a_hostile_file_in_one_line(tmp_path, loader, kind):
    load, limit = LOADERS[loader]
    path, says = _hostile(kind, tmp_path, limit)
    tracemalloc.start()
    try:
        with pytest.raises(AuvtrackError) as exc:
            load(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    message = str(exc.value)
    assert "\n" not in message and str(path) in message and says in message, message
    assert peak < 1 << 30, peak                          # 1 GB; the oversize files stop at their limit


@pytest.mark.timeout(60)
def test_ten_thousand_disturbances_check_and_sample_in_bounded_memory(tmp_path):
    """500 [[disturbances]] passed check and then overflowed the stack when sampled (a chain of nested sums);
    10,000 took 3 GB in check (each partial sum's description held every term before it)."""
    from auvtrack.io.scenario import find_scenario, parse_scenario
    from auvtrack.sim.disturbances import sample

    base = open(find_scenario("paper_nominal")._source, encoding="utf-8").read()
    steps = "".join(f'\n[[disturbances]]\nkind = "step"\nvalue = [0.001, 0, 0, 0, 0, {i % 3}]\nstart = {i}.0\n'
                    for i in range(10_000))
    tracemalloc.start()
    try:
        scenario = parse_scenario(base + steps, source="many.toml")
        disturbance = scenario.disturbance
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 300 << 20, peak                       # 300 MB
    assert len(repr(disturbance)) < 200 * 10_000        # linear in the terms
    t = np.array([0.0, 4_999.5, 20_000.0])
    d = sample(disturbance, t)
    # analytic: the steps that started by t, each 1 mN of surge and (i mod 3) N m of yaw
    started = [np.arange(10_000)[np.arange(10_000) <= x] for x in t]
    np.testing.assert_allclose(d[:, 0], [1e-3 * len(s) for s in started], rtol=1e-12)
    np.testing.assert_allclose(d[:, 5], [float(np.sum(s % 3)) for s in started], rtol=1e-12)


def test_a_sum_of_disturbances_takes_plain_functions_of_time_as_before():
    from auvtrack.sim.disturbances import Step, sample

    push = lambda t: np.outer(np.asarray(t), [0, 0, 0, 0, 0, 1.0])   # noqa: E731 - a user's d(t), not a Disturbance
    t = np.array([0.0, 1.0, 2.0])
    for total in (Step([1.0, 0, 0, 0, 0, 0]) + push, push + Step([1.0, 0, 0, 0, 0, 0]) + Step([0, 2.0, 0, 0, 0, 0])):
        d = sample(total, t)
        np.testing.assert_array_equal(d[:, 0], [1.0, 1.0, 1.0])
        np.testing.assert_array_equal(d[:, 5], t)


@pytest.mark.timeout(10)
def test_a_vehicle_file_with_thousands_of_thrusters_is_refused_at_once(tmp_path):
    """2,000 [[thrusters]] fit in the vehicle file's 1 MB, and their allocation would take 64 MB of scratch and an
    n^3 active-set step: refused in one line, with the bound."""
    from auvtrack.model.shipped import shipped_file
    from auvtrack.model.thrusters import MAX_THRUSTERS

    text = shipped_file("vehicles", "bluerov2-heavy").read_text(encoding="utf-8")
    head = text[:text.index("[[thrusters]]")]
    block = ('[[thrusters]]\nname = "T{i}"\nposition = {{ value = [0.1, 0.1, 0.0], unit = "m", source = "s" }}\n'
             'direction = {{ value = [1.0, 0.0, 0.0], unit = "1", source = "s" }}\ncurve = "t200"\n'
             'time_constant = {{ value = 0.03, unit = "s", source = "s" }}\n\n')
    path = tmp_path / "many.toml"
    path.write_text(head + "".join(block.format(i=i) for i in range(2_000)))
    assert path.stat().st_size < MAX_VEHICLE_FILE_BYTES
    with pytest.raises(AuvtrackError, match=rf"2,000 \[\[thrusters\]\]; allowed: at most {MAX_THRUSTERS}") as exc:
        load_vehicle(path)
    assert "\n" not in str(exc.value)
