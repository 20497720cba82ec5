"""`teleobs._jit`: numba's cache emptied when a source changed, and the Python twins."""

import numpy as np

from teleobs._jit import njit, python_twin, refresh_cache


def test_the_cache_is_emptied_when_a_source_changes(tmp_path):
    (tmp_path / "a.py").write_text("x = 1\n")
    cache = tmp_path / "__pycache__"
    cache.mkdir()
    (cache / "a.f-1.py311.nbi").write_bytes(b"index")
    (cache / "a.f-1.py311.1.nbc").write_bytes(b"code")
    (cache / "a.cpython-311.pyc").write_bytes(b"python's own")
    assert refresh_cache(tmp_path)  # no stamp yet: emptied
    assert sorted(p.name for p in cache.iterdir()) == ["a.cpython-311.pyc",
                                                        "teleobs-sources.sha256"]
    (cache / "a.f-1.py311.nbi").write_bytes(b"index")
    assert not refresh_cache(tmp_path)  # unchanged sources: kept
    assert (cache / "a.f-1.py311.nbi").exists()
    (tmp_path / "a.py").write_text("x = 2\n")  # an edit
    assert refresh_cache(tmp_path)
    assert not (cache / "a.f-1.py311.nbi").exists()


@njit
def helper(x):
    return 2.0 * x


@njit
def _inner(x):
    return helper(x) + 1.0


@njit
def _outer(x):
    return _inner(x) * 10.0


def test_a_twin_binds_names_in_the_kernels_it_calls():
    assert _outer(np.float64(1.0)) == 30.0
    twin = python_twin(_outer, helper=lambda x: -x)
    assert twin(1.0) == 0.0  # (−1 + 1) · 10: the binding reached _inner
    assert _outer(np.float64(1.0)) == 30.0  # the compiled kernel is untouched
