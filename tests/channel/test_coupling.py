"""The coupling methods (`channel.coupling`): the wave channel's energy is the wave energy in
flight, zero-fill keeps it passive under loss and an outage while hold-last does not, TDPA's
observed energies never go below zero on the delay presets, its controllers dissipate exactly
the deficit, saturation is counted, the uncompensated loop's problem is visible, and both
engines agree on every method."""

import math

import numpy as np
import pytest

from teleobs.channel.coupling import (
    E_APPLIED,
    E_IN,
    E_OUT,
    E_REMOTE,
    E_SENT,
    METHODS,
    N_STATE,
    PC_ACTED,
    PC_SATURATED,
    TDPA,
    WAVE,
    backward_width,
    channel_energy,
    forward_width,
    initial_packets,
    master_effort,
    master_packet,
    port_size,
    slave_port,
)
from teleobs.channel.network import Link, NetworkChannel
from teleobs.metrics import compute_metrics, stable
from teleobs.record import NAMES
from teleobs.scenarios import load_scenario
from teleobs.simulation import simulate
from teleobs.simulation.runner import check_oscillation

DT = 1e-3
N, M = 1, 1  # one joint, one task axis
B = np.array([2.0])
K_WALL = 50.0  # the slave side: a spring on the commanded position, τ_s = K q_d


class _Constant:
    """A constant delay of ``d`` samples with an optional outage of the forward direction
    (samples ``[start, stop)`` lost) and a missing policy: enough to build the cases."""

    def __init__(self, d: int, missing: str, outage: tuple[int, int] = (0, 0)):
        self.d, self.missing, self.outage = d, missing, outage
        self.sent: list[np.ndarray] = []

    def step(self, k: int, packet: np.ndarray) -> np.ndarray | None:
        self.sent.append(packet)
        j = k - self.d
        if j < 0:
            return None
        if self.outage[0] <= j < self.outage[1]:
            return np.zeros_like(packet) if self.missing == "zero" else None
        return self.sent[j]


def _wave_run(forward, backward, steps: int, velocity, k_wall: float = K_WALL,
              drift: float = 0.0, books: dict | None = None):
    """The ports of `channel.coupling` in the engines' order (`system._communicate`), one joint:
    the master moves with ``velocity(t)``, the slave's effort is a spring on its commanded
    position; ``drift``: the wave integrals' correction time (0: off). Returns per sample the
    channel energy, the wave energy in flight (packets sent and not yet used by the port they
    go to) and the slave's commanded position q_d; ``books``, when given, gets per sample the
    master's position ``x_m = Σ dt v̂_m`` and momenta ``p_m = Σ dt F_m``, ``p_s = Σ dt τ_s``, and
    per direction the wave energy sent less the wave energy applied (``forward``, ``backward``,
    J)."""
    st_m, st_s = np.zeros(port_size(N)), np.zeros(port_size(N))
    rx_f, rx_b = initial_packets(np.zeros(N), np.zeros(N), M)
    ref = np.zeros(N)
    effort, q_d, v_d, a_d = np.empty(N), np.empty(N), np.empty(N), np.empty(N)
    flight_f: dict[int, float] = {}  # seq -> u² of forward packets not yet used
    flight_b: dict[int, float] = {}
    e_ch, e_flight, q_ds = np.empty(steps), np.empty(steps), np.empty(steps)
    x_m, p_m, p_s = np.zeros(steps + 1), np.zeros(steps + 1), np.zeros(steps + 1)
    fwd, bwd = np.empty(steps), np.empty(steps)
    used_b = None
    for k in range(steps):
        t = k * DT
        v = np.array([velocity(t)])
        master_effort(WAVE, B, DT, 0.0, drift, v, rx_b[M:M + N].copy(), rx_b, st_m, effort, N,
                      M)
        if used_b is not None:
            flight_b.pop(used_b, None)
        tx_f = np.empty(forward_width(N))
        master_packet(WAVE, B, np.zeros(N), v, np.zeros(N), st_m, tx_f, DT, N)
        flight_f[k] = tx_f[3 * N] ** 2
        got = forward.step(k, np.append(tx_f, k))  # the last field: its sequence number
        if got is not None:
            rx_f = got[:-1]
            if got.any():  # zeros (zero-fill) carry no wave; a lost packet stays on the books
                flight_f.pop(int(got[-1]), None)
        tau = k_wall * ref.copy()
        tx_b = np.empty(backward_width(N, M))
        slave_port(WAVE, B, DT, 0.0, drift, rx_f, tau, np.zeros(M), st_s, ref, q_d, v_d, a_d,
                   tx_b, N, M)
        q_ds[k] = q_d[0]
        x_m[k + 1], p_m[k + 1] = x_m[k] + DT * v[0], p_m[k] + DT * effort[0]
        p_s[k + 1] = p_s[k] + DT * tau[0]
        fwd[k] = st_m[N_STATE + E_SENT * N] - st_s[N_STATE + E_APPLIED * N]
        bwd[k] = st_s[N_STATE + E_SENT * N] - st_m[N_STATE + E_APPLIED * N]
        flight_b[k] = tx_b[M + N] ** 2
        got = backward.step(k, np.append(tx_b, k))
        used_b = None
        if got is not None:
            rx_b = got[:-1]
            # used by the master at the next sample (the engines' order)
            used_b = int(got[-1]) if got.any() else None
        e_ch[k] = channel_energy(st_m, st_s)
        e_flight[k] = 0.5 * DT * (sum(flight_f.values()) + sum(flight_b.values()))
    if books is not None:
        books.update(x_m=x_m[1:], p_m=p_m[1:], p_s=p_s[1:], forward=fwd, backward=bwd)
    return e_ch, e_flight, q_ds


def _sine(t):
    return 0.3 * math.sin(2 * math.pi * 0.5 * t)


def test_wave_channel_energy_is_the_wave_energy_in_flight_at_constant_delay():
    d = 50  # 50 ms each way
    e_ch, e_flight, _ = _wave_run(_Constant(d, "zero"), _Constant(d, "zero"), 4000, _sine)
    assert np.abs(e_ch - e_flight).max() < 1e-9
    assert e_ch.min() >= -1e-12 and e_ch.max() > 1e-3  # something is in flight


def test_the_identity_fails_when_the_books_are_wrong():
    """Break-it check of the harness: with a port's power identity broken (the slave's
    returned wave scaled) the channel energy is no longer the energy in flight."""
    class Scaled(_Constant):
        def step(self, k, packet):
            p = packet.copy()
            p[M + N] *= 1.1
            return super().step(k, p)

    e_ch, e_flight, _ = _wave_run(_Constant(50, "zero"), Scaled(50, "zero"), 2000, _sine)
    assert np.abs(e_ch - e_flight).max() > 1e-6


def _net_run(link: Link, steps: int, velocity, seed: int = 0, drift: float = 0.0):
    """`_wave_run` over the real network channel (both directions ``link``)."""
    class Net:
        def __init__(self, direction):
            self.ch = NetworkChannel(link, DT, seed, direction)
            self.st = self.ch.init()

        def step(self, k, packet):
            self.st, got = self.ch.step(self.st, k * DT, packet)
            return got

    return _wave_run(Net("forward"), Net("backward"), steps, velocity, drift=drift)


@pytest.mark.parametrize("link", [
    Link(delay=0.05, loss=0.05, missing="zero"),
    pytest.param(Link(delay=0.05, jitter=0.01, loss=0.05, missing="zero"), marks=pytest.mark.slow),
    pytest.param(Link(delay=0.05, jitter=0.01, order="allow", missing="zero"),
                 marks=pytest.mark.slow)], ids=["5% loss", "5% loss, jitter", "reordering"])
def test_zero_fill_keeps_the_wave_channel_passive(link):
    e_ch, e_flight, _ = _net_run(link, 6000, _sine)
    assert e_ch.min() >= -1e-12
    # what was zero-filled or dropped is dissipated: never more energy than in flight
    assert (e_ch - e_flight).min() >= -1e-9


def _peak_outage(missing, drift=0.0, books=None):
    """A 370 ms forward outage from t = 1 s in a 0.5 Hz stroke of the master against the
    slave's spring, constant 50 ms delay otherwise (the case found by scanning springs of
    0-500 N·m/rad, outage starts 1-3 s and strokes of 0.125 and 0.5 Hz for hold-last's worst)."""
    start = 1000
    return _wave_run(_Constant(50, missing, (start, start + 370)), _Constant(50, missing),
                     4000, lambda t: 0.6 * math.sin(2 * math.pi * 0.5 * t), drift=drift,
                     books=books)


def test_a_370_ms_outage_zero_filled_stays_passive():
    e_ch, _, _ = _peak_outage("zero")
    assert e_ch.min() >= -1e-12


def test_hold_last_is_not_passive():
    """The documented reason zero-fill is the default for waves: holding the last wave over
    the same outage repeats it, and the channel generates energy."""
    e_ch, _, _ = _peak_outage("hold")
    assert e_ch.min() < -0.5  # −0.80 J measured


@pytest.mark.parametrize("drift", [1e-3, 0.5])
@pytest.mark.parametrize("missing", ["zero", "hold"])
def test_wave_integrals_stay_passive_even_holding_the_last_wave(missing, drift):
    """With the drift correction the receiver never lets out more wave energy than the sender
    put in, in each direction: the 370 ms outage stays passive zero-filled and, unlike plain
    waves, held; a correction within one sample, which would pay the outage's whole integral
    back at once, is cut to the energy lost."""
    books: dict = {}
    e_ch, _, _ = _peak_outage(missing, drift=drift, books=books)
    assert e_ch.min() >= -1e-12
    assert books["forward"].min() >= -1e-12 and books["backward"].min() >= -1e-12


def test_wave_integrals_change_nothing_when_nothing_is_lost():
    """Constant delay, no loss: the integral owed is exactly 0 at every sample (the sender and
    the receiver sum the same terms in the same order), so the run is plain waves bit for
    bit."""
    plain = _wave_run(_Constant(50, "zero"), _Constant(50, "zero"), 3000, _sine)
    integrals = _wave_run(_Constant(50, "zero"), _Constant(50, "zero"), 3000, _sine, drift=0.05)
    for a, b in zip(plain, integrals, strict=True):
        np.testing.assert_array_equal(a, b)


def _wave_position_error(missing, drift):
    """The wave variables' position relation over the 370 ms outage case (constant delay d):
    the slave's commanded position minus ``x_m(k − d) + (p_m(k − d) − p_s(k))/b``, which holds
    exactly while the wave integrals are intact (rad, per sample)."""
    books: dict = {}
    _, _, q_d = _peak_outage(missing, drift, books)
    d = 50
    expected = books["x_m"][:-d] + (books["p_m"][:-d] - books["p_s"][d:]) / B[0]
    return q_d[d:] - expected


def test_wave_integrals_give_back_what_an_outage_took():
    """Plain zero-filled waves break the wave position relation for good when the outage
    takes 370 ms of wave away (0.53 rad, measured; held waves 0.23 rad); with the drift
    correction over 50 ms it returns to round-off by the end (exact before the outage), and a
    slower correction returns more slowly (e^(−t/drift))."""
    plain = _wave_position_error("zero", 0.0)
    assert np.abs(plain[:900]).max() < 1e-12  # the relation holds before the outage
    assert abs(plain[-1]) > 0.5
    for missing in ("zero", "hold"):
        corrected = _wave_position_error(missing, 0.05)
        assert np.abs(corrected[:900]).max() < 1e-12 and abs(corrected[-1]) < 1e-12
    slow = _wave_position_error("zero", 0.5)
    assert 1e-4 < abs(slow[-1]) < 0.01 * abs(plain[-1])


def test_wave_integrals_over_a_lossy_jittery_network():
    """5% loss and 10 ms jitter (packets bunch and are dropped as stale): still passive."""
    link = Link(delay=0.05, jitter=0.01, loss=0.05, missing="zero")
    e_ch, _, _ = _net_run(link, 6000, _sine, drift=0.5)
    assert e_ch.min() >= -1e-12


def test_wave_is_zero_filled_by_default():
    assert load_scenario("paper/nominal", {"channel.method": "wave"}).channel.missing == "zero"
    assert load_scenario("paper/nominal", {"channel.method": "tdpa"}).channel.missing == "hold"
    assert load_scenario("paper/nominal", {"channel.method": "wave", "channel.missing":
                                           "hold"}).channel.missing == "hold"


def test_a_passivity_controller_step_dissipates_exactly_the_deficit():
    """Master: the received torque would take 0.5 J out with only 0.2 J of remote input on
    record; the damper takes away exactly the 0.3 J deficit, so the observed energy is 0."""
    v, tau = np.array([1.0, 2.0]), np.array([-50.0, -225.0])  # P = −500 W over 1 ms
    n, m = 2, 2
    rx = np.zeros(backward_width(n, m))
    rx[m:m + n], rx[m + 2 * n] = tau, 0.2
    st, effort = np.zeros(port_size(n)), np.empty(n)
    code = master_effort(TDPA, np.ones(n), DT, 0.0, 0.0, v, tau, rx, st, effort, n, m)
    assert code == PC_ACTED
    assert st[E_REMOTE] == 0.2 and st[E_OUT] == pytest.approx(0.2, abs=1e-15)
    assert st[E_IN] == 0.0
    # the change is a damper along v̂_m: F_m − τ_rx ∥ v, against the motion (positive gain)
    delta = effort - tau
    assert np.allclose(delta / v, delta[0] / v[0]) and delta[0] / v[0] > 0
    # with a limit below the gain it needs: saturated, the deficit left
    st2 = np.zeros(port_size(n))
    code = master_effort(TDPA, np.ones(n), DT, 1.0, 0.0, v, tau, rx, st2, effort, n, m)
    assert code == PC_SATURATED and st2[E_REMOTE] - st2[E_OUT] < -0.29
    # the slave: an admittance-type damper on the commanded velocity, same books
    fwd = np.zeros(forward_width(n))
    fwd[n:2 * n], fwd[4 * n] = v, 0.2  # v̂_md, Ê_in of the master
    st3, ref = np.zeros(port_size(n)), np.zeros(n)
    q_d, v_d, a_d, tx = np.empty(n), np.empty(n), np.empty(n), np.empty(backward_width(n, m))
    code = slave_port(TDPA, np.ones(n), DT, 0.0, 0.0, fwd, -tau, np.zeros(m), st3, ref, q_d,
                      v_d, a_d, tx, n, m)
    assert code == PC_ACTED and st3[E_OUT] == pytest.approx(0.2, abs=1e-15)
    # its drift is taken off the position reference
    np.testing.assert_allclose(q_d, -ref)
    np.testing.assert_allclose(ref, DT * (v - v_d), rtol=1e-12)


TDPA_CASES = [("delay/intercontinental-tdpa", {}), ("delay/geo-tdpa", {}),
              ("delay/rs2009-max-tdpa", {}),
              ("delay/intercontinental-tdpa", {"channel.profile": "stress"})]


@pytest.mark.parametrize("pid, over", TDPA_CASES,
                         ids=["intercontinental", "geo", "rs2009-max", "stress"])
def test_tdpa_observed_energies_never_go_below_zero(pid, over):
    traj = simulate(load_scenario(pid, over))
    assert traj.status != "diverged", traj.reason
    assert traj.e_observed.min() >= -1e-9
    assert traj.e_channel.min() >= -1e-9
    assert (traj.pc_active > 0).any(axis=0).all()  # both controllers had work to do
    m = compute_metrics(traj)["channel"]
    assert m["method"] == "tdpa" and m["pc_saturated"] == {"master": 0, "slave": 0}
    assert 0 < m["pc_acted"]["master"] < 1 and m["observed_min"]["slave"] >= -1e-9


def test_tdpa_saturation_is_counted_and_its_deficit_reported():
    traj = simulate(load_scenario("delay/intercontinental-tdpa",
                                  {"channel.max_damping": 0.01, "duration": 6.0}))
    m = compute_metrics(traj)["channel"]
    assert sum(m["pc_saturated"].values()) == int(np.sum(traj.pc_active == 2)) > 0
    assert min(m["observed_min"].values()) < -1e-6  # the unresolved deficit


def test_without_a_passivity_layer_the_problem_is_visible():
    """intercontinental, method none, wall contact: the channel generates energy and the run
    is reported unstable (here: a sustained oscillation), not a plausible-looking number; the
    same contact over the ideal channel settles."""
    traj = simulate(load_scenario("delay/intercontinental-none"))
    assert traj.e_channel.min() < -0.1
    assert traj.status == "unsettled" and traj.reason.startswith("oscillating")
    m = compute_metrics(traj)["channel"]
    assert m["energy_min"] == traj.e_channel.min() < 0 and m["stable"] is False
    ideal = simulate(load_scenario("delay/intercontinental-none", {"channel.profile": "ideal"}))
    assert ideal.status == "ok" and stable(ideal)
    assert abs(ideal.f_e[-1, 0] - 10.0) < 0.05


def test_the_wave_wall_contact_settles_and_stays_passive():
    traj = simulate(load_scenario("delay/intercontinental-wave"))
    assert traj.status != "diverged"
    assert check_oscillation(traj.t, traj.v_s, 1.0, 0.01) is None
    assert traj.e_channel.min() >= -1e-12
    assert compute_metrics(traj)["channel"]["stable"] is True


def test_the_oscillation_rule():
    t = np.arange(0, 5, DT)
    decaying = np.exp(-3 * t)[:, None] * np.sin(20 * t)[:, None] * np.ones((1, 2))
    assert check_oscillation(t, decaying, 1.0, 0.01) is None
    cycle = np.sin(20 * t)[:, None] * np.ones((1, 2))
    assert "oscillating" in check_oscillation(t, cycle, 1.0, 0.01)


@pytest.mark.parametrize("method", [*METHODS, "wave+integrals"])
@pytest.mark.parametrize("profile", ["ideal", "lossy-wifi", "geo"])
def test_both_engines_agree_on_every_method(method, profile):
    over = {"duration": 2.0, "channel.profile": profile, "channel.method": method}
    if method == "wave+integrals":
        over.update({"channel.method": "wave", "channel.drift_correction": 0.05})
    sc = load_scenario("delay/intercontinental-none", over)
    fast, ref = simulate(sc, engine="fast"), simulate(sc, engine="reference")
    assert (fast.engine, ref.engine) == ("fast", "reference")
    assert fast.status == ref.status and fast.n_steps == ref.n_steps
    for name in NAMES:
        a, b = getattr(fast, name), getattr(ref, name)
        scale = max(np.abs(b).max(initial=0.0), 1e-12)
        assert np.abs(a - b).max(initial=0.0) <= 1e-9 * scale, name
    assert fast.channel == ref.channel


def test_the_engines_are_bit_identical_under_tdpa():
    """The passivity controllers switch on the sign of an observed energy that can sit at
    1e-18 J: a last-bit difference between the engines (numpy's ``Jᵀ f`` against the kernel's)
    flipped a decision and parted the runs by 0.2 mm. Both engines compute every product the
    same way, so they agree bit for bit."""
    sc = load_scenario("delay/intercontinental-none", {
        "duration": 2.0, "channel.profile": "lossy-wifi", "channel.method": "tdpa"})
    fast, ref = simulate(sc, engine="fast"), simulate(sc, engine="reference")
    assert (ref.pc_active > 0).any()  # the controllers acted
    for name in NAMES:
        np.testing.assert_array_equal(getattr(fast, name), getattr(ref, name), err_msg=name)


@pytest.mark.slow
@pytest.mark.parametrize("pid", [f"delay/{c}" for c in (
    "intercontinental-none", "intercontinental-wave", "intercontinental-tdpa", "geo-none",
    "geo-wave", "geo-tdpa", "rs2009-max-tdpa")])
def test_both_engines_agree_on_the_delay_presets(pid):
    # 3 s of each 12 s preset: many round trips of its delay, the contact, the energy books'
    # first cycles (every method on three profiles: test_both_engines_agree_on_every_method)
    sc = load_scenario(pid, {"duration": 3.0})
    fast, ref = simulate(sc, engine="fast"), simulate(sc, engine="reference")
    assert fast.status == ref.status and fast.n_steps == ref.n_steps
    for name in NAMES:
        a, b = getattr(fast, name), getattr(ref, name)
        assert np.abs(a - b).max(initial=0.0) <= 1e-9 * max(np.abs(b).max(initial=0.0), 1e-12)
