"""Shared fixtures (a seeded generator, a few models), the figures' test settings, the
compiled kernels warmed once before the test workers start, the long tests handed out first,
and a check that no test touched the package's sources."""

import hashlib
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import teleobs
from teleobs.model import Planar2R  # imports teleobs._jit: numba's cache is checked here, once
from teleobs.report import style

HERE = Path(__file__).parent
#: what the tests write of a figure: one format at a low resolution (a PDF costs as much as a
#: PNG, the 150-dpi PNG 25% more than this, and the constrained layout 40% of the drawing);
#: tests marked `real_figures` keep the settings
TEST_FIGURES = {"DPI": 40, "FORMATS": ("png",), "LAYOUT": None}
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


#: the package's sources (the installed package's, editable or not): the numba cache is keyed
#: on them (`teleobs._jit.refresh_cache`), so a test that wrote there would empty the cache under
#: the other workers
SRC = Path(teleobs.__file__).parent


def _sources() -> str:
    """A digest of every ``.py`` under `SRC`: names, sizes and contents."""
    digest = hashlib.sha256()
    for path in sorted(SRC.rglob("*.py")):
        digest.update(f"{path.relative_to(SRC)} {path.stat().st_size}".encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


@pytest.hookimpl(tryfirst=True)
def pytest_sessionstart(session):
    if not hasattr(session.config, "workerinput"):
        session.config._teleobs_sources = _sources()


def pytest_sessionfinish(session, exitstatus):
    """Fail the run if a ``.py`` of the package appeared, went or changed while it ran."""
    before = getattr(session.config, "_teleobs_sources", None)
    if before is not None and _sources() != before:
        reporter = session.config.pluginmanager.get_plugin("terminalreporter")
        if reporter is not None:
            reporter.write_line(f"teleobs: a .py file under {SRC} appeared, went or changed "
                                "during the run (the numba cache is keyed on them)", red=True)
        if session.exitstatus == pytest.ExitCode.OK:  # an interruption stays one
            session.exitstatus = pytest.ExitCode.TESTS_FAILED


def _long(item) -> bool:
    """A test of tens of seconds: marked `slow`, or in a module that one worker takes whole
    (`xdist_group`: the module shares a costly fixture)."""
    return any(item.get_closest_marker(name) is not None for name in ("slow", "xdist_group"))


def pytest_collection_modifyitems(config, items):
    """The modules with a long test first, so that the workers do not end on one long test
    while the other waits; a module stays together (its module-scoped fixtures are made once),
    and the sort is stable (the order is otherwise the collection's, or pytest-randomly's)."""
    def module(item) -> str:
        return getattr(getattr(item, "module", None), "__name__", "")

    long_modules = {module(item) for item in items if _long(item)}
    items.sort(key=lambda item: module(item) not in long_modules)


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
