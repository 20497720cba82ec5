"""Command line: parse, load and validate the scenario, simulate, save. No physics here.

    teleobs list
    teleobs keys
    teleobs run SCENARIO|FILE.toml [--observer ID] [--seed N] [--set KEY=VALUE]...
                --out DIR [--force]
    teleobs reproduce --out DIR [--seeds N] [--jobs J] [--duration S] [--force] [--cluster A]
    teleobs sweep SCENARIO --seeds N [--set KEY=VALUE]... [--jobs J] --out DIR [--force|--resume]
                  [--cluster local|tcp://HOST:PORT]
    teleobs compare --out DIR [--seeds N] [--jobs J] [--observers ID,...] [--quick] [--force]
    teleobs animate RUN_DIR [--out DIR] [--format gif|mp4] [--speed X] [--fps N] [--force]

Exit codes: 0 a completed simulation (also one that diverged: that is a result), 1 runs that
failed on every try or a cluster lost mid-study (named; a sweep keeps the finished runs for
--resume), 2 bad input, 130 interrupted (Ctrl-C or SIGTERM; nothing half-written is left).
"""

from __future__ import annotations

import argparse
import fnmatch
import json
import shlex
import sys
import textwrap
import time
from pathlib import Path
from typing import Any, NoReturn

from . import __version__, _signals
from ._files import (
    Interrupted,
    Output,
    OutputError,
    StdoutError,
    guarded_stdout,
    prepare_output,
    silence_stdout,
    write_marker,
)
from .metrics import compute_metrics, finite_or_none
from .observers import OBSERVERS
from .report.rundir import RunDirError
from .scenarios import (
    ScenarioError,
    dump_scenario,
    group_overrides,
    load_scenario,
    preset_ids,
    scenario_keys,
)
from .simulation import ENGINE_CHOICES, EngineError, Trajectory, simulate
from .simulation.engines import choose


class _Parser(argparse.ArgumentParser):
    """argparse with the project's one-line errors (exit 2) instead of usage and error."""

    def error(self, message: str) -> NoReturn:
        self.exit(2, f"{self.prog}: error: {message} (see `{self.prog} --help`)\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="teleobs", description="Sensorless bilateral teleoperation: EAOB and "
                                "Nicosia observers on the paper's 2-DOF arm or any URDF arm.")
    p.add_argument("--version", action="version", version=f"teleobs {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    sub.add_parser("list", help="the presets, one line each")
    keys = sub.add_parser("keys", help="every scenario key with its unit, default and meaning")
    keys.add_argument("pattern", nargs="?", help="only the keys containing this text (or "
                      "matching this glob, e.g. 'eaob.*.R')")
    keys.add_argument("--markdown", action="store_true", help="the whole table in Markdown "
                      "(as in the README)")
    show = sub.add_parser("show", help="a preset (or scenario file) as the TOML of every key")
    show.add_argument("scenario", help="a preset id (see `teleobs list`) or a TOML file")
    run = sub.add_parser("run", help="simulate one scenario and save trajectory, scenario, metrics")
    run.add_argument("scenario", help="a preset id (see `teleobs list`) or a TOML file")
    run.add_argument("--observer", choices=sorted(OBSERVERS), help="observer on both sides")
    run.add_argument("--seed", type=int, help="seed of the run's random generator")
    run.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                     help="override a scenario key, e.g. --set environment.stiffness=10 or "
                          "--set operator.amplitude=[1.5,1.0]; repeatable")
    run.add_argument("--out", required=True, type=str, help="output directory (must not exist, "
                     "unless --force)")
    run.add_argument("--force", action="store_true", help="replace an existing output directory")
    run.add_argument("--engine", choices=ENGINE_CHOICES, default="auto",
                     help="auto (default): the compiled loop where it supports the scenario, "
                          "else the readable one; fast: the compiled loop, or an error; "
                          "reference: the readable loop")
    run.add_argument("--plot", action="store_true", help="also draw the run's figures into "
                     "OUT/plots (as `teleobs plot`)")
    plot = sub.add_parser("plot", help="a run's figures (PNG and PDF) from its trajectory.npz")
    plot.add_argument("run_dir", metavar="RUN_DIR", help="a directory written by `teleobs run`")
    plot.add_argument("--out", type=str, help="output directory (default RUN_DIR/plots; must not "
                      "exist, unless --force)")
    plot.add_argument("--force", action="store_true", help="replace an existing output directory")
    sw = sub.add_parser("sweep", help="one scenario over seeds (and a grid of --set values)")
    sw.add_argument("scenario", help="a preset id or a TOML file")
    sw.add_argument("--seeds", type=_positive_int, required=True, help="seeds 0 … N-1 per point")
    sw.add_argument("--observer", choices=sorted(OBSERVERS), help="observer on both sides")
    sw.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                    help="override a key; the same key given several times is a grid axis")
    sw.add_argument("--jobs", type=_jobs, default=None,
                    help="worker processes (default, and at most: all cores)")
    sw.add_argument("--out", required=True, type=str, help="output directory")
    sw.add_argument("--force", action="store_true", help="replace an existing output directory "
                    "(and discard an interrupted sweep's DIR.partial)")
    sw.add_argument("--resume", action="store_true", help="finish an interrupted sweep: run only "
                    "what DIR.partial does not hold")
    sw.add_argument("--engine", choices=ENGINE_CHOICES, default="auto", help="as for run")
    sw.add_argument("--cluster", type=_cluster, default=None, metavar="ADDRESS",
                    help="run on Dask instead of worker processes: 'local' (a LocalCluster of "
                         "--jobs workers) or a scheduler's tcp://HOST:PORT; needs "
                         "pip install -e \".[cluster]\"")
    be = sub.add_parser("bench", help="speed of the hot path against filterpy, as a table")
    be.add_argument("--json", type=str, help="also write the figures to this JSON file")
    be.add_argument("--quick", action="store_true", help="few repetitions (a smoke test)")
    rep = sub.add_parser("reproduce", help="the paper's study: figures, claims, report.html")
    rep.add_argument("--out", required=True, type=str, help="output directory")
    rep.add_argument("--seeds", type=_positive_int, default=10,
                     help="seeds of the noisy presets (default 10)")
    rep.add_argument("--jobs", type=_jobs, default=None,
                     help="worker processes (default, and at most: all cores)")
    rep.add_argument("--duration", type=_positive_float, default=10.0,
                     help="length of each run in s (default 10)")
    rep.add_argument("--force", action="store_true", help="replace an existing output directory")
    rep.add_argument("--engine", choices=ENGINE_CHOICES, default="auto", help="as for run")
    rep.add_argument("--cluster", type=_cluster, default=None, metavar="ADDRESS",
                     help="run on Dask, as for sweep (the figures are drawn here)")
    co = sub.add_parser("compare", help="every observer on the same cases, as published and "
                        "at matched delay, and the noise-delay front: compare.csv/md/html")
    co.add_argument("--out", required=True, type=str, help="output directory")
    co.add_argument("--seeds", type=_positive_int, default=10,
                    help="seeds of the noisy runs (default 10, at least 2)")
    co.add_argument("--jobs", type=_jobs, default=None,
                    help="worker processes (default, and at most: all cores)")
    co.add_argument("--observers", type=str, default=None, metavar="ID,ID,...",
                    help="only these observers (default: every registered one)")
    co.add_argument("--quick", action="store_true", help="at most 2 seeds and 2 s closed-loop "
                    "runs (a smoke test, not a result)")
    co.add_argument("--force", action="store_true", help="replace an existing output directory")
    an = sub.add_parser("animate", help="a saved run as an animation: a GIF (or MP4) and a "
                        "self-contained HTML player")
    an.add_argument("run_dir", metavar="RUN_DIR", help="a directory made by `teleobs run --out`")
    an.add_argument("--out", type=str, help="output directory (default RUN_DIR/animation; must "
                    "not exist, unless --force)")
    an.add_argument("--format", choices=("gif", "mp4"), default="gif",
                    help="the video beside animation.html (default gif; mp4 needs "
                         "pip install -e \".[video]\")")
    an.add_argument("--speed", type=_positive_float, default=1.0,
                    help="simulated seconds per second shown (default 1: real time)")
    an.add_argument("--fps", type=_positive_int, default=20,
                    help="frames per second, at most 50 (default 20)")
    an.add_argument("--force", action="store_true", help="replace an existing output directory")
    an.add_argument("--still", type=float, metavar="T", help="also write still.png, the frame at "
                    "simulated time T s")
    return p


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _cluster(text: str) -> str:
    from .batch.cluster import ClusterError, check_address

    try:
        return check_address(text)
    except ClusterError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected 'local' or a scheduler's "
                                         "address, tcp://HOST:PORT") from None


def _jobs(text: str) -> int:
    from .batch.jobs import available_cores

    value, cores = _positive_int(text), available_cores()
    if value > cores:
        raise argparse.ArgumentTypeError(f"{value}: more than the {cores} cores available "
                                         "(more workers than cores only compete for them)")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0 or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _fail(message: str) -> int:
    print(f"teleobs: error: {message}", file=sys.stderr)
    return 2


def cmd_list() -> int:
    """Print the presets."""
    for pid in preset_ids():
        print(f"{pid:<16} {load_scenario(pid).description}")
    return 0


def cmd_keys(pattern: str | None = None, markdown: bool = False) -> int:
    """Print the scenario reference: for a terminal, each key on a line with its unit and
    default and its meaning wrapped below it (100 columns); ``markdown``: the README's table;
    ``pattern``: only the keys containing it, or matching it as a glob."""
    rows = scenario_keys()
    if pattern is not None:
        glob = any(c in pattern for c in "*?[")
        rows = [r for r in rows
                if (fnmatch.fnmatchcase(r[0], pattern) if glob else pattern in r[0])]
        if not rows:
            return _fail(f"no scenario key matches {pattern!r} (see `teleobs keys`)")
    if markdown:
        print("| key | unit | default | meaning |\n|---|---|---|---|")
    for key, unit, default, doc in rows:
        shown = json.dumps(list(default) if isinstance(default, tuple) else default)
        if markdown:
            print(f"| `{key}` | {unit} | `{shown}` | {doc} |")
            continue
        head = f"{key}  [{unit}]  default {shown}"
        print(head if len(head) <= 100 else head[:99] + "…")
        print(textwrap.fill(doc, 100, initial_indent="    ", subsequent_indent="    "))
    return 0


def cmd_show(scenario: str) -> int:
    """Print a preset or scenario file, every key resolved, as TOML that loads back to it."""
    print(dump_scenario(load_scenario(scenario)), end="")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    """Validate everything (the scenario, then the output location), simulate, then write the
    output directory in one move."""
    values = group_overrides(args.sets)
    for flag in ("observer", "seed"):
        _one_way(values, flag, getattr(args, flag))
    for key, given in values.items():
        other = [v for v in given if _differ(v, given[0])]
        if other:
            raise ScenarioError(f"{key} = {_shown(other[0])}: given before as {_shown(given[0])} "
                                "(--set twice); give the key once")
    sc = load_scenario(args.scenario, {k: v[0] for k, v in values.items()})
    engine = choose(sc, args.engine)  # before the output exists: a refusal writes nothing
    from ._progress import RunProgress

    with prepare_output(args.out, args.force, "run", _command_line(args)) as output:
        line = RunProgress(sc.duration)  # on a terminal, once the run has taken 2 s
        try:
            traj = simulate(sc, engine=engine.name, progress=line if line.enabled else None)
        finally:
            line.finish()
        metrics = compute_metrics(traj)
        _write_atomically(output, traj, dump_scenario(sc), metrics, args.plot)
    _summary(sc.name, traj, metrics, output.path)
    print(f"teleobs: engine {traj.engine}", file=sys.stderr, flush=True)
    return 0


def _one_way(values: dict[str, list[Any]], key: str, flag: Any) -> None:
    """Fold ``--KEY flag`` into the ``--set`` values; refuse the two ways with two values."""
    if flag is None:
        return
    other = [v for v in values.get(key, []) if _differ(v, flag)]
    if other:
        raise ScenarioError(f"{key} = {_shown(other[0])} (--set) and {_shown(flag)} (--{key}): "
                            "two values for one key; give it once")
    values[key] = [flag]


def _shown(value: Any) -> str:
    return repr(value) if isinstance(value, str) else json.dumps(value)


def _differ(a: Any, b: Any) -> bool:
    return a != b and _shown(a) != _shown(b)  # NaN twice is one value


def cmd_plot(args: argparse.Namespace) -> int:
    """Draw a run's figures (`report.runplot.FIGURES`) into ``--out`` in one move."""
    from .report.rundir import check_out_of_run, load_run
    from .report.runplot import plot_run
    from .report.style import FORMATS

    traj = load_run(args.run_dir)
    out = args.out if args.out is not None else str(Path(args.run_dir) / "plots")
    check_out_of_run(args.run_dir, out)
    with prepare_output(out, args.force, "plot", _command_line(args)) as output:
        with output.writing() as tmp:
            written = plot_run(traj, tmp)
    names = sorted({p.stem for p in written})
    print(f"wrote {output.path}/{{{','.join(names)}}}." + " and .".join(FORMATS))
    return 0


def _command_line(args: argparse.Namespace) -> str:
    """The command, rebuilt from its parsed arguments, for the marker of what it writes."""
    parts = ["teleobs", args.command]
    if getattr(args, "scenario", None) is not None:
        parts.append(args.scenario)
    for name, value in vars(args).items():
        if name in ("command", "scenario") or value is None or value is False:
            continue
        flag = "--set" if name == "sets" else f"--{name}"
        if value is True:
            parts.append(flag)
        elif isinstance(value, list):
            parts += [a for v in value for a in (flag, str(v))]
        else:
            parts += [flag, str(value)]
    return shlex.join(parts)


def _plot_into(d: Path, traj: Trajectory, out: Path) -> None:
    """`run --plot`: the figures into ``d``; a figure that fails costs the figures, not the
    run (one line says how to draw them again)."""
    import shutil

    from .report.runplot import plot_run

    d.mkdir()
    again = shlex.join(["teleobs", "plot", str(out)])
    try:
        plot_run(traj, d)
        # so that `teleobs plot OUT --force` may replace them
        write_marker(d, "plot", again, manifest=True)
    except Exception as exc:  # noqa: BLE001 - any drawing error: keep the run
        shutil.rmtree(d, ignore_errors=True)
        print(f"teleobs: warning: the figures failed ({type(exc).__name__}: "
              f"{str(exc).splitlines()[0] if str(exc) else ''}); the run is saved; draw them "
              f"with `{again}`", file=sys.stderr)


def _write_atomically(output: Output, traj: Trajectory, scenario_toml: str,
                      metrics: dict[str, Any], plot: bool = False) -> None:
    with output.writing() as tmp:
        if plot:
            _plot_into(tmp / "plots", traj, output.path)
        traj.save(tmp / "trajectory.npz")
        if traj.packets:
            (tmp / "packets.csv").write_text(traj.packets_csv(), encoding="utf-8")
        (tmp / "scenario.toml").write_text(scenario_toml, encoding="utf-8")
        (tmp / "metrics.json").write_text(
            json.dumps(finite_or_none(metrics), indent=2, allow_nan=False) + "\n",
            encoding="utf-8")


def _fmt(values: list[float | None], scale: float = 1.0) -> str:
    return "(" + ", ".join("-" if v is None else f"{v * scale:.4g}" for v in values) + ")"


def _summary(name: str, traj: Trajectory, m: dict[str, Any], out: Path) -> None:
    status = m["status"]
    if m["t_diverged"] is not None:
        status += f" at t = {m['t_diverged']:.4g} s"
    if m["reason"]:
        status += f": {m['reason']}"
    print(f"{name} with {traj.observer}, seed {traj.seed}: {status}")
    print("RMS over the second half, per axis:")
    print(f"  force tracking  f_h - f_e^   {_fmt(m['force_tracking_rms']['second_half'])} N")
    print(f"  estimation      f_h - f_h^   {_fmt(m['f_h_estimation_rms']['second_half'])} N")
    print(f"  estimation      f_e - f_e^   {_fmt(m['f_e_estimation_rms']['second_half'])} N")
    print(f"  position        Z_m - Z_s    "
          f"{_fmt(m['position_tracking_rms']['second_half'], 1e3)} mm")
    if OBSERVERS[traj.observer].estimates_theta:
        print(f"final theta^: master {_fmt(m['final_theta_m_hat'] or [])}, "
              f"slave {_fmt(m['final_theta_s_hat'] or [])}")
    else:
        print(f"final theta^: – ({traj.observer} does not estimate theta; its model uses "
              f"{_fmt(m['final_theta_m_hat'] or [])})")
    sm = m["samples"]
    print(f"samples missing / rejected: master {sm['master']['missing']} / "
          f"{sm['master']['rejected']}, slave {sm['slave']['missing']} / "
          f"{sm['slave']['rejected']}")
    if m["covariance"]:
        c = m["covariance"]
        print(f"covariance P: smallest eigenvalue {_fmt(c['min_eigenvalue'])}, largest "
              f"condition number {_fmt(c['max_condition'])} (master, slave)")
    plots = ", plots/" if (out / "plots").is_dir() else ""
    packets = ", packets.csv" if traj.packets else ""
    print(f"wrote {out}/trajectory.npz, scenario.toml, metrics.json{packets}{plots}")


def cmd_sweep(args: argparse.Namespace) -> int:
    """Seeds × grid of one scenario into ``--out``."""
    from .batch import sweep
    from .batch.sweep import SweepError

    values = group_overrides(args.sets)
    if args.observer is not None and len(values.get("observer", [args.observer])) > 1:
        return _fail(f"--observer {args.observer}: with --set observer given too; a grid over "
                     "observers is --set observer=A --set observer=B alone")
    _one_way(values, "observer", args.observer)
    fixed = {k: v[0] for k, v in values.items() if len(v) == 1}
    grid = {k: v for k, v in values.items() if len(v) > 1}
    try:
        result = sweep(args.scenario, args.seeds, args.out, fixed, grid, args.jobs,
                       args.engine, args.force, resume=args.resume,
                       command=_command_line(args), cluster=args.cluster)
    except SweepError as exc:
        return _fail(str(exc))
    resumed = f", {result['resumed']} kept from the interrupted sweep" if result["resumed"] else ""
    points = f"{result['points']} grid point{'' if result['points'] == 1 else 's'}"
    runs = f"{result['runs']} run{'' if result['runs'] == 1 else 's'}"
    seeds = f"{args.seeds} seed{'' if args.seeds == 1 else 's'}"
    print(f"{runs} ({points} × {seeds}) in {result['seconds']:.1f} s"
          f"{resumed}")
    print(result["summary_md"], end="")
    print(f"wrote {args.out}/runs.csv, summary.csv, summary.md, sweep.json")
    return 0


def cmd_reproduce(args: argparse.Namespace) -> int:
    """Re-create the paper's study into ``--out``."""
    from .batch.sweep import SweepError
    from .report.reproduce import reproduce

    start = time.monotonic()
    try:
        result = reproduce(args.out, seeds=args.seeds, jobs=args.jobs, duration=args.duration,
                           force=args.force, engine=args.engine,
                           command=_command_line(args), cluster=args.cluster)
    except SweepError as exc:
        return _fail(str(exc))
    print(f"{result['passed']} of {len(result['claims'])} claims pass (runs "
          f"{result['seconds']:.0f} s, everything with the figures "
          f"{time.monotonic() - start:.0f} s):")
    for c in result["claims"]:
        print(f"  {c['id']} {'pass' if c['passed'] else 'FAIL'}  {c['case']}: {c['claim']}")
    print(f"wrote {args.out}/report.html, claims.md, metrics.md, discretisation.md, figures")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    """The observers' comparison into ``--out``."""
    from .compare import compare

    observers = None
    if args.observers is not None:
        observers = [o.strip() for o in args.observers.split(",") if o.strip()]
        for o in observers:
            if o not in OBSERVERS:
                return _fail(f"--observers: {o!r} is not an observer "
                             f"({', '.join(OBSERVERS)})")
        if not observers:
            return _fail(f"--observers = {args.observers!r}: names no observer")
    try:
        from .compare import study

        study.plan(args.seeds, observers, args.quick)
    except ValueError as exc:
        return _fail(str(exc))
    result = compare(args.out, seeds=args.seeds, jobs=args.jobs, observers=observers,
                     quick=args.quick, force=args.force, command=_command_line(args))
    for c in result["calibrations"]:
        state = "matched" if c["matched"] else f"NOT matched: {c['reason']}"
        print(f"  {c['observer']:9s} {c['preset']:14s} {c['side']:6s} factor "
              f"{c['scale']:.4g}: t50 {c['t50_ms']:.2f} ms ({state})")
    v = result["verdict"]
    if observers is not None and "eaob" not in observers:
        print("the EAOB was not among the observers: no verdict")
    else:
        print(f"at matched delay the EAOB wins {len(v['wins'])}, loses {len(v['losses'])}, "
              f"ties {len(v['ties'])} (compare.md says where)")
    print(f"{result['seconds']:.0f} s")
    print(f"wrote {args.out}/compare.html, compare.md, compare.csv, calibration.csv"
          + (", front.csv, front.png" if result["front"] else ""))
    return 0


def cmd_animate(args: argparse.Namespace) -> int:
    """Animate the run in ``RUN_DIR`` into ``--out`` (default ``RUN_DIR/animation``): every
    check (the run, the request, the place) first, then the directory in one move."""
    from ._progress import ProgressBar
    from .report import animate as anim
    from .report.rundir import check_out_of_run, load_run

    formats = (args.format, "html")
    out = args.out if args.out is not None else str(Path(args.run_dir) / "animation")
    try:
        traj = load_run(args.run_dir)
        anim.check_request(formats, args.speed, args.fps, float(traj.t[-1]))
    except (RunDirError, anim.AnimationError, anim.VideoUnavailable) as exc:
        return _fail(str(exc))
    t_last = float(traj.t[-1])
    if args.still is not None and not 0.0 <= args.still <= t_last:
        return _fail(f"--still = {args.still:g}: not within the run, 0 … {t_last:g} s")
    check_out_of_run(args.run_dir, out)
    command = _command_line(argparse.Namespace(**{**vars(args), "scenario": args.run_dir,
                                                  "run_dir": None}))
    try:
        with prepare_output(out, args.force, "animation", command) as output, \
                output.writing() as tmp:
            anim.animate(traj, tmp, formats, args.speed, args.fps, ProgressBar("animate"),
                         args.still)
    except anim.AnimationError as exc:
        return _fail(str(exc))
    n = anim.frame_count(float(traj.t[-1]), args.speed, args.fps)
    still = f", {anim.STILL}" if args.still is not None else ""
    print(f"wrote {output.path}/{anim.FILES[args.format]}, {anim.FILES['html']}{still} ({n} "
          f"frame{'' if n == 1 else 's'} at {args.fps} per second, {args.speed:g}× real time)")
    if n < 10:  # e.g. a run that diverged within 50 ms
        print(f"teleobs: note: {t_last:g} s of run make only {n} frame{'' if n == 1 else 's'}; "
              f"a slower --speed (e.g. {max(t_last * args.fps / 50, 1e-4):.2g}) shows more",
              file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``teleobs`` console script (also callable in-process).

    SIGTERM is handled like Ctrl-C, once (`_signals.install`): temporary outputs are removed on
    the way out and the exit code is 130.
    """
    try:
        restore = _signals.install()
    except ValueError:  # not the main thread: leave signals alone
        return _parse_and_dispatch(argv)
    try:
        return _parse_and_dispatch(argv)
    except KeyboardInterrupt:  # before the command started
        print("teleobs: interrupted; nothing was written", file=sys.stderr)
        return 130
    except Exception as exc:  # an error caused by an interruption (see `_interrupted`)
        if not _interrupted(exc):
            raise
        print("teleobs: interrupted; nothing was written", file=sys.stderr)
        return 130
    finally:
        restore()


def _interrupted(exc: BaseException) -> bool:
    """An error raised because an interruption landed inside code that wraps what it catches:
    an import (a C extension's initialisation fails with ImportError) or numba's compiler (its
    own error), the KeyboardInterrupt as its cause or context."""
    seen: BaseException | None = exc
    while seen is not None:
        if isinstance(seen, KeyboardInterrupt):
            return True
        seen = seen.__cause__ or seen.__context__
    return False


def _parse_and_dispatch(argv: list[str] | None) -> int:
    try:
        args = _parser().parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a one-line usage error
        return exc.code if isinstance(exc.code, int) else 2
    return _dispatch(args)


def _dispatch(args: argparse.Namespace) -> int:
    try:
        with guarded_stdout():
            return _command(args)
    except (ScenarioError, OutputError, EngineError, RunDirError) as exc:
        return _fail(str(exc))
    except Interrupted as exc:
        print(f"teleobs: {exc}", file=sys.stderr)
        return 130
    except KeyboardInterrupt:
        print("teleobs: interrupted; nothing was written", file=sys.stderr)
        return 130
    except StdoutError as exc:
        # e.g. `> /dev/full`; whatever the command wrote to files is in place
        print(f"teleobs: error: standard output: cannot write: {exc}", file=sys.stderr)
        silence_stdout()
        return 1
    except BrokenPipeError:
        # the reader (e.g. `| head`) went away: no traceback, and none at interpreter exit
        silence_stdout()
        return 1
    except Exception as exc:  # a bug, unless an interruption caused it (`_interrupted`)
        code = _batch_error(exc)
        if code is not None:
            return code
        if not _interrupted(exc):
            raise
        print("teleobs: interrupted; nothing was written", file=sys.stderr)
        return 130


def _batch_error(exc: Exception) -> int | None:
    """The exit code of an error of many runs (a cluster's, runs that failed), else None.
    Looked up only once a command has imported `teleobs.batch` (it costs scipy.stats, which
    ``teleobs run`` does without)."""
    if "teleobs.batch.cluster" not in sys.modules:
        return None
    from .batch.cluster import ClusterError, ClusterLost
    from .batch.jobs import RunsFailed

    if isinstance(exc, ClusterError):
        return _fail(str(exc))
    if isinstance(exc, RunsFailed | ClusterLost):  # not the 2 of bad input
        print(f"teleobs: error: {exc}", file=sys.stderr)
        return 1
    return None


def _command(args: argparse.Namespace) -> int:
    if args.command == "list":
        return cmd_list()
    if args.command == "keys":
        return cmd_keys(args.pattern, args.markdown)
    if args.command == "show":
        return cmd_show(args.scenario)
    if args.command == "reproduce":
        return cmd_reproduce(args)
    if args.command == "plot":
        return cmd_plot(args)
    if args.command == "sweep":
        return cmd_sweep(args)
    if args.command == "animate":
        return cmd_animate(args)
    if args.command == "compare":
        return cmd_compare(args)
    if args.command == "bench":
        from .bench import main as bench_main

        return bench_main(args.json, args.quick)
    return cmd_run(args)


if __name__ == "__main__":  # python -m teleobs.cli: as the console script
    from teleobs.__main__ import main as entry

    sys.exit(entry())
