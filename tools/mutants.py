"""The break-it checks of earlier work, kept: each mutant is applied to a copy of the checkout,
and the tests named for it are run there, the fast lane first, then the slow ones if the fast
lane let it live. A mutant is killed when a test fails; it lives when they all pass.

    python tools/mutants.py                 # every mutant, two at a time
    python tools/mutants.py --list          # their ids and what they break
    python tools/mutants.py floor stop-flag  # some, by id
    python tools/mutants.py --repo ../old   # another checkout's tests against these mutants

First the named tests run once on an unchanged copy: a mutant counts as killed only by a test
that passes there. The report is a table (Markdown) on stdout, and ``--json PATH`` writes it.
A mutant whose ``old`` text is no longer in its file (the code moved) is reported as stale, and
one none of whose named tests passes on the unchanged copy as untested, not as killed; the exit
status is 1 if any mutant lives, is stale or untested.

Each copy carries the checkout's numba cache; a mutant of a module the kernels depend on
empties it (`teleobs._jit.refresh_cache`) and the kernels its tests use compile again (up to
about three minutes for the compiled loop).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

from mutant_list import MUTANTS

ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Mutant:
    """``old`` replaced by ``new`` (each exactly once) in ``file``; ``tests``: pytest paths or
    node ids that should kill it; ``origin``: the closing note it comes from."""

    id: str
    what: str
    file: str
    old: str
    new: str
    tests: tuple[str, ...]
    origin: str


def _copy(repo: Path, dest: Path) -> Path:
    """``src`` (with numba's cache and its mtimes), ``tests`` and ``pyproject.toml`` of
    ``repo`` under ``dest``."""
    for part in ("src", "tests"):
        shutil.copytree(repo / part, dest / part, symlinks=True,
                        ignore=shutil.ignore_patterns("*.egg-info", ".pytest_cache"))
    shutil.copy2(repo / "pyproject.toml", dest / "pyproject.toml")
    if (repo / "README.md").exists():
        shutil.copy2(repo / "README.md", dest / "README.md")
    return dest


def _pytest(root: Path, tests: tuple[str, ...], marker: str, tag: str) -> tuple[set[str],
                                                                                  set[str]]:
    """Run ``tests`` in ``root`` (one process, no xdist); the node ids that failed and that
    passed."""
    xml = root / f"junit-{tag}.xml"
    env = {**os.environ, "PYTHONPATH": str(root / "src"), "CI": "1"}
    cmd = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-n", "0",
           "-m", marker, f"--junitxml={xml}"]
    done = subprocess.run([*cmd, *tests], cwd=root, env=env, stdout=subprocess.PIPE,
                          stderr=subprocess.STDOUT, text=True, timeout=3600)
    # a named test that is not there stops pytest before it runs any: run the others
    said = re.findall(r"ERROR: (?:file or directory )?not found: (.+)", done.stdout)
    missing = {os.path.relpath(t.strip(), root) if os.path.isabs(t.strip()) else t.strip()
               for t in said}
    if missing:
        print(f"{tag}: not found, left out: {', '.join(sorted(missing))}", file=sys.stderr)
        rest = [t for t in tests if t not in missing]
        xml.unlink(missing_ok=True)
        if rest:  # (with none named, pytest would run the whole lane)
            subprocess.run([*cmd, *rest], cwd=root, env=env, stdout=subprocess.DEVNULL,
                           stderr=subprocess.DEVNULL, timeout=3600)
    failed, passed = set(), set()
    if not xml.exists():
        return {"(pytest did not run)"}, passed
    for case in ET.parse(xml).getroot().iter("testcase"):
        node = f"{case.get('classname')}::{case.get('name')}"
        if case.find("failure") is not None or case.find("error") is not None:
            failed.add(node)
        elif case.find("skipped") is None:
            passed.add(node)
    return failed, passed


def _named(test: str, node: str) -> bool:
    """Whether the junit node ``node`` (``tests.a.test_b::test_c[x]``) is one that the named
    test ``test`` (a pytest path or node id: ``tests/a/test_b.py::test_c``) runs."""
    path, _, rest = test.partition("::")
    module = (path[:-3] if path.endswith(".py") else path).rstrip("/").replace("/", ".")
    if not rest:
        return node.startswith(module + "::") or node.startswith(module + ".")
    want = f"{module}::{rest}"
    return node == want or node.startswith(want + "[")


def run_one(repo: Path, m: Mutant, baseline: set[str]) -> dict:
    """Apply ``m`` on a fresh copy of ``repo``; its killers, fast lane first. A mutant none of
    whose named tests passes unchanged is "untested" (a test renamed or gone), not killed."""
    start = time.perf_counter()
    if not any(_named(t, node) for t in m.tests for node in baseline):
        return {"id": m.id, "what": m.what, "result": "untested",
                "detail": "none of its named tests passes unchanged", "killers": [],
                "lane": "", "seconds": 0.0}
    with tempfile.TemporaryDirectory(prefix=f"mutant-{m.id}-") as tmp:
        root = _copy(repo, Path(tmp))
        path = root / m.file
        text = path.read_text(encoding="utf-8")
        if text.count(m.old) != 1:
            return {"id": m.id, "what": m.what, "result": "stale",
                    "detail": f"{m.file}: the text to change occurs {text.count(m.old)} times",
                    "killers": [], "lane": "", "seconds": 0.0}
        path.write_text(text.replace(m.old, m.new), encoding="utf-8")
        killers: set[str] = set()
        lane = ""
        for lane, marker in (("fast", "not slow"), ("slow", "slow")):
            failed, _ = _pytest(root, m.tests, marker, lane)
            killers = failed & baseline
            if killers:
                break
    return {"id": m.id, "what": m.what, "result": "killed" if killers else "lives",
            "killers": sorted(killers), "lane": lane if killers else "",
            "detail": "", "seconds": round(time.perf_counter() - start, 1)}


def baseline_of(repo: Path, mutants: list[Mutant]) -> set[str]:
    """The named tests that pass on an unchanged copy (a killer must be one of them)."""
    tests = tuple(sorted({t for m in mutants for t in m.tests}))
    with tempfile.TemporaryDirectory(prefix="mutant-baseline-") as tmp:
        root = _copy(repo, Path(tmp))
        passed: set[str] = set()
        for marker in ("not slow", "slow"):
            failed, ok = _pytest(root, tests, marker, marker.replace(" ", "-"))
            if failed:
                print(f"baseline: {len(failed)} named tests fail unchanged, e.g. "
                      f"{sorted(failed)[0]}", file=sys.stderr)
            passed |= ok
    return passed


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("ids", nargs="*", help="mutant ids (default: all)")
    ap.add_argument("--repo", type=Path, default=ROOT, help="checkout whose tests run")
    ap.add_argument("--jobs", type=int, default=2, help="mutants at a time")
    ap.add_argument("--json", type=Path, help="write the results here")
    ap.add_argument("--list", action="store_true", help="list the mutants and stop")
    args = ap.parse_args(argv)
    mutants = [Mutant(**m) for m in MUTANTS]
    if args.list:
        for m in mutants:
            print(f"{m.id:24s} {m.what}  [{m.origin}]")
        return 0
    unknown = set(args.ids) - {m.id for m in mutants}
    if unknown:
        ap.error(f"unknown mutant ids: {', '.join(sorted(unknown))}")
    chosen = [m for m in mutants if not args.ids or m.id in args.ids]
    repo = args.repo.resolve()
    start = time.perf_counter()
    baseline = baseline_of(repo, chosen)
    print(f"baseline: {len(baseline)} named tests pass unchanged "
          f"({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    if not baseline:  # pytest did not run them (a named test that does not exist, say)
        print("mutants: no named test passes on the unchanged copy: nothing can be judged",
              file=sys.stderr)
        return 2
    with ThreadPoolExecutor(args.jobs) as pool:
        futures = [pool.submit(run_one, repo, m, baseline) for m in chosen]
        results = []
        for f in futures:
            r = f.result()
            results.append(r)
            print(f"{r['id']}: {r['result']} ({r['seconds']} s)", file=sys.stderr, flush=True)
    print("| mutant | what it breaks | result | lane | killed by |")
    print("|---|---|---|---|---|")
    for r in results:
        who = ", ".join(k.split("::")[-1] for k in r["killers"][:3])
        more = f" (+{len(r['killers']) - 3})" if len(r["killers"]) > 3 else ""
        print(f"| {r['id']} | {r['what']} | {r['result']} {r['detail']}| {r['lane']} | "
              f"{who}{more} |")
    alive = [r["id"] for r in results if r["result"] != "killed"]
    print(f"\n{len(results) - len(alive)} of {len(results)} killed "
          f"in {time.perf_counter() - start:.0f} s" + (f"; not killed: {', '.join(alive)}"
                                                       if alive else ""))
    if args.json:
        args.json.write_text(json.dumps(results, indent=1))
    return 1 if alive else 0


if __name__ == "__main__":
    sys.exit(main())
