"""Linearized closed loop per channel, confirmed by nonlinear runs."""

import numpy as np
import pytest
from conftest import smooth_reference

from auvtrack.sim.disturbances import Sinusoid
from auvtrack.sim.engine import ObserverSettings, simulate
from auvtrack.studies.stability import channel_plants, closed_loop_matrix, spectral_radius

# the paper's disturbance, acting from t = 20 s so that the short runs below feel it
EARLY_DISTURBANCE = Sinusoid([10.0, 0, 0, 0, 0, 10.0], frequency=0.01, start=20.0)

T = 0.1
OBS = [0.04, 0.05, 0.06, 0.07, 0.08, 0.09]


def test_euler_plant_separates_controller_and_observer():
    # On the paper's own model the loop is exact: eigenvalues = PD pair + observer eigenvalues.
    A = closed_loop_matrix(T, (0.9, 0.8), 4, OBS, plant="euler", law="paper")
    # compared through the characteristic polynomial: clustered eigenvalues are ill-conditioned
    np.testing.assert_allclose(np.poly(A), np.poly([0.8, 0.9] + OBS), atol=1e-9)


def test_zoh_double_integrator_pd_only_matches_analysis():
    # PD (31) on the ZOH double integrator: state feedback gamma = -K_P x - K_D v with
    # Phi - Gamma K = [[1 - T^2 K_P/2, T - T^2 K_D/2], [-T K_P, 1 - T K_D]].
    K_P, K_D = 0.25, 1.0
    expected = np.array([[1 - T**2 * K_P / 2, T - T**2 * K_D / 2], [-T * K_P, 1 - T * K_D]])
    np.testing.assert_allclose(closed_loop_matrix(T, 0.95, None, None, plant="zoh"), expected, atol=1e-12)


def test_paper_observer_is_unstable_on_a_continuous_plant():
    # NOTES.md: spectral radius about 3.1 at observer eigenvalues 0.1, still > 1 at 0.5,
    # below 1 from about 0.55-0.6 (double integrator, PD 0.95, T = 0.1 s, m = 4).
    rho = {lam: spectral_radius(closed_loop_matrix(T, 0.95, 4, lam, plant="zoh")) for lam in (0.1, 0.5, 0.7)}
    assert 2.8 < rho[0.1] < 3.4
    assert rho[0.5] > 1.0
    assert rho[0.7] < 1.0


def test_sampled_law_with_prediction_separates_on_any_damped_channel(paper_auv):
    for channel in channel_plants(paper_auv):
        A = closed_loop_matrix(T, 0.95, 4, 0.05, plant="zoh", law="sampled", channel=channel, prediction=True)
        eig = np.linalg.eigvals(A)
        # PD pair of the ZOH double integrator at 0.95 and the 5 observer states at 0.05
        assert np.sort(np.abs(eig))[-2:] == pytest.approx([0.95, 0.95], abs=2e-3)
        assert np.sum(np.abs(eig) < 0.1) == 5


def test_fast_roll_channel_breaks_the_sampled_law_without_prediction(paper_auv):
    roll = channel_plants(paper_auv)[3]
    assert roll.a > 2.0  # roll damping time constant below 0.5 s: fast next to T
    without = spectral_radius(closed_loop_matrix(T, 0.95, 4, 0.05, plant="zoh", law="sampled", channel=roll))
    with_pred = spectral_radius(closed_loop_matrix(T, 0.95, 4, 0.05, plant="zoh", law="sampled", channel=roll,
                                                   prediction=True))
    assert without > 1.0 > with_pred


@pytest.mark.parametrize("law, eig, prediction, unstable", [
    ("paper", 0.05, 0, True),
    ("paper", 0.3, 0, True),
    ("paper", 0.75, 0, False),
    ("sampled", 0.05, 0, True),
    ("sampled", 0.05, 3, False),
])
def test_nonlinear_runs_confirm_the_linear_analysis(paper_auv, law, eig, prediction, unstable):
    rho = max(spectral_radius(closed_loop_matrix(T, 0.95, 4, eig, plant="zoh", law=law, channel=c,
                                                 prediction=bool(prediction)))
              for c in channel_plants(paper_auv))
    assert (rho > 1.0) == unstable
    if not unstable:
        assert rho < 0.99  # stable with margin
    res = simulate(smooth_reference(duration=200.0), paper_auv, plant="rk4", law=law,
                   prediction_iterations=prediction, observer=ObserverSettings(eigenvalues=eig),
                   disturbance=EARLY_DISTURBANCE, tail=0.0)
    assert res.diverged == unstable, res.message
    if not unstable:
        assert np.abs(res.d).max() > 5.0  # stable under the disturbance, not only without it


@pytest.mark.parametrize("eig, unstable", [(0.3, True), (0.6, False)])
def test_mass_mismatch_analysis_confirmed_by_nonlinear_runs(paper_auv, eig, unstable):
    # the controller believes the vehicle 10 % heavier: the paper's observer needs slow eigenvalues
    from auvtrack.sim.realism import ModelUncertainty, Realism

    rho = spectral_radius(closed_loop_matrix(T, 0.95, 4, eig, plant="euler", mass_factor=1.1))
    assert (rho > 1.0) == unstable
    res = simulate(smooth_reference(duration=300.0), paper_auv, observer=ObserverSettings(eigenvalues=eig),
                   disturbance=EARLY_DISTURBANCE, realism=Realism(uncertainty=ModelUncertainty(1.1)), tail=0.0)
    assert res.diverged == unstable, res.message
    if not unstable:
        assert np.abs(res.d).max() > 5.0
