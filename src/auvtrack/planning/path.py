"""Piecewise quintic path p(Θ) in R³ (paper §III-B, eq. (12)–(14)).

The path of the 3D maneuver is a chain of quintic polynomials in the path
variable Θ, one per segment between way-points (eq. (12)–(14)).  Way-point k
sits at Θ = k.  Unlike the paper, which writes every polynomial in the global
variable Θ, each segment i is stored in its *local* variable σ = Θ − Θ_i,

    p(Θ) = Σ_j c[i, j] σ^j,   Θ_i ≤ Θ ≤ Θ_{i+1},

so that the conditioning of the coefficients does not grow with the mission
length (the numerical problem of the paper's Remark 1).
"""

from __future__ import annotations

from math import factorial
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from auvtrack.errors import PlanningError

__all__ = ["QuinticPath", "PathSamples", "power_basis_row", "DEGREE", "N_COEFFS"]

DEGREE = 5
"""Degree of every path polynomial."""

N_COEFFS = DEGREE + 1
"""Number of coefficients per polynomial and coordinate."""

# _DERIVATIVE_FACTORS[d, j] = j! / (j - d)! for j >= d, else 0: the d-th
# derivative of σ^j is _DERIVATIVE_FACTORS[d, j] · σ^(j - d).
_DERIVATIVE_FACTORS = np.array(
    [[factorial(j) / factorial(j - d) if j >= d else 0.0 for j in range(N_COEFFS)] for d in range(N_COEFFS)]
)
_DERIVATIVE_FACTORS.setflags(write=False)


def power_basis_row(sigma: float, derivative: int = 0) -> NDArray[np.float64]:
    """Row vector of the ``derivative``-th derivative of the basis 1, σ, …, σ⁵.

    These are the rows p, v, a, r, s of the paper's eq. (15)–(19) (with the
    misprint of eq. (16) fixed), written in ascending powers of the local
    variable σ instead of descending powers of Θ.

    Parameters
    ----------
    sigma : float
        Local path variable σ = Θ − Θ_i (dimensionless).
    derivative : int
        0 (p, eq. 15), 1 (v, eq. 16), 2 (a, eq. 17), 3 (r, eq. 18),
        4 (s, eq. 19) or 5.

    Returns
    -------
    ndarray, shape (6,)
        ``row`` with ``row @ c`` = d^k/dσ^k Σ_j c_j σ^j at ``sigma``.
    """
    powers = np.zeros(N_COEFFS)
    k = np.arange(N_COEFFS - derivative)
    powers[derivative:] = float(sigma) ** k
    return _DERIVATIVE_FACTORS[derivative] * powers


class PathSamples(NamedTuple):
    """Samples of a :class:`QuinticPath` (see :meth:`QuinticPath.sample`)."""

    theta: NDArray[np.float64]
    """Path variable Θ at the samples, shape (n,)."""
    position: NDArray[np.float64]
    """p(Θ) [m], shape (n, 3)."""
    first: NDArray[np.float64]
    """p'(Θ) = dp/dΘ [m], shape (n, 3)."""
    second: NDArray[np.float64]
    """p''(Θ) = d²p/dΘ² [m], shape (n, 3)."""


class QuinticPath:
    """Piecewise quintic path p(Θ) ∈ R³, eq. (12)–(14), in local coordinates.

    Parameters
    ----------
    breaks : array_like, shape (n_seg + 1,)
        Segment boundaries in Θ, strictly increasing.  Way-point k sits at
        Θ = k; a late-way-point replan (see
        :class:`~auvtrack.planning.online.OnlinePlanner`) adds one break at a
        non-integer Θ.
    coeffs : array_like, shape (n_seg, 6, 3)
        Local power-basis coefficients: on segment i,
        p(Θ) = Σ_j coeffs[i, j] σ^j with σ = Θ − ``breaks[i]``; coeffs[i, j] in m.
    waypoints : array_like, shape (n, 3)
        The way-points [m] the path interpolates, way-point k at
        ``waypoint_theta[k]``.
    waypoint_theta : array_like, shape (n,), optional
        Θ of each way-point; default Θ = k.

    Attributes
    ----------
    breaks, coeffs, waypoints, waypoint_theta : ndarray
        Read-only copies of the arguments.

    Raises
    ------
    PlanningError
        On wrong shapes, non-finite values, breaks that do not increase, or
        way-points outside [theta_start, theta_end].

    Notes
    -----
    Derivatives are taken with respect to Θ.  At an inner break Θ_i the
    segment starting there is used (right-hand value); at ``theta_end`` the
    last segment.  The path of the planner is C² everywhere and C⁴ inside
    each planning window.
    """

    def __init__(
        self,
        breaks: ArrayLike,
        coeffs: ArrayLike,
        waypoints: ArrayLike,
        waypoint_theta: ArrayLike | None = None,
    ) -> None:
        b = np.array(breaks, dtype=float)
        c = np.array(coeffs, dtype=float)
        w = np.array(waypoints, dtype=float)
        if c.ndim != 3 or c.shape[1:] != (N_COEFFS, 3) or c.shape[0] < 1:
            raise PlanningError(f"coeffs must have shape (n_seg >= 1, 6, 3), got {c.shape}", field="coeffs")
        if b.shape != (c.shape[0] + 1,):
            raise PlanningError(f"breaks must have shape ({c.shape[0] + 1},) for {c.shape[0]} segments, got {b.shape}", field="breaks")
        if w.ndim != 2 or w.shape[1] != 3:
            raise PlanningError(f"waypoints must have shape (n, 3), got {w.shape}", field="waypoints")
        t = np.arange(w.shape[0], dtype=float) if waypoint_theta is None else np.array(waypoint_theta, dtype=float)
        if t.shape != (w.shape[0],):
            raise PlanningError(f"waypoint_theta must have shape ({w.shape[0]},), got {t.shape}", field="waypoint_theta")
        for name, arr in (("breaks", b), ("coeffs", c), ("waypoints", w), ("waypoint_theta", t)):
            if not np.all(np.isfinite(arr)):
                raise PlanningError(f"{name} must be finite", field=name)
        bad = np.flatnonzero(np.diff(b) <= 0.0)
        if bad.size:
            i = int(bad[0])
            raise PlanningError(f"breaks must increase strictly: breaks[{i}] = {float(b[i])!r} >= breaks[{i + 1}] = {float(b[i + 1])!r}", field="breaks")
        if t.size and (t.min() < b[0] or t.max() > b[-1]):
            raise PlanningError(f"waypoint_theta must lie in [{float(b[0])!r}, {float(b[-1])!r}]", field="waypoint_theta")
        for arr in (b, c, w, t):
            arr.setflags(write=False)
        self.breaks = b
        self.coeffs = c
        self.waypoints = w
        self.waypoint_theta = t

    @property
    def theta_start(self) -> float:
        """Θ at the start of the path (0 for planner paths)."""
        return float(self.breaks[0])

    @property
    def theta_end(self) -> float:
        """Θ at the end of the path (n − 1 for n planner way-points)."""
        return float(self.breaks[-1])

    @property
    def n_segments(self) -> int:
        """Number of polynomial segments."""
        return int(self.coeffs.shape[0])

    def __repr__(self) -> str:
        return (
            f"QuinticPath(n_segments={self.n_segments}, n_waypoints={self.waypoints.shape[0]}, "
            f"theta=[{self.theta_start:g}, {self.theta_end:g}])"
        )

    def segment_index(self, theta: ArrayLike) -> NDArray[np.intp]:
        """Index of the segment that :meth:`evaluate` uses at each Θ.

        Parameters
        ----------
        theta : float or array_like
            Path variable, within [theta_start, theta_end].

        Returns
        -------
        ndarray of int, shape of ``theta``

        Raises
        ------
        PlanningError
            If a Θ is outside [theta_start, theta_end] or not finite.
        """
        t = self._checked_theta(theta)
        return self._index(t)

    def evaluate(self, theta: ArrayLike, derivative: int = 0) -> NDArray[np.float64]:
        """p(Θ) or its ``derivative``-th derivative with respect to Θ.

        Parameters
        ----------
        theta : float or array_like
            Path variable, within [theta_start, theta_end].
        derivative : {0, 1, 2, 3, 4, 5}
            Order of the derivative d^k p / dΘ^k.

        Returns
        -------
        ndarray, shape (3,) for scalar ``theta``, else theta.shape + (3,)
            Position [m] or derivative [m per unit Θ^k].

        Raises
        ------
        PlanningError
            If a Θ is outside [theta_start, theta_end] or not finite, or
            ``derivative`` is not in 0 … 5.
        """
        if derivative not in range(N_COEFFS):
            raise PlanningError(f"derivative must be an integer in 0..5, got {derivative!r}", field="derivative")
        t = self._checked_theta(theta)
        flat = t.ravel()
        idx = self._index(flat)
        sigma = (flat - self.breaks[idx])[:, None]
        factors = _DERIVATIVE_FACTORS[derivative]
        # Horner's rule on the derivative polynomial, highest power first.
        out = self.coeffs[idx, DEGREE] * factors[DEGREE]
        for j in range(DEGREE - 1, derivative - 1, -1):
            out = out * sigma + self.coeffs[idx, j] * factors[j]
        return out.reshape(t.shape + (3,))

    def tangent_direction(self, theta: ArrayLike, rtol: float = 1e-9) -> NDArray[np.float64]:
        """Unit direction of travel at Θ, also at rest points.

        Parameters
        ----------
        theta : float or array_like
            Path variable, within [theta_start, theta_end].
        rtol : float
            A derivative p^(d)(Θ) counts as vanishing when its norm is at most
            ``rtol`` times the largest norm of p', …, p^(5) at that Θ.

        Returns
        -------
        ndarray, shape (3,) for scalar ``theta``, else theta.shape + (3,)
            p'(Θ)/|p'(Θ)| where p'(Θ) ≠ 0.  Where p'(Θ) = 0 (a rest point,
            e.g. the start and the end of a mission) the limit of that
            direction, given by the first non-vanishing derivative p^(d):
            +p^(d)/|p^(d)| approaching from larger Θ, and at ``theta_end``
            (approached from smaller Θ) (−1)^(d−1) p^(d)/|p^(d)|.  This is the
            direction the headings ψ_f (§VI) and eq. (24)–(25) need at the
            start of the 3D path.

        Raises
        ------
        PlanningError
            If a Θ is out of range, or all derivatives vanish there (a
            constant segment).
        """
        t = self._checked_theta(theta)
        derivs = np.stack([self.evaluate(t, d) for d in range(1, N_COEFFS)])  # (5, ..., 3)
        norms = np.linalg.norm(derivs, axis=-1)
        nonzero = norms > rtol * norms.max(axis=0)
        if not np.all(np.any(nonzero, axis=0)):
            raise PlanningError("the path is constant at some requested Θ: no direction of travel", field="theta")
        first = np.argmax(nonzero, axis=0)  # index of the first non-vanishing derivative, order first + 1
        vec = np.take_along_axis(derivs, first[None, ..., None], axis=0)[0]
        nrm = np.take_along_axis(norms, first[None, ...], axis=0)[0]
        sign = np.where((t == self.theta_end) & (first % 2 == 1), -1.0, 1.0)
        return vec * (sign / nrm)[..., None]

    def sample(self, samples_per_segment: int = 20) -> PathSamples:
        """Sample the path uniformly in Θ on every segment.

        Parameters
        ----------
        samples_per_segment : int
            Samples per segment (>= 1), starting at each break; the last
            sample is ``theta_end``.  Every break, hence every way-point, is
            a sample.

        Returns
        -------
        PathSamples
            Θ (n_segments · samples_per_segment + 1 values) with p, p' and
            p'' there.

        Raises
        ------
        PlanningError
            If ``samples_per_segment`` is not an integer >= 1.
        """
        if isinstance(samples_per_segment, bool) or not isinstance(samples_per_segment, (int, np.integer)):
            raise PlanningError(f"samples_per_segment must be an integer >= 1, got {samples_per_segment!r}", field="samples_per_segment")
        if samples_per_segment < 1:
            raise PlanningError(f"samples_per_segment must be an integer >= 1, got {samples_per_segment!r}", field="samples_per_segment")
        n = int(samples_per_segment)
        starts = self.breaks[:-1, None]
        lengths = np.diff(self.breaks)[:, None]
        theta = np.append((starts + lengths * (np.arange(n) / n)).ravel(), self.breaks[-1])
        return PathSamples(theta, self.evaluate(theta, 0), self.evaluate(theta, 1), self.evaluate(theta, 2))

    # -- internals -------------------------------------------------------------------------

    def _checked_theta(self, theta: ArrayLike) -> NDArray[np.float64]:
        t = np.asarray(theta, dtype=float)
        inside = (t >= self.breaks[0]) & (t <= self.breaks[-1])  # False for NaN
        if not np.all(inside):
            bad = t[~inside] if t.ndim else t
            raise PlanningError(
                f"theta must lie in [{self.theta_start!r}, {self.theta_end!r}], got {float(np.ravel(bad)[0])!r}",
                field="theta"
            )
        return t

    def _index(self, t: NDArray[np.float64]) -> NDArray[np.intp]:
        idx = np.searchsorted(self.breaks, t, side="right") - 1
        return np.clip(idx, 0, self.n_segments - 1)
