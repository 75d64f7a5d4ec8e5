import os
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import settings

from auvtrack.model.vehicle import load_vehicle

# HDF5's file locks fail spuriously on some file systems; the tests write only their own temp files
# (read by HDF5 when it opens its first file, after these imports)
os.environ.setdefault("HDF5_USE_FILE_LOCKING", "FALSE")


# The tests fly the real-time controller's compiled step from its first call, whatever numba's cache holds
# (a vehicle's default holds its start while the kernels compile: tests/test_realtime_hold.py tests that)
import auvtrack.control.realtime  # noqa: E402

auvtrack.control.realtime.WHILE_COMPILING = "wait"


@pytest.fixture(scope="session")
def paper_auv():
    return load_vehicle("paper-auv")


@pytest.fixture(scope="session")
def remus():
    return load_vehicle("remus100")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)

# Compiled kernels compile on their first call: no per-example deadline.
settings.register_profile("auvtrack", deadline=None, max_examples=60)
settings.load_profile("auvtrack")



@dataclass
class ArrayReference:
    """A reference trajectory given by arrays (what the simulation reads of a Reference)."""

    T: float
    t: np.ndarray
    eta: np.ndarray
    eta_dot: np.ndarray
    eta_ddot: np.ndarray


def hold_reference(T=0.1, duration=100.0, eta=(0, 0, 10.0, 0, 0, 0)):
    """Station keeping: eta_d constant."""
    t = np.arange(0.0, duration + T / 2, T)
    e = np.tile(np.asarray(eta, dtype=float), (len(t), 1))
    return ArrayReference(T, t, e, np.zeros_like(e), np.zeros_like(e))


def smooth_reference(T=0.1, duration=200.0):
    """A smooth 6-DOF-ish maneuver (zero roll, small pitch) that starts at rest."""
    t = np.arange(0.0, duration + T / 2, T)
    s = 0.5 * (1 - np.cos(np.pi * np.clip(t / 60.0, 0, 1)))  # smooth start
    eta = np.zeros((len(t), 6))
    eta[:, 0] = 20 * s * np.sin(t / 30)
    eta[:, 1] = 15 * s * (1 - np.cos(t / 40))
    eta[:, 2] = 10 + 5 * s * np.sin(t / 25)
    eta[:, 4] = 0.1 * s * np.sin(t / 20)
    eta[:, 5] = 0.8 * s * np.sin(t / 35)
    dot = np.gradient(eta, T, axis=0)
    return ArrayReference(T, t, eta, dot, np.gradient(dot, T, axis=0))
