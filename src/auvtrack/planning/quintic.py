"""Rest-to-rest quintic of the vertical maneuver (paper §III-A, eq. (8)–(11)).

A rest-to-rest transition from ``start`` at time ``t0`` to ``end`` at time
``t0 + T`` with zero velocity and acceleration at both ends is the quintic

    q(t) = q0 + h·(10 s³ − 15 s⁴ + 6 s⁵),   s = (t − t0)/T,   h = q_f − q0,

i.e. eq. (8) with the coefficients of eq. (9) (and eq. (10)–(11) for the
angles): α5 = 6h/T⁵, α4 = −15h/T⁴, α3 = 10h/T³, α2 = α1 = 0, α0 = q0.  (The
paper prints them unsimplified as 12h/(2T⁵), −30h/(2T⁴), 20h/(2T³).)  Its
peak rate, reached at the midpoint s = 1/2, is 15h/(8T); prescribing the
peak heave speed w_max therefore fixes the duration T = 15|h|/(8 w_max)
(§III-A, 93.75 s for z 0 → 20 m at w_max = 0.4 m/s).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvtrack.errors import PlanningError
from auvtrack.planning._checks import finite_array as _finite_array
from auvtrack.planning._checks import finite_float as _finite_float

__all__ = ["RestToRestQuintic", "vertical_duration"]


def vertical_duration(h: float, w_max: float) -> float:
    """Duration of a rest-to-rest quintic whose peak rate is ``w_max``.

    Parameters
    ----------
    h : float
        Change of the planned quantity, e.g. the depth change z_f − z_0 [m].
        Its sign does not matter.
    w_max : float
        Peak rate allowed, e.g. the maximum heave speed [m/s]; > 0.

    Returns
    -------
    float
        T = 15|h| / (8 w_max) [s] (§III-A; the paper writes it as t_f with
        t_0 = 0).

    Raises
    ------
    PlanningError
        If ``w_max`` is not a finite positive number, or ``h`` is not finite.

    Examples
    --------
    >>> vertical_duration(20.0, 0.4)
    93.75
    """
    w = _finite_float(w_max, "w_max")
    if w <= 0.0:
        raise PlanningError(f"w_max must be > 0 m/s, got {w_max!r}", field="w_max")
    return 15.0 * abs(_finite_float(h, "h")) / (8.0 * w)


class RestToRestQuintic:
    """Rest-to-rest quintic transition, eq. (8)–(11).

    Parameters
    ----------
    t0 : float
        Start time of the transition [s].
    duration : float
        Duration T = t_f − t0 [s]; > 0 (see :func:`vertical_duration`).
    start, end : float or array_like
        Values at ``t0`` and ``t0 + duration``, a scalar or an array of any
        shape (both the same shape), so that several quantities (z [m],
        θ [rad], ψ [rad]) can share one transition time.

    Attributes
    ----------
    t0, duration : float
        As given [s].
    start, end : ndarray
        As given, as float arrays (0-d for scalars).
    h : ndarray
        ``end − start``.

    Raises
    ------
    PlanningError
        If a value is not finite, ``duration <= 0`` or the shapes differ.

    Notes
    -----
    Before ``t0`` the value is held at ``start``, after ``t0 + duration`` at
    ``end``; all derivatives are zero there.  At the two ends velocity and
    acceleration are zero and the jerk jumps from 0 to ±60h/T³; on the closed
    interval [t0, t0 + T] the polynomial's own jerk is returned.

    Examples
    --------
    >>> q = RestToRestQuintic(0.0, vertical_duration(20.0, 0.4), 0.0, 20.0)
    >>> float(q.evaluate(93.75 / 2, derivative=1))
    0.4
    """

    def __init__(self, t0: float, duration: float, start: ArrayLike, end: ArrayLike) -> None:
        self.t0 = _finite_float(t0, "t0")
        self.duration = _finite_float(duration, "duration")
        if self.duration <= 0.0:
            raise PlanningError(f"duration must be > 0 s, got {duration!r}", field="duration")
        self.start = _finite_array(start, "start")
        self.end = _finite_array(end, "end")
        if self.start.shape != self.end.shape:
            raise PlanningError(
                f"start and end must have the same shape, got {self.start.shape} and {self.end.shape}", field="end"
            )
        self.h = self.end - self.start

    @property
    def t_end(self) -> float:
        """End time t0 + T of the transition [s]."""
        return self.t0 + self.duration

    @property
    def peak_rate(self) -> NDArray[np.float64]:
        """Rate at the midpoint, 15h/(8T) (units of ``start`` per second)."""
        return 15.0 * self.h / (8.0 * self.duration)

    def coefficients(self) -> NDArray[np.float64]:
        """Coefficients α0 … α5 of eq. (8)–(9) in powers of (t − t0).

        Returns
        -------
        ndarray, shape (6,) + start.shape
            ``[α0, α1, α2, α3, α4, α5]`` (ascending powers).
        """
        T = self.duration
        zero = np.zeros_like(self.h)
        return np.stack(
            [self.start, zero, zero, 10.0 * self.h / T**3, -15.0 * self.h / T**4, 6.0 * self.h / T**5]
        )

    def evaluate(self, t: ArrayLike, derivative: int = 0) -> NDArray[np.float64]:
        """Value or time derivative of the transition at time(s) ``t``.

        Parameters
        ----------
        t : float or array_like
            Time(s) [s], any shape; values outside [t0, t0 + T] are allowed.
        derivative : {0, 1, 2, 3}
            0 value, 1 rate, 2 second and 3 third time derivative.

        Returns
        -------
        ndarray, shape t.shape + start.shape
            The requested quantity (0-d result for scalar ``t`` and scalar
            ``start``).

        Raises
        ------
        PlanningError
            If ``derivative`` is not 0, 1, 2 or 3.
        """
        if derivative not in (0, 1, 2, 3):
            raise PlanningError(f"derivative must be 0, 1, 2 or 3, got {derivative!r}", field="derivative")
        t_arr = np.asarray(t, dtype=float)
        s_raw = (t_arr - self.t0) / self.duration
        s = np.clip(s_raw, 0.0, 1.0)
        if derivative == 0:
            g = s**3 * (10.0 + s * (-15.0 + 6.0 * s))
        elif derivative == 1:
            g = 30.0 * s**2 * (1.0 - s) ** 2
        elif derivative == 2:
            g = 60.0 * s * (1.0 - s) * (1.0 - 2.0 * s)
        else:
            inside = (s_raw >= 0.0) & (s_raw <= 1.0)
            g = np.where(inside, 60.0 * (1.0 + s * (-6.0 + 6.0 * s)), 0.0)
        scale = self.h / self.duration**derivative
        out = np.multiply.outer(g, scale)
        if derivative == 0:
            out = out + self.start
        return out


