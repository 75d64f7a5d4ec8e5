"""Input disturbances d(t) (body frame, N and N m), pluggable.

A disturbance is any callable ``d(t) -> (n, 6)`` on an array of times; the
simulation samples it once on its time grid (zero-order hold over each sampling
interval, like tau) before the compiled loop runs.  Disturbances add up with ``+``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from auvtrack.errors import ConfigurationError

__all__ = ["Disturbance", "Sinusoid", "Step", "FromFunction", "Sum", "NoDisturbance", "paper_disturbance", "sample"]


class Disturbance:
    """Base class: ``__call__(t)`` returns shape (len(t), 6)."""

    def __call__(self, t: np.ndarray) -> np.ndarray:  # pragma: no cover - interface
        raise NotImplementedError

    def cache_key(self):
        """A hashable description of this disturbance if it is a pure function of its parameters, else None.

        Studies that run the same disturbance many times sample it once (:func:`sample`).
        """
        return None

    def __add__(self, other: Disturbance) -> Disturbance:
        return Sum([self, other])

    def __radd__(self, other) -> Disturbance:
        return Sum([other, self])                   # a plain function of time + a disturbance


def _dof_vector(values, name: str) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (6,) or not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} must be 6 finite numbers (one per DOF: X, Y, Z [N], K, M, N [N m]), got {values!r}",
                                 field=name)
    return arr


class Sinusoid(Disturbance):
    """d_i(t) = amplitude_i sin(2 pi f t + phase) for t >= start, else 0.

    Parameters
    ----------
    amplitude : sequence of 6
        Per DOF [N, N m].
    frequency : float
        [Hz], >= 0.
    start : float
        Onset time [s].
    phase : float
        [rad].
    """

    def __init__(self, amplitude: Sequence[float], frequency: float, start: float = 0.0, phase: float = 0.0):
        self.amplitude = _dof_vector(amplitude, "amplitude")
        if not (np.isfinite(frequency) and frequency >= 0):
            raise ConfigurationError(f"frequency = {frequency!r} Hz; allowed: a finite number >= 0", field="frequency")
        if not np.isfinite(start):
            raise ConfigurationError(f"start = {start!r} s; allowed: a finite number", field="start")
        self.frequency, self.start, self.phase = float(frequency), float(start), float(phase)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        on = (t >= self.start)[:, None]
        return np.where(on, self.amplitude * np.sin(2 * np.pi * self.frequency * t + self.phase)[:, None], 0.0)

    def __repr__(self):
        return f"Sinusoid(amplitude={self.amplitude.tolist()}, frequency={self.frequency}, start={self.start})"

    def cache_key(self):
        return ("sinusoid", tuple(self.amplitude.tolist()), self.frequency, self.start, self.phase)


class Step(Disturbance):
    """d(t) = value for t >= start, else 0 (a constant for start = -inf)."""

    def __init__(self, value: Sequence[float], start: float = 0.0):
        self.value = _dof_vector(value, "value")
        self.start = float(start)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        return np.where((t >= self.start)[:, None], self.value, 0.0)

    def __repr__(self):
        return f"Step(value={self.value.tolist()}, start={self.start})"

    def cache_key(self):
        return ("step", tuple(self.value.tolist()), self.start)


class FromFunction(Disturbance):
    """A user function of time: ``func(t)`` with t an array -> (len(t), 6)."""

    def __init__(self, func: Callable[[np.ndarray], np.ndarray], description: str = "user function"):
        self.func, self.description = func, description

    def __call__(self, t):
        return np.asarray(self.func(np.asarray(t, dtype=float)), dtype=float)

    def __repr__(self):
        return self.description


class Sum(Disturbance):
    """d(t) = the sum of the terms' d(t), kept as one flat list: a sum of 10,000 terms is evaluated in a loop
    (not a chain of 10,000 nested calls, which overflowed Python's stack at 500) and described in linear size."""

    def __init__(self, terms: Sequence[Disturbance]):
        flat: list[Disturbance] = []
        for term in terms:
            if not isinstance(term, Disturbance):
                if not callable(term):
                    raise ConfigurationError(f"a disturbance term {term!r}; allowed: a Disturbance or a function of "
                                             "time d(t) -> (len(t), 6)", field="disturbance")
                term = FromFunction(term)           # a plain function of time, as d + f always took
            flat += term.terms if isinstance(term, Sum) else [term]
        self.terms = flat

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        total = np.zeros((t.size, 6))
        for term in self.terms:
            total += np.asarray(term(t), dtype=float)
        return total

    def __repr__(self):
        return " + ".join(map(repr, self.terms))

    def cache_key(self):
        keys = tuple(term.cache_key() for term in self.terms)
        return None if any(k is None for k in keys) else ("sum", keys)


class NoDisturbance(Disturbance):
    """d(t) = 0."""

    def __call__(self, t):
        return np.zeros((np.size(t), 6))

    def __repr__(self):
        return "none"


def paper_disturbance() -> Sinusoid:
    """Section VI b): d1 = 10 sin(2 pi 0.01 t) N and d6 = 10 sin(2 pi 0.01 t) N m from t = 300 s."""
    return Sinusoid([10.0, 0, 0, 0, 0, 10.0], frequency=0.01, start=300.0)


_SAMPLED: dict = {}


def sample(disturbance: Disturbance | None, t: np.ndarray) -> np.ndarray:
    """Sample a disturbance on the time grid, checking shape and finiteness.

    Disturbances with a :meth:`Disturbance.cache_key` are sampled once per time grid
    (a read-only array shared by the runs of a study).
    """
    if disturbance is None:
        return np.zeros((len(t), 6))
    key = disturbance.cache_key()
    if key is not None and len(t):
        key = (key, float(t[0]), float(t[-1]), len(t))
        hit = _SAMPLED.get(key)
        if hit is not None:
            return hit
    d = _sample(disturbance, t)
    if key is not None and len(t):
        d.setflags(write=False)
        if len(_SAMPLED) >= 8:
            _SAMPLED.pop(next(iter(_SAMPLED)))
        _SAMPLED[key] = d
    return d


def _sample(disturbance: Disturbance, t: np.ndarray) -> np.ndarray:
    d = disturbance(t)
    if d.shape != (len(t), 6):
        raise ConfigurationError(f"disturbance {disturbance!r} returned shape {d.shape}; expected ({len(t)}, 6)",
                                 field="disturbance")
    if not np.all(np.isfinite(d)):
        k = int(np.flatnonzero(~np.all(np.isfinite(d), axis=1))[0])
        raise ConfigurationError(f"disturbance {disturbance!r} is not finite at t = {t[k]:g} s: {d[k].tolist()}",
                                 field="disturbance")
    return d
