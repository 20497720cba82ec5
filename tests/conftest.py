"""Shared fixtures (a seeded generator, a few models), the figures' test settings, and the
compiled kernels warmed once before the test workers start."""

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from teleobs.model import Planar2R  # imports teleobs._jit: numba's cache is checked here, once
from teleobs.report import style

HERE = Path(__file__).parent
#: what the tests write of a figure: one format at a low resolution (a PDF costs as much as a
#: PNG, and the 150-dpi PNG 25% more than this); tests marked `real_figures` keep the settings
TEST_FIGURES = {"DPI": 40, "FORMATS": ("png",)}
REAL_FIGURES = {name: getattr(style, name) for name in TEST_FIGURES}


def _workers(config) -> int:
    """How many xdist workers this run starts (0: none, or this is a worker)."""
    if hasattr(config, "workerinput"):
        return 0
    return int(getattr(config.option, "numprocesses", 0) or 0)


def pytest_configure(config):
    """Before xdist starts its workers: compile every kernel group into numba's cache, one
    process a group, side by side (`warm_cache.py`). Loaded from the cache, it takes seconds."""
    if _workers(config) == 0:
        return
    start = time.perf_counter()
    env = {**os.environ, "PYTHONWARNINGS": "ignore"}
    procs = {group: subprocess.Popen([sys.executable, str(HERE / "warm_cache.py"), group],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                     text=True, env=env)
             for group in ("loop", "steps")}
    said = []
    for group, proc in procs.items():
        _, err = proc.communicate()
        said.append(err.strip().splitlines()[-1] if err.strip() else group)
        if proc.returncode != 0:  # the tests that need it compile it and fail with the reason
            said[-1] = f"{group} failed (exit {proc.returncode})"
    config._teleobs_warm = (f"numba cache warmed in {time.perf_counter() - start:.0f} s "
                            f"({', '.join(said)})")


def pytest_report_header(config):
    return getattr(config, "_teleobs_warm", None)


@pytest.fixture(scope="session", autouse=True)
def _test_figures():
    """Figures at `TEST_FIGURES` for the whole session (module-scoped fixtures included)."""
    with pytest.MonkeyPatch.context() as mp:
        for name, value in TEST_FIGURES.items():
            mp.setattr(style, name, value)
        yield


@pytest.fixture(autouse=True)
def _real_figures(request):
    """A test marked `real_figures` writes what a user gets (PNG at 150 dpi and PDF)."""
    if request.node.get_closest_marker("real_figures") is None:
        yield
        return
    with pytest.MonkeyPatch.context() as mp:
        for name, value in REAL_FIGURES.items():
            mp.setattr(style, name, value)
        yield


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
