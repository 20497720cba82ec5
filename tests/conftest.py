"""Shared fixtures: a seeded generator and a few models."""

import numpy as np
import pytest

from teleobs.model import Planar2R


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(12345)


MODELS = {
    "paper": Planar2R(),
    "vertical-unequal": Planar2R(link_lengths=(0.7, 1.3), gravity_vector=(0.0, -9.81)),
    "tilted": Planar2R(link_lengths=(1.2, 0.8), gravity_vector=(3.0, -4.0)),
}


@pytest.fixture(params=list(MODELS), ids=list(MODELS))
def model(request) -> Planar2R:
    return MODELS[request.param]
