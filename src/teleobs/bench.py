"""``teleobs bench``: the hot path's speed, measured against a peer in the same run.

Every figure is a median over repetitions after a warm-up; nothing here is asserted, the
numbers are reported. The 8-state model is the EAOB of ``paper/both`` (slave side).

- ``eaob_step_us``: one EAOB predict+correct, the compiled driver of both engines on the
  closed-form arm (`observers.eaob_kernels.eaob_step_closed_form`) called from Python,
  continuous–discrete form as in the presets.
- ``eaob_sqrt_step_us``: the same step in square-root form (`eaob.form = "sqrt"`,
  `observers.eaob_kernels.eaob_step_sqrt_closed_form`: the factor carried, the array update),
  and ``sqrt_vs_eaob`` its ratio to ``eaob_step_us``.
- ``ukf_step_us``: one step of the unscented EAOB (``eaob-ukf``: 17 sigma points each
  integrated over the sample, their moments, the unscented update; compiled,
  `observers.ukf_kernels.ukf_step`) on the same arm, and ``ukf_vs_eaob`` its ratio.
- ``eso_step_us``: one ESO step (`observers.eso`: integrate and estimate, S = 1, compiled,
  the drivers of both engines) on the same arm, and ``eso_vs_eaob`` its ratio to
  ``eaob_step_us``.
- ``momentum_step_us``: one momentum-observer step (`observers.momentum`: differenced
  velocity, filter, estimate; order 1, exact, compiled) on the same arm, and
  ``momentum_vs_eaob`` its ratio to ``eaob_step_us``.
- ``sta_step_us``: one super-twisting step (`observers.sta`: ten Euler steps, the torque and
  the estimate; compiled) on the same arm, and ``sta_vs_eaob`` its ratio to ``eaob_step_us``.
- ``filterpy_ekf_step_us``: filterpy's ``ExtendedKalmanFilter`` doing that step with the same
  model (the readable drift integrated by RK4 for the mean, its exact Jacobian for
  ``P = Φ P Φᵀ + Q Ts``, ``Φ = I + F Ts``), and ``eaob_vs_filterpy`` the ratio.
- ``closed_loop_step_us``: one whole sample (2 observers, 2 controllers, 2 plants, record) of
  ``paper/both`` with the EAOB, and ``realtime_factor``, simulated seconds per wall second.
- ``closed_loop_step_us_channel``: the same sample with the ``intercontinental`` channel and
  ``tdpa`` (the network's schedule, computed before the loop, included), and
  ``channel_vs_ideal`` its ratio to ``closed_loop_step_us``.
- ``observer_step_p50_us`` … ``_max_us``: the latency distribution of 100,000 observer steps,
  each timed alone, as a real-time loop would see it.
- ``sweep_runs_per_s``: throughput of ``teleobs sweep`` over all cores.
- ``eaob_step_us_panda``: one EAOB step of the 7-joint Panda of ``panda/payload`` (17 states,
  Pinocchio dynamics; the driver's Python twin with the filter kernels compiled, as every
  engine runs it); its peer ``eaob_step_us_panda_dense``, the same step by the dense numpy EKF
  of `observers.ekf` (the tests' oracle), and ``panda_dense_vs_kernels`` the ratio.
"""

from __future__ import annotations

import json
import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from ._files import OutputFile
from ._jit import njit
from ._types import as_matrix
from .observers import ExtendedActiveObserver
from .observers.eaob_kernels import CD_EKF, eaob_step_closed_form, eaob_step_sqrt_closed_form
from .observers.eso import eso_estimate, eso_step, eso_work
from .observers.momentum import momentum_step, momentum_work, velocity_difference
from .observers.sta import sta_step, sta_torque, sta_work
from .observers.ukf_kernels import ukf_step, ukf_work
from .scenarios import load_scenario
from .simulation import simulate
from .simulation.build import build_model, build_observer

PRESET = "paper/both"


def _eaob_call(sc: Any, sqrt: bool = False) -> Any:
    """A call of the compiled EAOB step on the slave of ``sc``, in place on its own state
    (``sqrt``: the square-root form's, on the factor of the same prior)."""
    e = sc.eaob.slave
    Q, R = as_matrix(e.Q), as_matrix(e.R)
    geo = build_model(sc).params  # the observer's own (read-only) array: one signature
    x = np.array([0.6, 0.3, 0.1, -0.1, 1.9, 2.0, 1.2, 2.4])
    P = as_matrix(e.P0)
    tau, y = np.array([1.0, -0.5]), np.array([0.6001, 0.2999])
    R_d, R_inv = R / sc.dt, np.linalg.inv(R)
    dt, sub = sc.dt, sc.eaob.substeps
    hi = np.full(len(sc.robot.theta), np.inf)  # no bound on θ̂ (the paper's)
    if sqrt:
        obs: Any = build_observer(load_scenario(PRESET, {"eaob.form": "sqrt"}),
                                  build_model(sc), "slave")
        S, B, Rh = np.linalg.cholesky(P), obs.B, obs.Rh

        def call_sqrt() -> int:
            return eaob_step_sqrt_closed_form(geo, x, S, dt, tau, y, -1.0, 1, Q, B, Rh, R_d,
                                              R_inv, CD_EKF, sub, np.inf, -hi, hi)

        call_sqrt()
        return call_sqrt

    def call() -> int:
        return eaob_step_closed_form(geo, x, P, dt, tau, y, -1.0, 1, Q, R_d, R_inv, CD_EKF,
                                     sub, np.inf, -hi, hi)

    call()  # compile, or load from the cache
    return call


def _median_us(fn: Any, calls: int, batches: int) -> float:
    per = []
    for _ in range(batches):
        t0 = time.perf_counter()
        for _ in range(calls):
            fn()
        per.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(per)


def bench_ukf(calls: int, batches: int) -> float:
    """Median µs of one compiled unscented-EAOB step (the slave of ``paper/both``)."""
    sc = load_scenario(PRESET, {"observer": "eaob-ukf"})
    obs: Any = build_observer(sc, build_model(sc), "slave")
    st = obs.init(np.array([0.6, 0.3]), np.array([0.1, -0.1]))
    z, P = st.z.copy(), st.P.copy()
    tau, y = np.array([1.0, -0.5]), np.array([0.6001, 0.2999])
    args = (obs.model.params, z, P, sc.dt, tau, y, -1.0, obs.n, obs.m, obs.p, obs.logmask,
            obs.Qd, obs.before, obs.R_d, obs.Wm, obs.Wc, obs.gamma, sc.eaob.substeps, np.inf)
    work = ukf_work(obs.n, obs.p, obs.nx)

    def call() -> int:
        return ukf_step(*args, work)

    call()
    return _median_us(call, calls, batches)


def bench_eaob(sc: Any, calls: int, batches: int, sqrt: bool = False) -> float:
    """Median µs of one compiled EAOB step (``sqrt``: in square-root form)."""
    return _median_us(_eaob_call(sc, sqrt), calls, batches)


@njit
def _eso_closed_form(geo, z, dt, tau, y0, y, L, theta, substeps, threshold, damping, work, f,
                     a):
    """One ESO step as the compiled loop makes it, on the closed-form arm (S = 1, slave)."""
    eso_step(geo, z, dt, tau, y0, y, L, theta, 1, substeps, work, 2)
    eso_estimate(geo, z, tau, theta, -1.0, threshold, damping, work, f, a, 2, 2)


def bench_eso(calls: int, batches: int) -> float:
    """Median µs of one compiled ESO step (`eso_step` + `eso_estimate`) on the slave of
    `PRESET` with ``observer = "eso"``."""
    sc = load_scenario(PRESET, {"observer": "eso"})
    obs: Any = build_observer(sc, build_model(sc), "slave")
    st = obs.settings
    geo = build_model(sc).params
    z = np.array([0.6, 0.3, 0.1, -0.1, 1.2, 2.4])
    tau, y0, y = np.array([1.0, -0.5]), np.array([0.6, 0.3]), np.array([0.6001, 0.2999])
    L, theta = np.ascontiguousarray(st.L), np.ascontiguousarray(st.theta)
    work, f, a = eso_work(2, 2, 1), np.empty(2), np.empty(2)

    def call() -> None:
        _eso_closed_form(geo, z, sc.dt, tau, y0, y, L, theta, st.substeps,
                         st.singular_threshold, st.damping, work, f, a)

    call()  # compile, or load from the cache
    return _median_us(call, calls, batches)


@njit
def _momentum_closed_form(geo, r, pd, qv, h, acc, y, K, theta, cutoff, threshold, damping,
                          work, z, f, a):
    """One momentum step as the compiled loop makes it (differenced velocity, order 1, exact,
    slave)."""
    velocity_difference(qv, y, h, cutoff, 2)
    momentum_step(geo, r, pd, h, acc, qv[:2], qv[2:], K, theta, 1, True, work, 2)
    z[:4], z[4:] = qv, r[:2]
    eso_estimate(geo, z, acc, theta, -1.0, threshold, damping, work[3], f, a, 2, 2)


def bench_momentum(calls: int, batches: int) -> float:
    """Median µs of one compiled momentum-observer step on the slave of `PRESET` with
    ``observer = "momentum"``."""
    sc = load_scenario(PRESET, {"observer": "momentum"})
    obs: Any = build_observer(sc, build_model(sc), "slave")
    st = obs.settings
    geo = build_model(sc).params
    r, pd = np.array([0.1, -0.1, 0.0, 0.0]), np.array([0.2, 0.1, 0.3, -0.2])
    qv, y = np.array([0.6, 0.3, 0.1, -0.1]), np.array([0.6001, 0.2999])
    acc, z = np.array([1e-3, -5e-4]), np.empty(6)
    K, theta = np.ascontiguousarray(st.K), np.ascontiguousarray(st.theta)
    work, f, a = momentum_work(2, 2), np.empty(2), np.empty(2)

    def call() -> None:
        _momentum_closed_form(geo, r, pd, qv, sc.dt, acc, y, K, theta, st.velocity_cutoff,
                              st.singular_threshold, st.damping, work, z, f, a)

    call()  # compile, or load from the cache
    return _median_us(call, calls, batches)


@njit
def _sta_closed_form(geo, x, dt, tau, y0, y, alpha, lam, cutoff, theta, substeps, threshold,
                     damping, work, f, a):
    """One super-twisting step as the compiled loop makes it (slave)."""
    sta_step(geo, x, dt, tau, y0, y, alpha, lam, cutoff, theta, substeps, work, 2)
    sta_torque(geo, x, y, theta, work, work[3], 2)
    eso_estimate(geo, work[3], tau, theta, -1.0, threshold, damping, work[4], f, a, 2, 2)


def bench_sta(calls: int, batches: int) -> float:
    """Median µs of one compiled super-twisting step on the slave of `PRESET` with
    ``observer = "sta"``."""
    sc = load_scenario(PRESET, {"observer": "sta"})
    obs: Any = build_observer(sc, build_model(sc), "slave")
    st = obs.settings
    geo = build_model(sc).params
    x = np.array([0.6, 0.3, 0.1, -0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    tau, y0, y = np.array([1.0, -0.5]), np.array([0.6, 0.3]), np.array([0.6001, 0.2999])
    alpha, lam = np.ascontiguousarray(st.alpha), np.ascontiguousarray(st.lam)
    theta = np.ascontiguousarray(st.theta)
    work, f, a = sta_work(2, 2), np.empty(2), np.empty(2)

    def call() -> None:
        _sta_closed_form(geo, x, sc.dt, tau, y0, y, alpha, lam, st.cutoff, theta, st.substeps,
                         st.singular_threshold, st.damping, work, f, a)

    call()  # compile, or load from the cache
    return _median_us(call, calls, batches)


def bench_filterpy(sc: Any, calls: int, batches: int) -> float | None:
    """Median µs of filterpy's EKF doing the same step, or None without filterpy."""
    try:
        from filterpy.kalman import ExtendedKalmanFilter
    except ImportError:
        return None
    from .plant.integrators import integrate

    obs = build_observer(sc, build_model(sc), "slave")
    assert isinstance(obs, ExtendedActiveObserver)
    dt, tau = sc.dt, np.array([1.0, -0.5])
    e = sc.eaob.slave
    kf = ExtendedKalmanFilter(dim_x=8, dim_z=2)
    kf.x = np.array([0.6, 0.3, 0.1, -0.1, 1.9, 2.0, 1.2, 2.4])
    kf.P = as_matrix(e.P0)
    kf.R = as_matrix(e.R) / dt
    Qd = as_matrix(e.Q) * dt
    H = np.zeros((2, 8))
    H[0, 0] = H[1, 1] = 1.0

    def predict_x(u: Any = 0) -> None:
        kf.x = integrate(lambda t, x: obs.drift(x, tau), 0.0, kf.x, dt, sc.eaob.substeps)

    kf.predict_x = predict_x
    z = np.array([0.6001, 0.2999])

    def step() -> None:
        _, F = obs.drift_and_jacobian(kf.x, tau)
        kf.F = np.eye(8) + F * dt
        kf.Q = Qd
        kf.predict()
        kf.update(z, lambda x: H, lambda x: H @ x)

    step()
    return _median_us(step, max(1, calls // 20), batches)


#: the channel of ``closed_loop_step_us_channel``
CHANNEL = {"channel.profile": "intercontinental", "channel.method": "tdpa"}


def bench_closed_loop(repeats: int, duration: float,
                      changes: dict[str, Any] | None = None) -> tuple[float, float]:
    """Median µs per closed-loop sample of ``paper/both`` (with ``changes``) and the real-time
    factor."""
    sc = load_scenario(PRESET, {"duration": duration, **(changes or {})})
    simulate(load_scenario(PRESET, {"duration": 0.01}))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        traj = simulate(sc)
        times.append(time.perf_counter() - t0)
    wall = statistics.median(times)
    return wall / traj.n_steps * 1e6, sc.duration / wall


def bench_panda(calls: int, batches: int, dense: bool = False) -> float:
    """Median µs of one EAOB step of the 7-joint Panda (``panda/payload``, slave side):
    `ExtendedActiveObserver.step` (Pinocchio from Python, the filter kernels compiled), or
    (``dense``) the same continuous–discrete step by the dense numpy EKF of `observers.ekf`."""
    from .observers import Measurement, ekf

    sc = load_scenario("panda/payload")
    model = build_model(sc)
    obs: Any = build_observer(sc, model, "slave")
    q0 = np.array(sc.robot.q0)
    state = obs.init(q0, np.zeros(q0.size))
    meas = Measurement(sc.dt, q0 + 1e-4, model.gravity(q0, np.array([1.5])))
    st = obs.settings
    H = np.hstack((np.eye(obs.n), np.zeros((obs.n, obs.nx - obs.n))))

    def dense_step() -> None:
        x, P = ekf.propagate(state.x, state.P, lambda xx: obs.drift_and_jacobian(xx, meas.tau),
                             obs.Q, sc.dt, st.substeps)
        ekf.correct(x, P, meas.q, H, obs.R_d)

    step = dense_step if dense else (lambda: obs.step(state, meas))
    step()
    return _median_us(step, calls, batches)


def bench_latency(sc: Any, calls: int) -> dict[str, float]:
    """Percentiles of single, individually timed compiled EAOB steps."""
    call = _eaob_call(sc)
    lat = np.empty(calls)
    clock = time.perf_counter_ns
    for i in range(calls):
        t0 = clock()
        call()
        lat[i] = clock() - t0
    lat /= 1e3
    return {"observer_step_p50_us": float(np.percentile(lat, 50)),
            "observer_step_p99_us": float(np.percentile(lat, 99)),
            "observer_step_p999_us": float(np.percentile(lat, 99.9)),
            "observer_step_max_us": float(lat.max())}


def bench_sweep(seeds: int, duration: float) -> float:
    """Runs per second of a sweep of ``paper/both`` over all cores."""
    from .batch import sweep

    with tempfile.TemporaryDirectory() as d:
        result = sweep(PRESET, seeds, Path(d) / "s", {"duration": duration}, quiet=True)
    return result["runs"] / result["seconds"]


def run(quick: bool = False) -> dict[str, Any]:
    """Every figure of the module docstring (``quick``: fewer repetitions, for tests)."""
    sc = load_scenario(PRESET)
    calls, batches = (200, 3) if quick else (2000, 15)
    out: dict[str, Any] = {"eaob_step_us": bench_eaob(sc, calls, batches)}
    out["eaob_sqrt_step_us"] = bench_eaob(sc, calls, batches, sqrt=True)
    out["sqrt_vs_eaob"] = out["eaob_sqrt_step_us"] / out["eaob_step_us"]
    out["ukf_step_us"] = bench_ukf(calls, batches)
    out["ukf_vs_eaob"] = out["ukf_step_us"] / out["eaob_step_us"]
    out["eso_step_us"] = bench_eso(calls, batches)
    out["eso_vs_eaob"] = out["eso_step_us"] / out["eaob_step_us"]
    out["momentum_step_us"] = bench_momentum(calls, batches)
    out["momentum_vs_eaob"] = out["momentum_step_us"] / out["eaob_step_us"]
    out["sta_step_us"] = bench_sta(calls, batches)
    out["sta_vs_eaob"] = out["sta_step_us"] / out["eaob_step_us"]
    fp = bench_filterpy(sc, calls, batches)
    out["filterpy_ekf_step_us"] = fp
    out["eaob_vs_filterpy"] = None if fp is None else fp / out["eaob_step_us"]
    out["closed_loop_step_us"], out["realtime_factor"] = bench_closed_loop(
        1 if quick else 5, 1.0 if quick else 10.0)
    out["closed_loop_step_us_channel"], _ = bench_closed_loop(1 if quick else 5,
                                                              1.0 if quick else 10.0, CHANNEL)
    out["channel_vs_ideal"] = out["closed_loop_step_us_channel"] / out["closed_loop_step_us"]
    out.update(bench_latency(sc, 2000 if quick else 100_000))
    panda = (20, 3) if quick else (200, 9)
    out["eaob_step_us_panda"] = bench_panda(*panda)
    out["eaob_step_us_panda_dense"] = bench_panda(*panda, dense=True)
    out["panda_dense_vs_kernels"] = out["eaob_step_us_panda_dense"] / out["eaob_step_us_panda"]
    out["sweep_runs_per_s"] = bench_sweep(4 if quick else 40, 1.0 if quick else 10.0)
    out["cores"] = os.cpu_count()
    return out


def table(results: dict[str, Any]) -> str:
    """The terminal table."""
    rows = [(k, "n/a (pip install -e '.[bench]')" if v is None else
             (f"{v:.3g}" if isinstance(v, float) else str(v))) for k, v in results.items()]
    w = max(len(k) for k, _ in rows)
    return "\n".join(f"{k:<{w}}  {v}" for k, v in rows)


def _is_bench_result(path: Path) -> bool:
    """Whether ``path`` holds figures an earlier ``teleobs bench --json`` wrote (so that
    writing it again replaces nothing of the user's)."""
    try:
        if path.stat().st_size > 1 << 20:
            return False
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and "eaob_step_us" in data


def main(json_path: str | Path | None = None, quick: bool = False) -> int:
    """Measure, print the table, optionally write the JSON (its path is checked, and a
    temporary file made beside it, before anything is measured)."""
    target = None
    if json_path is not None:
        target = OutputFile(json_path, "--json", _is_bench_result, "an earlier bench result")
    try:
        results = run(quick)
        print(table(results))
        if target is not None:
            target.commit(json.dumps(results, indent=2) + "\n")
    finally:
        if target is not None:
            target.discard()
    return 0


__all__ = ["main", "run", "table"]
