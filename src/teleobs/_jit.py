"""numba, or plain Python when numba cannot be imported (a leaf module: it imports nothing of
teleobs).

Every kernel of teleobs is written once, in the subset of Python that numba compiles, and
decorated with `njit`. With numba present the kernels are compiled (and cached on disk); without
it they run as the Python they are, so the readable engine still works and the compiled engine
refuses to run (`NUMBA_ERROR` says why).

`python_twin` runs a compiled driver's own source by Python with some of its global names
bound to other functions: a driver written against the closed-form arm's kernels runs, unchanged,
on a Pinocchio arm whose dynamics only Python can call.
"""

from __future__ import annotations

import hashlib
import types
from collections.abc import Callable
from pathlib import Path
from typing import Any

_numba: Any
try:
    import numba as _numba

    NUMBA_ERROR: str | None = None
except Exception as exc:  # ImportError, or an install that cannot load its LLVM
    _numba = None
    NUMBA_ERROR = f"numba cannot be imported ({type(exc).__name__}: {exc})"


def refresh_cache(root: Path = Path(__file__).parent) -> bool:
    """Empty numba's on-disk cache of teleobs when any of teleobs's sources changed since it was
    written: numba checks only the file of a cached function itself, not the kernels it calls
    (which the compiled loop inlines or calls), so an edited kernel would otherwise run in its
    old form.
    The modules downstream of the simulation (`DOWNSTREAM`) do not count.
    Only the default cache beside the modules is handled (not one under NUMBA_CACHE_DIR).
    Returns whether the cache was emptied."""
    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        if _downstream(path.relative_to(root)):
            continue
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(path.read_bytes())
    stamp = root / "__pycache__" / "teleobs-sources.sha256"
    try:
        if stamp.read_text() == digest.hexdigest():
            return False
    except OSError:
        pass
    try:
        for cached in root.rglob("__pycache__/*.nb[ic]"):
            cached.unlink(missing_ok=True)
        stamp.parent.mkdir(exist_ok=True)
        stamp.write_text(digest.hexdigest())
    except OSError:  # a read-only install: numba then caches elsewhere or not at all
        pass
    return True


#: the modules downstream of the simulation (imports flow one way: no kernel can refer to
#: them), whose edits leave the compiled kernels as they are; `tests/test_jit.py` checks
#: that none holds a kernel and no kernel module imports one
DOWNSTREAM = ("batch", "report", "compare", "metrics", "cli.py", "conformance.py",
              "__main__.py", "_files.py", "_progress.py", "_signals.py")


def _downstream(relative: Path) -> bool:
    return relative.parts[0] in DOWNSTREAM


if _numba is not None:
    refresh_cache()


def njit(fn: Callable | None = None, **options: Any) -> Any:
    """``numba.njit(cache=True, **options)``; the function itself without numba.

    ``inline="always"`` is for small kernels and the small drivers of the paper's sample (the
    plant, the master's and the slave's laws, the sensor): numba's inliner copies the callee's
    whole IR, its own inlined kernels included, at every call site, at a cost that grows with
    the square of its size (the EAOB's step inlined into the compiled loop cost about 40 s of
    compile). A large driver (an observer's step, the task-space law) is compiled on its own
    and called; a caller that passes a global constant (``NQ``) gets a specialisation for that
    value (numba types it as a literal), so the sizes stay constants in the callee and LLVM
    unrolls its loops. A call costs some tenths of a µs (numba counts a reference to every
    array argument): the EAOB's step is called twice a sample."""
    def wrap(f: Callable) -> Any:
        if _numba is None:
            return f
        return _numba.njit(cache=True, **options)(f)
    return wrap if fn is None else wrap(fn)


def python_of(kernel: Any) -> Callable:
    """The Python function of a kernel (compiled or not)."""
    return getattr(kernel, "py_func", kernel)


_TWINS: dict[tuple[int, tuple[tuple[str, int], ...]], Callable] = {}


def _callees(fn: Callable) -> dict[str, Any]:
    """The kernels (compiled or not) a function calls by global name."""
    out = {}
    for name in fn.__code__.co_names:
        obj = fn.__globals__.get(name)
        if obj is not None and (hasattr(obj, "py_func") or isinstance(obj, types.FunctionType)):
            out[name] = obj
    return out


def _uses(kernel: Any, names: set[str], seen: set[int]) -> bool:
    """Whether ``kernel``, or a kernel it calls, calls one of ``names`` by global name."""
    fn = python_of(kernel)
    if id(fn) in seen or not isinstance(fn, types.FunctionType):
        return False
    seen.add(id(fn))
    if names & set(fn.__code__.co_names):
        return True
    return any(_uses(k, names, seen) for k in _callees(fn).values())


def python_twin(kernel: Any, **bindings: Callable) -> Callable:
    """``kernel``'s Python source with the global names in ``bindings`` bound to other
    functions, in it and in every kernel it calls that uses them (module docstring). Twins
    are cached per kernel and bindings."""
    key = (id(kernel), tuple(sorted((name, id(f)) for name, f in bindings.items())))
    twin = _TWINS.get(key)
    if twin is None:
        fn = python_of(kernel)
        names = set(bindings)
        scope = dict(fn.__globals__)
        for name, callee in _callees(fn).items():
            if name not in names and _uses(callee, names, set()):
                scope[name] = python_twin(callee, **bindings)
        scope.update({name: f for name, f in bindings.items() if name in fn.__code__.co_names})
        twin = types.FunctionType(fn.__code__, scope, fn.__name__, fn.__defaults__)
        _TWINS[key] = twin
    return twin


__all__ = ["NUMBA_ERROR", "njit", "python_of", "python_twin", "refresh_cache"]
