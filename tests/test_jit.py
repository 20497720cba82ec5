"""`teleobs._jit`: numba's cache emptied when a source changed, and the Python twins."""

import ast
from pathlib import Path

import numpy as np

import teleobs
from teleobs._jit import DOWNSTREAM, njit, python_twin, refresh_cache

PACKAGE = Path(teleobs.__file__).parent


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
    (cache / "a.f-1.py311.nbi").write_bytes(b"index")
    (tmp_path / "cli.py").write_text("# the command line\n")  # downstream: does not count
    (tmp_path / "batch").mkdir()
    (tmp_path / "batch" / "sweep.py").write_text("y = 1\n")
    assert not refresh_cache(tmp_path)
    assert (cache / "a.f-1.py311.nbi").exists()


def _downstream_names(tree, path):
    """The names a module binds by importing them from a DOWNSTREAM module."""
    here = path.relative_to(PACKAGE).parent
    names = set()
    for node in ast.walk(tree):
        if not (isinstance(node, ast.ImportFrom) and node.level):
            continue
        base = here
        for _ in range(node.level - 1):
            base = base.parent
        for alias in node.names:
            target = base.joinpath(*(node.module.split(".") if node.module else [alias.name]))
            first = target.parts[0]
            if first in DOWNSTREAM or f"{first}.py" in DOWNSTREAM:
                names.add(alias.asname or alias.name)
    return names


def _is_kernel(fn):
    return any("njit" in ast.unparse(d) for d in fn.decorator_list)


def test_no_kernel_lives_in_or_refers_to_a_downstream_module():
    # the cache is kept across edits of DOWNSTREAM modules: right only while none holds a
    # kernel and no kernel refers to a name from one (numba freezes what a kernel refers to)
    kernels = 0
    for path in PACKAGE.rglob("*.py"):
        rel = path.relative_to(PACKAGE)
        tree = ast.parse(path.read_text())
        fns = [n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and _is_kernel(n)]
        kernels += len(fns)
        if rel.parts[0] in DOWNSTREAM:
            assert not fns, (rel, [f.name for f in fns])
            continue
        banned = _downstream_names(tree, path)
        for fn in fns:
            used = {n.id for n in ast.walk(fn) if isinstance(n, ast.Name)}
            assert not used & banned, (rel, fn.name, used & banned)
    assert kernels > 50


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
