"""Vehicle files: loading, validation messages that name the field, user files."""

import tomllib
from importlib import resources

import numpy as np
import pytest

from auvtrack.errors import VehicleFileError
from auvtrack.model.vehicle import lamb_k_factors, load_vehicle, shipped_vehicles

# the [parameters] of the shipped REMUS 100 (its [hydrodynamics], fins and propeller are tested in test_remus100.py)
REMUS_TEXT = (resources.files("auvtrack") / "data" / "vehicles" / "remus100.toml").read_text().split("\n[hydrodynamics]")[0] + "\n"


def _write(tmp_path, text):
    path = tmp_path / "vehicle.toml"
    path.write_text(text)
    return path


def test_shipped_vehicles():
    assert {"paper-auv", "remus100"} <= set(shipped_vehicles())


def test_user_file_loads_like_the_shipped_one(tmp_path):
    user = load_vehicle(_write(tmp_path, REMUS_TEXT))
    np.testing.assert_array_equal(user.M, load_vehicle("remus100").M)
    full = (resources.files("auvtrack") / "data" / "vehicles" / "remus100.toml").read_text()
    assert load_vehicle(_write(tmp_path, full)).hydrodynamics == load_vehicle("remus100").hydrodynamics


def test_explicit_coefficients_override_constructions(tmp_path):
    text = REMUS_TEXT + '\n'.join([
        'added_mass = { value = [1.0, 2.0, 3.0, 0.01, 0.2, 0.3], unit = "kg, kg m^2", source = "test" }',
        'linear_damping = { value = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0], unit = "N s/m, N m s/rad", source = "test" }',
    ]) + "\n"
    v = load_vehicle(_write(tmp_path, text))
    np.testing.assert_array_equal(np.diag(v.M_A), [1.0, 2.0, 3.0, 0.01, 0.2, 0.3])
    np.testing.assert_array_equal(v.d_linear, [1, 2, 3, 4, 5, 6])


def test_lamb_k_factors_sphere_limit():
    # For a sphere k1 = k2 = 1/2 and k' = 0 (Lamb); a nearly spherical spheroid approaches that.
    k1, k2, kp = lamb_k_factors(1.0, 0.9999)
    assert k1 == pytest.approx(0.5, abs=1e-3)
    assert k2 == pytest.approx(0.5, abs=1e-3)
    assert kp == pytest.approx(0.0, abs=1e-3)


@pytest.mark.parametrize(
    "old, new, message",
    [
        ('length = { value = 1.6, unit = "m",', 'length = { unit = "m",', "parameters.length is missing 'value'"),
        ('length = { value = 1.6,', 'length = { value = "long",', "parameters.length: value 'long' is not numeric"),
        ('length = { value = 1.6,', 'length = { value = -1.6,', "parameters.length: value -1.6 must be > 0"),
        ('rho = { value = 1026.0,', 'rho = { value = nan,', "parameters.rho: value nan is not finite"),
        ('rho = { value = 1026.0,', 'rho = { value = inf,', "parameters.rho: value inf is not finite"),
        ('r_g = { value = [0.0, 0.0, 0.02]', 'r_g = { value = [0.0, 0.02]', "parameters.r_g: value .* must be a list of 3 numbers"),
        ('unit = "kg/m^3"', 'unit = "g/cm^3"', "parameters.rho has unit 'g/cm\\^3'; expected 'kg/m\\^3'"),
        ('yaw_time_constant = { value = 1.0, unit = "s", source = "Fossen, remus100 model: T_yaw = 1 s" }\n', '',
         "missing field parameters.yaw_time_constant"),
        ('schema = 1', 'schema = 2', "schema = 2; expected schema = 1"),
        ('length = { value', 'lenght = { value', "unknown fields \\['parameters.lenght'\\]"),
        ('source = "Fossen, remus100 model: L = 1.6 m"', 'source = ""', "parameters.length: 'source' must be"),
    ],
)
def test_bad_vehicle_file_names_the_field(tmp_path, old, new, message):
    assert old in REMUS_TEXT
    path = _write(tmp_path, REMUS_TEXT.replace(old, new, 1))
    with pytest.raises(VehicleFileError, match=message):
        load_vehicle(path)


def test_malformed_toml_and_unknown_names(tmp_path):
    with pytest.raises(VehicleFileError, match="not valid TOML"):
        load_vehicle(_write(tmp_path, "schema = = 1"))
    with pytest.raises(VehicleFileError, match="unknown vehicle 'nautilus'"):
        load_vehicle("nautilus")
    with pytest.raises(VehicleFileError, match="vehicle file .*missing.toml: cannot read it: No such file"):
        load_vehicle(tmp_path / "missing.toml")


def test_shipped_files_give_every_number_a_unit_and_source():
    for name in shipped_vehicles():
        text = (resources.files("auvtrack") / "data" / "vehicles" / f"{name}.toml").read_text()
        params = tomllib.loads(text)["parameters"]
        for field, entry in params.items():
            assert set(entry) == {"value", "unit", "source"}, field
            assert entry["source"].strip(), field


def test_overflowing_parameters_name_the_problem(tmp_path):
    huge_cg = REMUS_TEXT.replace('r_g = { value = [0.0, 0.0, 0.02]', 'r_g = { value = [0.0, 0.0, 1e308]')
    with pytest.raises(VehicleFileError, match="not finite"):
        load_vehicle(_write(tmp_path, huge_cg))
    huge = REMUS_TEXT.replace("length = { value = 1.6,", "length = { value = 1e200,").replace(
        "diameter = { value = 0.19,", "diameter = { value = 1e199,")
    with pytest.raises(VehicleFileError, match="overflows|not finite"):
        load_vehicle(_write(tmp_path, huge))


def test_vehicle_command_without_argument_lists_the_shipped_vehicles(capsys):
    from auvtrack.cli.main import main

    assert main(["vehicle"]) == 0
    lines = capsys.readouterr().out.splitlines()
    rows = {line.split()[0]: line.split(maxsplit=2) for line in lines[1:] if line.split()[0] in shipped_vehicles()}
    assert set(rows) == set(shipped_vehicles())
    # masses: the paper's m (section VI), and REMUS 100 as the water its spheroid displaces,
    # 4/3 pi rho a b^2 with L = 1.6 m, D = 0.19 m, rho = 1026 kg/m^3 (NOTES.md, Fossen's simulator)
    assert float(rows["paper-auv"][1]) == pytest.approx(132.535, abs=5e-4)
    assert float(rows["remus100"][1]) == pytest.approx(4 / 3 * np.pi * 1026 * 0.8 * 0.095**2, abs=5e-4)
    for name, (_, _, description) in rows.items():
        assert description == load_vehicle(name).description  # one line each
