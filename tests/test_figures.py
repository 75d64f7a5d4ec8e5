"""Figures: properties of the matplotlib Figure objects (axis scales, limits, legends), not pixels.

The runs here are built from arrays whose tracking error is known in closed form, so that what
an error panel draws can be checked against the error itself.  Their sizes are the README's table
of the paper's study (nominal start-up transient 1.8e-6 m, PD alone 0.29 m, PD + GESO 4.4e-5 m)
and round-off of 1e-18 m, the size the nominal x error has on the paper's plant.
"""

import numpy as np
import pytest

from auvtrack.plots.figures import ERROR_FLOOR, plot_control_input, plot_path, plot_quantity, save
from auvtrack.sim.engine import SimulationResult

T = 0.1
t = np.arange(0.0, 600.0 + T / 2, T)


def _result(position_error: np.ndarray, *, roll: float = 0.0, disturbed: bool = False,
            observer: bool = False) -> SimulationResult:
    """A run along a straight dive at 1 m/s north with the given eta - eta_d in x, y, z.

    The reference has zero roll, pitch and yaw, so J(eta_d) = I and nu_d = eta_d_dot exactly.
    """
    n = len(t)
    eta_d = np.zeros((n, 6))
    eta_d[:, 0] = t
    eta_d[:, 2] = 20.0
    eta_d_dot = np.zeros((n, 6))
    eta_d_dot[:, 0] = 1.0
    eta = eta_d.copy()
    eta[:, :3] += position_error
    eta[:, 3] = roll
    tau = np.zeros((n - 1, 6))
    tau[:, 0] = 22.0 + np.sin(t[:-1] / 50)
    tau[:, 1:] = 1e-3 * np.cos(t[:-1, None] / 40)
    d = np.zeros((n - 1, 6))
    if disturbed:
        d[:, 0] = d[:, 5] = 10 * np.sin(2 * np.pi * 0.01 * t[:-1]) * (t[:-1] >= 300)
    return SimulationResult(t=t, eta=eta, nu=eta_d_dot.copy(), eta_d=eta_d, eta_d_dot=eta_d_dot,
                            eta_d_ddot=np.zeros((n, 6)), tau=tau, d=d, d_hat=0.999 * d, T=T, plant="euler",
                            K_P=np.full(6, 0.25), K_D=np.ones(6), observer=object() if observer else None,
                            steps=n - 1, diverged=False, message="completed", wall_seconds=0.0)


def _nominal() -> SimulationResult:
    e = np.zeros((len(t), 3))
    e[:, 0] = 1e-18 * np.sin(t)                    # round-off only
    e[:, 2] = -1.8e-6 * (t / 2.0) * np.exp(1 - t / 2.0)  # start-up transient, peak 1.8e-6 m at t = 2 s
    return _result(e, roll=1e-18 * np.cos(t))


def _disturbed(amplitude: float, observer: bool) -> SimulationResult:
    e = np.zeros((len(t), 3))
    e[:, 0] = amplitude * np.sin(2 * np.pi * 0.01 * t) * (t >= 300)
    return _result(e, disturbed=True, observer=observer)


def _error_axes(fig):
    return [ax for i, ax in enumerate(fig.axes) if i % 2 == 1]


def _value_axes(fig):
    return [ax for i, ax in enumerate(fig.axes) if i % 2 == 0]


def _assert_legends_only_on_several_lines(fig):
    for ax in fig.axes:
        if ax.get_legend() is not None:
            assert len(ax.get_lines()) > 1, ax.get_ylabel()


def test_nominal_error_panels_floor_round_off():
    fig = plot_quantity("position", [("vehicle", _nominal())], "nominal")
    exact = _nominal().eta[:, :3] - _nominal().eta_d[:, :3]
    for i, ax in enumerate(_error_axes(fig)):
        assert ax.get_yscale() == "log"
        bottom, top = ax.get_ylim()
        assert bottom >= ERROR_FLOOR                     # round-off is not magnified
        assert f"{ERROR_FLOOR:g}" in ax.get_ylabel()      # the label states the floor
        assert ax.get_legend() is None                    # one run: one line, no legend
        (line,) = ax.get_lines()
        np.testing.assert_array_equal(line.get_ydata(), np.maximum(np.abs(exact[:, i]), ERROR_FLOOR))
    # x: round-off only, drawn at the floor; z: the transient's peak is inside the axis
    assert np.all(_error_axes(fig)[0].get_lines()[0].get_ydata() == ERROR_FLOOR)
    z_ax = _error_axes(fig)[2]
    assert z_ax.get_ylim()[0] < 1.8e-6 < z_ax.get_ylim()[1]
    _assert_legends_only_on_several_lines(fig)


def test_value_panel_constant_up_to_round_off_is_not_magnified():
    fig = plot_quantity("orientation", [("vehicle", _nominal())], "nominal")
    roll_ax = _value_axes(fig)[0]
    lo, hi = roll_ax.get_ylim()
    assert hi - lo >= 0.1 and lo < 0.0 < hi         # 1e-18 rad of roll is drawn as the zero it is
    assert roll_ax.get_legend() is not None          # reference and vehicle: two lines


def test_disturbed_error_panels_are_log_and_show_both_runs():
    runs = [("PD only", _disturbed(0.29, False)), ("PD + GESO", _disturbed(4.4e-5, True))]
    fig = plot_quantity("position", runs, "disturbed")
    for ax in _error_axes(fig):
        assert ax.get_yscale() == "log"
        assert ax.get_ylim()[0] >= ERROR_FLOOR
    x_ax = _error_axes(fig)[0]
    bottom, top = x_ax.get_ylim()
    pd_line, geso_line = x_ax.get_lines()
    # both maxima inside the axis and at least two decades apart on it
    assert bottom < geso_line.get_ydata().max() < 1e-2 * pd_line.get_ydata().max() <= top
    assert geso_line.get_ydata().max() == pytest.approx(4.4e-5, rel=1e-3)
    legend = fig.axes[1].get_legend()
    assert [text.get_text() for text in legend.get_texts()] == ["PD only", "PD + GESO"]
    _assert_legends_only_on_several_lines(fig)


def test_control_input_legends_only_where_tau_has_company():
    fig = plot_control_input(_disturbed(4.4e-5, True), "GESO")
    # panels in column order X, Y, Z | K, M, N; the disturbance acts in X and N
    by_label = {ax.get_ylabel(): ax for ax in fig.axes}
    for label in ("Y [N]", "Z [N]", "K [N m]", "M [N m]"):
        assert len(by_label[label].get_lines()) == 1 and by_label[label].get_legend() is None
    for label in ("X [N]", "N [N m]"):
        texts = [x.get_text() for x in by_label[label].get_legend().get_texts()]
        assert texts == ["τ", "d", "d estimate (GESO)"]
    nominal = plot_control_input(_nominal(), "nominal")
    assert all(ax.get_legend() is None for ax in nominal.axes)


def test_velocity_figures_and_saving(tmp_path):
    fig = plot_quantity("angular_velocity", [("vehicle", _nominal())], "nominal")
    assert all(ax.get_yscale() == "log" and ax.get_ylim()[0] >= ERROR_FLOOR for ax in _error_axes(fig))
    path = save(fig, tmp_path / "w.png")
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    res = _nominal()
    path_fig = plot_path(res, res.eta_d[::1000, :3], "path")
    _assert_legends_only_on_several_lines(path_fig)
    save(path_fig, tmp_path / "p.png")


def test_errors_that_stay_large_do_not_stretch_the_axis_to_the_floor():
    # a start at rest (error exactly 0 at t = 0), then 1 mm of error with unit-amplitude wiggle:
    # the axis reaches the decade below the 1st percentile, not the floor's twelve decades below
    e = np.zeros((len(t), 3))
    e[1:, 1] = 1e-3 * (1.5 + np.sin(t[1:] / 7))
    fig = plot_quantity("position", [("vehicle", _result(e))], "noisy")
    y_ax = _error_axes(fig)[1]
    bottom, top = y_ax.get_ylim()
    assert bottom == pytest.approx(1e-4) and top >= 2.5e-3
    assert f"{ERROR_FLOOR:g}" not in y_ax.get_ylabel()   # the floor is not on this axis
    x_ax = _error_axes(fig)[0]                            # zero error: at the floor, and says so
    assert x_ax.get_ylim()[0] == ERROR_FLOOR and f"{ERROR_FLOOR:g}" in x_ax.get_ylabel()
