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

import types
from collections.abc import Callable
from typing import Any

_numba: Any
try:
    import numba as _numba

    NUMBA_ERROR: str | None = None
except Exception as exc:  # ImportError, or an install that cannot load its LLVM
    _numba = None
    NUMBA_ERROR = f"numba cannot be imported ({type(exc).__name__}: {exc})"


def njit(fn: Callable | None = None, **options: Any) -> Any:
    """``numba.njit(cache=True, **options)``; the function itself without numba."""
    def wrap(f: Callable) -> Any:
        if _numba is None:
            return f
        return _numba.njit(cache=True, **options)(f)
    return wrap if fn is None else wrap(fn)


def python_of(kernel: Any) -> Callable:
    """The Python function of a kernel (compiled or not)."""
    return getattr(kernel, "py_func", kernel)


_TWINS: dict[tuple[int, tuple[tuple[str, int], ...]], Callable] = {}


def python_twin(kernel: Any, **bindings: Callable) -> Callable:
    """``kernel``'s Python source with the global names in ``bindings`` bound to other
    functions (module docstring). Twins are cached per kernel and bindings."""
    key = (id(kernel), tuple(sorted((name, id(f)) for name, f in bindings.items())))
    twin = _TWINS.get(key)
    if twin is None:
        fn = python_of(kernel)
        missing = set(bindings) - set(fn.__code__.co_names)
        if missing:
            raise ValueError(f"{fn.__name__} does not use {sorted(missing)}")
        scope = {**fn.__globals__, **bindings}
        twin = types.FunctionType(fn.__code__, scope, fn.__name__, fn.__defaults__)
        _TWINS[key] = twin
    return twin


__all__ = ["NUMBA_ERROR", "njit", "python_of", "python_twin"]
