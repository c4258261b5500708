"""Shared fixtures: the storm8 vehicle and its effectiveness matrix."""

import numpy as np
import pytest

import octoftc


@pytest.fixture(scope="session")
def storm8():
    return octoftc.load_vehicle("storm8")


@pytest.fixture(scope="session")
def B_storm8(storm8):
    return np.asarray(octoftc.effectiveness_matrix(storm8))
