"""The package's layers go one way: every import of a teleobs module, at the top of a file or
inside a function, points to the same layer or a lower one, so there is no import cycle, and
the leaf modules import only each other."""

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).parents[1] / "src" / "teleobs"
#: lowest first: the loop's roles in the order the data flows (model → plant →
#: observers/controllers → simulation → metrics/report → command line)
LAYERS = [
    {"_jit", "_types", "_linalg", "record", "_signals", "_files", "_progress"},
    {"model"},
    {"interaction", "channel"},
    {"plant"},
    {"observers"},
    {"controllers", "conformance"},
    {"scenarios"},
    {"simulation"},
    {"metrics", "batch", "report", "compare"},
    {"bench", "cli", "__main__"},
]
LEAVES = LAYERS[0]
RANK = {name: i for i, layer in enumerate(LAYERS) for name in layer}


def _part(module: str) -> str:
    """The first component under teleobs of a dotted module name."""
    return module.split(".")[0]


def _imports(path: Path, root: Path = SRC) -> list[tuple[int, str]]:
    """``(line, teleobs part)`` of every import of a teleobs module in ``path`` (a module of
    the package at ``root``)."""
    rel = path.relative_to(root).with_suffix("")
    package = list(rel.parts[:-1]) if rel.name != "__init__" else list(rel.parts[:-1])
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[:len(package) - (node.level - 1)] if node.level > 1 else package
                target = [*base, *(node.module.split(".") if node.module else [])]
                # `from .. import __version__`: the package root (lazy, PEP 562: it imports
                # nothing when loaded)
                out.append((node.lineno, target[0] if target else "__init__"))
            elif node.module and node.module.split(".")[0] == "teleobs":
                parts = node.module.split(".")
                out.append((node.lineno, parts[1] if len(parts) > 1 else "__init__"))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "teleobs":
                    out.append((node.lineno, parts[1] if len(parts) > 1 else "__init__"))
    return out


#: every module but the package root, whose public names are imported on first use only
FILES = sorted(p for p in SRC.rglob("*.py") if p != SRC / "__init__.py")


def test_every_module_has_a_layer():
    parts = {_part(str(p.relative_to(SRC).with_suffix("")).replace("/", ".")) for p in FILES}
    assert parts <= set(RANK), parts - set(RANK)


def _check(path: Path, root: Path = SRC) -> None:
    own = _part(str(path.relative_to(root).with_suffix("")).replace("/", "."))
    for line, target in _imports(path, root):
        if target in (own, "__init__"):
            continue
        assert own not in LEAVES or target in LEAVES, (
            f"{path.name}:{line}: the leaf {own} imports {target}")
        assert RANK[target] <= RANK[own], (
            f"{path.relative_to(root)}:{line} imports {target} (layer {RANK[target]}) from "
            f"{own} (layer {RANK[own]})")


@pytest.mark.parametrize("path", FILES, ids=[str(p.relative_to(SRC)) for p in FILES])
def test_imports_go_down(path):
    _check(path)


def test_the_check_sees_an_upward_import(tmp_path):
    """An import of the simulation from a kernel would be caught. The probe lies in a copy of
    the package's layout under ``tmp_path``, never in ``src/``: the numba cache is keyed on a
    hash of the sources, and a file appearing there would empty it under a running test."""
    root = tmp_path / "teleobs"
    bad = root / "model" / "_probe_upward.py"
    bad.parent.mkdir(parents=True)
    bad.write_text("from ..simulation import simulate\n", encoding="utf-8")
    with pytest.raises(AssertionError, match="imports simulation"):
        _check(bad, root)
    # and a downward one passes
    bad.write_text("from .._jit import njit\n", encoding="utf-8")
    _check(bad, root)
