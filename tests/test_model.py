"""The 6-DOF model of paper eq. (1): structural properties and physical laws."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from auvtrack.errors import SingularityError
from auvtrack.model.dynamics import VehicleModel, potential_energy
from auvtrack.model.kinematics import J, J_inv
from auvtrack.model.vehicle import load_vehicle, rigid_body_mass_matrix

VEHICLES = {name: VehicleModel(load_vehicle(name)) for name in ("paper-auv", "remus100")}
finite = st.floats(-5.0, 5.0, allow_nan=False)
nu_vectors = arrays(np.float64, 6, elements=finite)


@pytest.mark.parametrize("name", sorted(VEHICLES))
def test_mass_matrix_symmetric_positive_definite(name):
    M = VEHICLES[name].M
    np.testing.assert_allclose(M, M.T, atol=0)
    assert np.linalg.eigvalsh(M).min() > 0


@given(r_g=arrays(np.float64, 3, elements=st.floats(-0.5, 0.5)), mass=st.floats(1.0, 500.0))
def test_rigid_body_mass_matrix_spd_for_any_cg(r_g, mass):
    # A solid body's inertia about its CG is positive definite; moving the origin keeps M_RB SPD.
    I_g = mass * np.array([0.1, 0.5, 0.5])
    M = rigid_body_mass_matrix(mass, r_g, I_g)
    np.testing.assert_allclose(M, M.T)
    assert np.linalg.eigvalsh(M).min() > 0
    # Kinetic energy of a pure translation is 1/2 m |v|^2 whatever r_g.
    v = np.array([1.0, -2.0, 0.5, 0, 0, 0])
    assert 0.5 * v @ M @ v == pytest.approx(0.5 * mass * 5.25)


@pytest.mark.parametrize("name", sorted(VEHICLES))
@given(nu=nu_vectors)
def test_coriolis_skew_symmetric(name, nu):
    model = VEHICLES[name]
    C = model.coriolis(nu)
    np.testing.assert_allclose(C, -C.T, atol=1e-12)
    assert abs(nu @ C @ nu) <= 1e-9 * (1 + np.abs(nu).max() ** 2) * np.abs(model.M).max()


@pytest.mark.parametrize("name", sorted(VEHICLES))
@given(nu=nu_vectors)
def test_compiled_forces_match_matrices(name, nu):
    model = VEHICLES[name]
    eta = np.array([1.0, 2.0, 3.0, 0.2, -0.3, 1.0])
    expected = (model.coriolis(nu) + model.damping(nu)) @ nu + model.restoring(eta) - model.hull_forces(nu)
    np.testing.assert_allclose(model.forces(eta, nu), expected, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("name", sorted(VEHICLES))
@given(nu=nu_vectors)
def test_damping_dissipative(name, nu):
    D = VEHICLES[name].damping(nu)
    power = nu @ D @ nu
    if np.abs(nu).max() > 1e-6:  # below that nu^T D nu underflows
        assert power > 0
    assert np.all(np.diag(D) > 0)


@given(eta=arrays(np.float64, 6, elements=finite), pitch=st.floats(-1.55, 1.55))
def test_J_times_inverse_is_identity(eta, pitch):
    eta = eta.copy()
    eta[4] = pitch  # away from the singularity at +-pi/2
    np.testing.assert_allclose(J(eta) @ J_inv(eta), np.eye(6), atol=1e-9)
    np.testing.assert_allclose(J_inv(eta) @ J(eta), np.eye(6), atol=1e-9)


def test_J_rotation_block_is_orthonormal_and_matches_eq_2_to_7():
    phi, theta, psi = 0.1, -0.4, 2.2
    Jm = J([0, 0, 0, phi, theta, psi])
    R = Jm[:3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(R) == pytest.approx(1.0)
    # eq. (2)-(4) for v = w = 0
    u = 1.7
    np.testing.assert_allclose(R @ [u, 0, 0], [u * np.cos(theta) * np.cos(psi), u * np.cos(theta) * np.sin(psi), -u * np.sin(theta)])
    # eq. (5)-(7)
    p, q, r = 0.3, -0.2, 0.5
    rates = Jm[3:, 3:] @ [p, q, r]
    np.testing.assert_allclose(rates, [
        p + q * np.sin(phi) * np.tan(theta) + r * np.cos(phi) * np.tan(theta),
        q * np.cos(phi) - r * np.sin(phi),
        q * np.sin(phi) / np.cos(theta) + r * np.cos(phi) / np.cos(theta),
    ])


@pytest.mark.parametrize("func", [J, J_inv])
def test_J_singular_at_pitch_90_degrees_is_a_clear_error(func):
    with pytest.raises(SingularityError, match="theta"):
        func([0, 0, 0, 0.0, np.pi / 2, 0.3])


@pytest.mark.parametrize("name", sorted(VEHICLES))
def test_restoring_is_gradient_of_potential(name):
    # g(eta) = J(eta)^T grad V(eta): checked by central differences of V.
    params = load_vehicle(name)
    params = dataclasses.replace(params, buoyancy=0.97 * params.weight, r_b=np.array([0.01, -0.02, -0.03]))
    model = VehicleModel(params)
    eta = np.array([1.0, 2.0, 3.0, 0.3, -0.5, 1.2])
    grad = np.empty(6)
    for i in range(6):
        h = np.zeros(6)
        h[i] = 1e-6
        grad[i] = (potential_energy(params, eta + h) - potential_energy(params, eta - h)) / 2e-6
    np.testing.assert_allclose(model.restoring(eta), J(eta).T @ grad, rtol=1e-6, atol=1e-6)


def test_remus100_mass_matrix_matches_published_values(remus):
    # NOTES.md, Fossen's Python Vehicle Simulator REMUS 100: 3 significant digits.
    M = remus.M
    published = [31.87, 60.47, 60.47, 0.158, 7.466, 7.454]
    for value, ref in zip(np.diag(M), published):
        assert value == pytest.approx(ref, rel=5e-4)
    assert remus.mass == pytest.approx(31.03, rel=5e-4)
    assert M[0, 4] == pytest.approx(0.6206, rel=5e-4)
    assert M[4, 0] == pytest.approx(0.6206, rel=5e-4)
    assert M[1, 3] == pytest.approx(-0.6206, rel=5e-4)
    assert M[3, 1] == pytest.approx(-0.6206, rel=5e-4)


def test_paper_auv_matches_paper_and_its_stated_origin(paper_auv):
    assert paper_auv.mass == 132.535
    np.testing.assert_array_equal(paper_auv.r_g, 0.0)  # paper section II: origin at the CG
    M_RB = paper_auv.M_RB
    np.testing.assert_allclose(M_RB[:3, :3], 132.535 * np.eye(3))
    np.testing.assert_array_equal(M_RB[:3, 3:], 0.0)
    # every number carries a unit and a source
    for entry in paper_auv.inputs.values():
        assert entry["unit"] and entry["source"]
