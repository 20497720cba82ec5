"""Property-based tests (hypothesis): scenario validation over valid and invalid values, and
the observer step over random states, covariances and samples."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from teleobs.model import Planar2R
from teleobs.observers import (
    DISCRETISATIONS,
    EaobSettings,
    ExtendedActiveObserver,
    Measurement,
    NicosiaObserver,
    NicosiaSettings,
)
from teleobs.observers.ekf_kernels import covariance_ok
from teleobs.scenarios import ScenarioError, dump_scenario, load_scenario, scenario_from_dict
from teleobs.scenarios.config import Scenario, dimensions  # noqa: F401

SETTINGS = settings(max_examples=60, deadline=None,
                    suppress_health_check=[HealthCheck.too_slow])


def _fields(cls=Scenario, prefix=""):
    out = {}
    inst = cls()
    for f in dataclasses.fields(cls):
        default = getattr(inst, f.name)
        if dataclasses.is_dataclass(default):
            out.update(_fields(type(default), f"{prefix}{f.name}."))
        else:
            out[prefix + f.name] = f.metadata
    return out


FIELDS = _fields()
SIZES = dimensions(2, 2, 2, 2)  # the paper's arm
NUMERIC = [k for k, m in FIELDS.items() if m["check"] not in ("text", "choice", "axes")]

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


def valid_value(meta):
    """A strategy of values the field accepts."""
    check, length = meta["check"], meta["length"]
    if check == "choice":
        return st.sampled_from(meta["choices"])
    if check == "text":
        return st.text(max_size=20)
    if check in ("int>0", "int>=0"):
        return st.integers(1 if check == "int>0" else 0, 1000)
    if check == "delay":  # one for both directions, or [forward, backward]
        return st.one_of(st.floats(0.0, 1.0), st.lists(st.floats(0.0, 1.0), min_size=2,
                                                       max_size=2))
    if check == "qref":  # "start", or a vector as "any"
        return st.one_of(st.just("start"), valid_value({**meta, "check": "any"}))
    if check == "path":  # waypoints [t, x, y], times increasing
        times = st.lists(st.floats(0.0, 100.0), max_size=5, unique=True).map(sorted)
        return times.flatmap(lambda ts: st.tuples(*[
            st.tuples(st.just(t), st.floats(-3, 3), st.floats(-3, 3)).map(list)
            for t in ts]).map(list))
    scalar = {"positive": st.floats(1e-6, 1e6), "nonneg": st.floats(0.0, 1e6),
              "probability": st.floats(0.0, 0.999), "gate": st.floats(1e-6, 1.0),
              "psd": st.floats(0.0, 1e3), "pd": st.floats(1e-9, 1e3),
              "theta": st.floats(1e-3, 1e3), "any": st.floats(-1e3, 1e3)}[check]
    if length is None:
        return scalar
    size = SIZES[length.rstrip("?")]
    full = st.lists(scalar, min_size=size, max_size=size)
    return st.one_of(full, st.just([])) if length.endswith("?") else full


def invalid_value(meta):
    """A strategy of values the field must reject."""
    check, length = meta["check"], meta["length"]
    bad_scalar = {"positive": st.floats(max_value=0.0), "nonneg": st.floats(max_value=-1e-12),
                  "probability": st.one_of(st.floats(min_value=1.0), st.floats(max_value=-1e-9)),
                  "gate": st.one_of(st.floats(max_value=0.0), st.floats(min_value=1.0 + 1e-9)),
                  "psd": st.floats(max_value=-1e-12), "pd": st.floats(max_value=0.0),
                  "theta": st.floats(max_value=-1e-12),
                  "any": st.nothing()}.get(check, st.nothing())
    always = st.one_of(st.just(math.nan), st.just(math.inf), st.text(min_size=1, max_size=5),
                       st.booleans())
    if check == "choice":
        return st.one_of(st.text(max_size=8).filter(lambda s: s not in meta["choices"]),
                         st.integers())
    if check == "text":
        return st.one_of(st.integers(), st.floats(), st.booleans())
    if check in ("int>0", "int>=0"):
        return st.one_of(st.integers(max_value=0 if check == "int>0" else -1),
                         st.floats(), st.text(min_size=1, max_size=5))
    if check == "axes":
        return st.one_of(st.just([3]), st.just([0, 0]), st.just([]), st.text(max_size=3))
    if check == "delay":
        return st.one_of(st.floats(max_value=-1e-12), st.just([0.1, 0.2, 0.3]), st.just([]),
                         st.just([0.1, math.nan]), always)
    if check == "qref":
        return st.one_of(st.just("begin"), st.just([0.0]), st.just([0.0, math.nan]),
                         st.just([0.0, 1.0, 2.0]), st.booleans())
    if check == "path":
        return st.one_of(st.just([[0.0, 1.0]]), st.just([[1.0, 0.0, 0.0], [0.5, 0.0, 0.0]]),
                         st.just([[-1.0, 0.0, 0.0]]), st.just([[0.0, math.nan, 0.0]]),
                         st.just([1.0, 2.0]), always)
    if length is None:
        return st.one_of(bad_scalar, always)
    n = SIZES[length.rstrip("?")]
    optional = length.endswith("?")
    wrong_len = st.lists(st.floats(0.1, 1.0), max_size=12).filter(
        lambda v: len(v) != n and not (optional and len(v) == 0))
    one_bad = st.tuples(st.integers(0, n - 1), st.one_of(bad_scalar, always)).map(
        lambda t: [t[1] if i == t[0] else 1.0 for i in range(n)])
    return st.one_of(wrong_len, one_bad, always)


@st.composite
def valid_changes(draw):
    keys = draw(st.lists(st.sampled_from(NUMERIC), min_size=1, max_size=6, unique=True))
    changes = {k: draw(valid_value(FIELDS[k])) for k in keys}
    if "model.theta_scale" in changes:  # the paper's arm needs θ̂ > 0
        changes["model.theta_scale"] = draw(st.floats(1e-3, 10.0))
    if changes.get("sensor.outlier_probability", 0) > 0:
        changes["sensor.noise_variance"] = 1e-5
    for key in ("robot.payload_offset", "environment.normal"):  # urdf or wall only
        changes.pop(key, None)
    if "limits.settle_window" in changes:  # must fit in the 1 s run
        changes["limits.settle_window"] = draw(st.floats(1e-3, 1.0))
    if "eaob.order" in changes:  # the active states there are
        changes["eaob.order"] = draw(st.sampled_from([1, 2, 3]))
    if "eso.order" in changes:  # the force chains there are
        changes["eso.order"] = draw(st.sampled_from([1, 2]))
    if "momentum.order" in changes:  # the filters there are
        changes["momentum.order"] = draw(st.sampled_from([1, 2]))
    if "channel.drift_correction" in changes:  # wave only, and at least a sample
        changes["channel.drift_correction"] = draw(st.one_of(st.just(0.0),
                                                             st.floats(1e-3, 10.0)))
        changes["channel.method"] = "wave"
    if draw(st.booleans()):  # a choice key, so not among NUMERIC: drawn here
        changes["controller.master.law"] = draw(st.sampled_from(["joint", "task"]))
    if changes.get("controller.master.law") == "task":  # it needs the slave's f̂_e
        changes["channel.method"] = "none"
        changes.pop("channel.drift_correction", None)
    if "limits.max_samples" in changes:  # must allow its 1001 samples
        changes["limits.max_samples"] = draw(st.integers(1001, 10**9))
    if "limits.max_steps" in changes:  # 1001 samples of at most 2 × 1000 substeps
        changes["limits.max_steps"] = draw(st.integers(2_002_000, 10**9))
    if "limits.excitation_window" in changes:  # from a sample to the 1 s run
        changes["limits.excitation_window"] = draw(st.floats(1e-3, 1.0))
    if "limits.max_speed" in changes:  # robot.v0 (|v0| <= 1e3) may not exceed it
        changes["limits.max_speed"] = draw(st.floats(1e3, 1e6))
    # keys of a loss model, method, operator, law or source other than those drawn
    for key in ("channel.burst_length", "channel.wave_impedance", "channel.max_damping",
                "operator.stiffness", "operator.damping", "operator.mass", "operator.path",
                "momentum.velocity_cutoff"):
        changes.pop(key, None)
    if changes.get("controller.master.law") != "task":
        for key in ("K_tc", "K_tic", "dls_damping", "task_speed"):
            changes.pop(f"controller.master.{key}", None)
    # θ̂'s box must hold the initial θ̂ = theta_scale × robot.theta
    scale = changes.get("model.theta_scale", 1.0)
    theta = changes.get("robot.theta", (1.0, 2.0))
    if "eaob.theta_min" in changes:
        changes["eaob.theta_min"] = [draw(st.floats(1e-3, 1.0)) * scale * t for t in theta]
    if "eaob.theta_max" in changes:
        changes["eaob.theta_max"] = [draw(st.floats(1.0, 1e3)) * scale * t for t in theta]
    if changes.keys() & {"eaob.theta_min", "eaob.theta_max"}:
        changes["observer"] = "eaob"
    changes["duration"], changes["dt"] = 1.0, 1e-3
    return changes


@SETTINGS
@given(valid_changes())
def test_valid_values_load_and_round_trip(changes):
    sc = load_scenario("paper/nominal", changes)
    import tomllib
    back = scenario_from_dict(tomllib.loads(dump_scenario(sc)))
    assert back == sc


@st.composite
def one_invalid(draw):
    key = draw(st.sampled_from(list(FIELDS)))
    return key, draw(invalid_value(FIELDS[key]))


@SETTINGS
@given(one_invalid())
def test_invalid_values_are_rejected_naming_the_key(case):
    key, value = case
    with pytest.raises(ScenarioError) as exc:
        load_scenario("paper/nominal", {key: value})
    text = str(exc.value)
    assert text.startswith(key + " = ") and "\n" not in text


@SETTINGS
@given(st.text(min_size=1, max_size=12).filter(
    lambda k: "." not in k and k not in {f.split(".")[0] for f in FIELDS}))
def test_unknown_keys_are_rejected(key):
    with pytest.raises(ScenarioError, match="unknown key"):
        load_scenario("paper/nominal", {key: 1.0})


# -- the observer step ---------------------------------------------------------------------


@st.composite
def step_inputs(draw):
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    x = np.concatenate((rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2), rng.normal(0, 5, 2),
                        rng.uniform(0.3, 3, 2)))
    A = rng.normal(size=(8, 8)) * draw(st.sampled_from([1e-4, 1e-2, 1.0]))
    P = A @ A.T + 1e-8 * np.eye(8)
    y = x[:2] + rng.normal(0, draw(st.sampled_from([0.0, 1e-3, 0.5])), 2)
    if draw(st.booleans()) and draw(st.booleans()):
        y[draw(st.integers(0, 1))] = np.nan
    tau = rng.normal(0, 5, 2)
    return x, P, y, tau


R_EAOB = 1e-5  # rad²·s, both joints


def _kb_stable(P):
    """RK4 on the Kalman–Bucy Riccati ODE is stable while h λ_max(P_qq) / R stays below RK4's
    real-axis limit (2.78); h = 0.5 ms here. Beyond it that form blows up (next test)."""
    return 5e-4 * np.linalg.eigvalsh(P[:2, :2])[-1] / R_EAOB < 2.5


@SETTINGS
@given(step_inputs(), st.sampled_from(DISCRETISATIONS), st.sampled_from([+1.0, -1.0]),
       st.sampled_from([0.99, 1.0]))
def test_eaob_step_properties(inputs, disc, sign, gate):
    from teleobs.observers import EaobState
    from teleobs.observers.base import MISSING, REJECTED, USED
    from teleobs.simulation.build import gate_threshold

    x, P, y, tau = inputs
    if disc == "kalman-bucy" and not _kb_stable(P):
        P = P * (1e-3 / np.linalg.eigvalsh(P[:2, :2])[-1])
    s = EaobSettings(Q=np.diag([1e-10] * 4 + [5.0, 5.0, 0.1, 0.1]),
                     R=np.diag([R_EAOB, R_EAOB]), P0=P, theta0=x[6:], f0=x[4:6], dt=1e-3,
                     discretisation=disc, substeps=2, gate=gate_threshold(gate, 2))
    obs = ExtendedActiveObserver(Planar2R(), s, sign)
    state = EaobState(0.0, x.copy(), P.copy())
    meas = Measurement(1e-3, y.copy(), tau.copy())
    new, est = obs.step(state, meas)
    again, est2 = obs.step(state, meas)
    predicted, est_pred = obs.step(state, Measurement(1e-3, np.full(2, np.nan), tau.copy()))
    # inputs not mutated; deterministic; shapes fixed; finite; P symmetric and healthy
    np.testing.assert_array_equal(state.x, x)
    np.testing.assert_array_equal(state.P, P)
    np.testing.assert_array_equal(meas.q, y)
    np.testing.assert_array_equal(new.x, again.x)
    assert new.x.shape == (8,) and new.P.shape == (8, 8)
    assert est.f.shape == (2,) and est.q.shape == (2,) and est.theta.shape == (2,)
    assert np.all(np.isfinite(new.x)) and np.all(np.isfinite(new.P))
    np.testing.assert_array_equal(new.P, new.P.T)
    assert covariance_ok(new.P, np.zeros_like(new.P), new.P.shape[0])
    # what became of the sample: MISSING iff any entry is NaN; otherwise the gate decides on
    # the normalised innovation squared (the predicted state; kalman-bucy: the interval's
    # start, R / Ts), and without a gate (probability 1) a finite sample is always used
    assert est_pred.sample == MISSING
    threshold = gate_threshold(gate, 2)
    if np.isnan(y).any():
        assert est.sample == MISSING
    else:
        mean, cov = (x, P) if disc == "kalman-bucy" else (predicted.x, predicted.P)
        R_d = s.R if disc == "discrete" else s.R / 1e-3
        r = y - mean[:2]
        nis = float(r @ np.linalg.solve(cov[:2, :2] + R_d, r))
        if nis < threshold * (1 - 1e-9):
            assert est.sample == USED, (nis, threshold)
        elif nis > threshold * (1 + 1e-9):
            assert est.sample == REJECTED, (nis, threshold)
        else:
            assert est.sample in (USED, REJECTED)  # within rounding of the threshold
    if est.sample == USED:
        # a used sample moves the estimate, and (the discrete updates) pulls q̂ toward it:
        # the posterior residual R_d S⁻¹ r is shorter than r when R_d = R_EAOB·I
        assert not np.array_equal(new.x, predicted.x)
        if disc != "kalman-bucy":
            assert np.linalg.norm(y - new.x[:2]) < np.linalg.norm(y - predicted.x[:2])
    else:
        # a missing or rejected sample is a predict-only step, bit for bit: the finite entry
        # of a half-missing sample is ignored too
        np.testing.assert_array_equal(new.x, predicted.x)
        np.testing.assert_array_equal(new.P, predicted.P)


def test_kalman_bucy_beyond_the_rk4_limit_is_reported_as_divergence():
    """The limit `_kb_stable` names, seen from a run: a prior ``P0`` of 1 rad² on the joint
    positions against ``R = 1e-7`` (h λ / R = 5000) stops the run cleanly as diverged."""
    from teleobs import load_scenario, simulate

    big = [1.0, 1.0, 1e-4, 1e-4, 1.0, 1.0, 1e-2, 1e-2]
    for engine in ("fast", "reference"):
        tr = simulate(load_scenario("paper/nominal", {"eaob.discretisation": "kalman-bucy",
                                                      "eaob.master.P0": big, "duration": 0.1}),
                      engine=engine)
        assert tr.status == "diverged" and tr.t_diverged <= 0.01
    ok = simulate(load_scenario("paper/nominal", {"eaob.master.P0": big, "duration": 0.1}))
    assert ok.status != "diverged"  # the cd-ekf form takes any prior


@SETTINGS
@given(step_inputs(), st.sampled_from([+1.0, -1.0]))
def test_nicosia_step_properties(inputs, sign):
    from teleobs.observers.base import MISSING, USED

    x, _, y, tau = inputs
    obs = NicosiaObserver(Planar2R(), NicosiaSettings(K1=np.eye(2) * 20, K2=np.eye(2) * 200,
                                                      theta=x[6:], dt=1e-3), sign)
    state = obs.init(x[:2], x[2:4])
    new, est = obs.step(state, Measurement(1e-3, y.copy(), tau))
    held, est_held = obs.step(state, Measurement(1e-3, np.full(2, np.nan), tau))
    np.testing.assert_array_equal(state.q, x[:2])
    assert np.all(np.isfinite(new.q)) and np.all(np.isfinite(new.v))
    assert np.all(np.isfinite(est.f))  # damped J⁻ᵀ: finite even at det J = 0
    # no gate: a sample is MISSING iff any entry is NaN, and then the last usable one is held
    # (the finite entry of a half-missing sample is ignored); a used sample is kept and, when
    # it differs from the held one, moves the estimate
    assert est_held.sample == MISSING
    np.testing.assert_array_equal(held.y, state.y)
    if np.isnan(y).any():
        assert est.sample == MISSING
        for name in ("q", "v", "y"):
            np.testing.assert_array_equal(getattr(new, name), getattr(held, name))
    else:
        assert est.sample == USED
        np.testing.assert_array_equal(new.y, y)
        if not np.array_equal(y, state.y):
            assert not np.array_equal(np.concatenate((new.q, new.v)),
                                      np.concatenate((held.q, held.v)))
