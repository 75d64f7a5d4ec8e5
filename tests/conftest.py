import numpy as np
import pytest

from auvtrack.vehicle import load_vehicle


@pytest.fixture(scope="session")
def paper_auv():
    return load_vehicle("paper-auv")


@pytest.fixture(scope="session")
def remus():
    return load_vehicle("remus100")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)

from hypothesis import settings

# Compiled kernels compile on their first call: no per-example deadline.
settings.register_profile("auvtrack", deadline=None, max_examples=60)
settings.load_profile("auvtrack")
