"""The compiled engine: the loop of `system.step`, assembled from the components' own drivers
and compiled whole (numba), for the closed-form arm.

Nothing here is an equation: each phase calls the driver its component's readable class calls
(`plant.sensors.sense`, `observers.eaob_kernels.eaob_step`, `observers.nicosia`'s,
`controllers`' `master_torque` and `slave_torque`, `plant.robot.plant_step`,
`interaction.forces.agent_force`, `health`), with the closed-form kernels of
`model.planar2r_kernels` as the model. The record's layout is `record.Layout`'s. `engines`
decides which scenarios it runs.

The drivers of the paper's sample (the plant, the joint-space master law, the slave's law, the
sensor) are inlined; the observers' steps and the task law are compiled on their own and
called, with the arm's sizes as constants (`_jit.njit` says why).
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np

from .._jit import njit
from .._linalg import all_finite, mtv
from ..channel.coupling import (
    NONE,
    WAVE,
    channel_energy,
    master_effort,
    master_packet,
    observed,
    port_size,
    slave_port,
)
from ..controllers.master_force import master_torque, master_work
from ..controllers.master_task import task_torque, task_work
from ..controllers.slave_position import slave_torque, slave_work
from ..model.planar2r_kernels import N_TASK, N_THETA, NQ, force_accel, jacobian
from ..observers.eaob_kernels import eaob_step, eaob_step_chain, eaob_work
from ..observers.ekf_kernels import covariance_ok, track_eigenvalues
from ..observers.eso import eso_estimate, eso_step, eso_work
from ..observers.momentum import momentum_at, momentum_step, momentum_work, velocity_difference
from ..observers.nicosia import nicosia_estimate, nicosia_step, nicosia_work
from ..observers.sta import sta_step, sta_torque, sta_work
from ..plant.robot import contact_force, plant_step, plant_work
from ..plant.sensors import sense
from ..record import INDEX, Layout
from .health import (
    DIV_COVARIANCE,
    DIV_INNOVATION,
    EIG_EVERY,
    OK,
    STOPPED,
    innovation_health,
    row_health,
)

#: the observers the compiled loop has a kernel for: registry name -> code of `run`'s branch
EAOB, NICOSIA, ESO, MOMENTUM, STA = 0, 1, 2, 3, 4
OBSERVERS = {"eaob": EAOB, "nicosia": NICOSIA, "eso": ESO, "momentum": MOMENTUM, "sta": STA}
#: the momentum observer's velocity sources (`observers.momentum.SOURCES`) -> `run`'s branch
DIFFERENCE = 5
SOURCES = {"difference": DIFFERENCE, "nicosia": NICOSIA, "eso": ESO, "eaob": EAOB}
#: ``Params.law``: the paper's master law (13), or the task-space one (`controllers.master_task`)
JOINT, TASK = 0, 1
LAWS = {"joint": JOINT, "task": TASK}
#: samples between two looks at the stop request (a sample is a few µs: ~5 ms)
STOP_EVERY = 1024
#: the record's layout for the closed-form arm (a global: numba compiles it in as constants)
LAYOUT = Layout(NQ, N_TASK, N_THETA)
#: the EAOB's state size at S = 1 on the closed-form arm
NX1 = 2 * NQ + N_TASK + N_THETA
OFFSETS = LAYOUT.offsets

#: everything constant in a run, per side ``[master, slave]`` where it differs
Params = namedtuple("Params", [
    "dt", "geo", "theta", "q0", "v0", "agent_kind", "agent",
    "plant_substeps", "sensor", "faulty", "observer", "disc", "obs_substeps", "theta0",
    "eaob_order", "Q", "R_d", "R_inv", "P0", "f0", "gate", "theta_min", "theta_max", "K1", "K2",
    "sing_threshold", "damping",
    "L", "eso_order",
    "vsource", "mom_K", "mom_order", "mom_exact", "v_cutoff", "mom_theta", "mom_threshold",
    "mom_damping", "sta_alpha", "sta_lam", "sta_cutoff",
    "K_mc", "K_mic", "K_md", "K_mp", "K_sd", "K_sp", "q_ref", "law", "task", "limits",
    "positive_theta",
    "method", "b", "max_damping", "drift", "rx_f0", "rx_b0",
])
#: the network's schedule (`channel.network.NetworkChannel.schedule`), per direction
#: ``[forward, backward]``: ``deliver`` (2, steps) int64 (the sample whose packet is delivered,
#: −1 none, −2 zeros) and ``age`` (2, steps) s
Net = namedtuple("Net", ["deliver", "age"])
#: the random numbers of a run: ``noise`` (steps, 2, n) standard normals, ``faults``
#: (steps, 2, n + 1) uniforms, drawn in the reference engine's order
Draws = namedtuple("Draws", ["noise", "faults"])

_T, _QM, _VM, _QS, _VS = INDEX["t"], INDEX["q_m"], INDEX["v_m"], INDEX["q_s"], INDEX["v_s"]
_YM, _YS, _QMH, _VMH = INDEX["y_m"], INDEX["y_s"], INDEX["q_m_hat"], INDEX["v_m_hat"]
_QSH, _VSH, _ZM, _ZS = INDEX["q_s_hat"], INDEX["v_s_hat"], INDEX["z_m"], INDEX["z_s"]
_FH, _FE, _FHH, _FEH = INDEX["f_h"], INDEX["f_e"], INDEX["f_h_hat"], INDEX["f_e_hat"]
_THM, _THS, _TAUM, _TAUS = (INDEX["theta_m_hat"], INDEX["theta_s_hat"], INDEX["tau_m"],
                            INDEX["tau_s"])
_STATUS = INDEX["sample_status"]
_ECH, _EOBS, _AGE, _PC = (INDEX["e_channel"], INDEX["e_observed"], INDEX["packet_age"],
                          INDEX["pc_active"])


@njit(inline="always")
def _put(row, off, i, value):
    """Signal ``i`` of the row ← ``value`` (a vector)."""
    for c in range(value.size):
        row[off[i] + c] = value[c]


@njit(inline="always")
def _deliver(which, sent, rx):
    """The held packet ``rx`` ← what the schedule delivers: packet ``which`` of ``sent``,
    zeros (−2) or nothing new (−1)."""
    if which >= 0:
        rx[:] = sent[which]
    elif which == -2:
        rx[:] = 0.0


@njit(nogil=True)
def run(rec, ctrl, n_steps, pr, draws, net, cov):
    """The loop of `system.step`, ``n_steps`` times, into ``rec`` (n_steps, layout width);
    returns ``(k, code, side, value)``.

    ``ctrl`` (2,) int64 is shared with the caller while the loop runs (without the GIL, in a
    thread): the loop stops with code `STOPPED` once ``ctrl[0]`` is non-zero (looked at every
    `STOP_EVERY` samples), and keeps the sample it is at in ``ctrl[1]``. ``k`` is the number of
    good rows; ``code`` `OK` (completed) or a code of `health` for ``side`` (0 master, 1 slave)
    with ``value`` the offending value. ``cov`` (2, 2) receives, per side, the smallest
    eigenvalue of the EAOB's ``P`` and the largest condition number seen (every `EIG_EVERY`
    samples). ``pr``: `Params`; ``draws``: `Draws`; ``net``: `Net`.
    """
    # the closed-form arm's sizes as constants: the kernels' loops get known trip counts
    n, m, p = NQ, N_TASK, N_THETA
    # the EAOB's state: the paper's NX1 = 2n + m + p, then the force chain's derivatives
    nx = pr.Q.shape[1]
    geo, off, dt = pr.geo, OFFSETS, pr.dt
    lim = pr.limits
    sigma, dropout, p_out, out_scale, resolution = (pr.sensor[0], pr.sensor[1], pr.sensor[2],
                                                    pr.sensor[3], pr.sensor[4])
    signs = np.array([1.0, -1.0])
    # states: true arms [q, v], EAOB means and covariances, Nicosia [q̂, v̂], master integral
    xa = np.empty((2, 2 * n))
    X = np.empty((2, nx))
    P = np.empty((2, nx, nx))
    NX = np.empty((2, 2 * n))
    # the ESO's [q̂, v̂, d̂, d̂₁] (room for S = 2) and the last usable sample it interpolates from
    ZE = np.zeros((2, 4 * n))
    y_eso = np.empty((2, n))
    # the momentum observer's filter [r, x], [p, d] and [q, v] at its last usable sample,
    # that sample's time, ∫τ dt since it, and [q, v, r] for the estimate
    RM, PD, QV = np.zeros((2, 2 * n)), np.empty((2, 2 * n)), np.empty((2, 2 * n))
    t_mom, acc, ZM = np.zeros(2), np.zeros((2, n)), np.empty((2, 3 * n))
    mowork = momentum_work(n, m)
    # the super-twisting observer's [q̂, v̂, w₁, w₂, w₃]
    XS, y_sta = np.zeros((2, 5 * n)), np.empty((2, n))
    twork = sta_work(n, m)
    for s in range(2):
        xa[s, :n], xa[s, n:] = pr.q0, pr.v0
        NX[s, :n], NX[s, n:] = pr.q0, pr.v0
        ZE[s, :n], ZE[s, n:2 * n], y_eso[s] = pr.q0, pr.v0, pr.q0
        X[s, :n], X[s, n:2 * n] = pr.q0, pr.v0
        X[s, 2 * n:2 * n + m], X[s, 2 * n + m:2 * n + m + p] = pr.f0[s], pr.theta0
        X[s, 2 * n + m + p:] = 0.0
        P[s] = pr.P0[s]
        QV[s, :n], QV[s, n:] = pr.q0, pr.v0
        XS[s, :n], XS[s, n:2 * n], y_sta[s] = pr.q0, pr.v0, pr.q0
        momentum_at(geo, pr.q0, pr.v0, pr.mom_theta, PD[s], mowork, n)
    # the master law's state: (13b)'s integral (n), or the task law's [∫e (m), q_r (n)]
    integral = np.zeros(n)
    tstate = np.zeros(m + n)
    tstate[m:] = pr.q_ref
    tau = np.zeros((2, n))
    y = np.empty((2, n))
    y_held = np.empty((2, n))
    y_held[0], y_held[1] = pr.q0, pr.q0
    used = np.zeros(2)
    failed = np.zeros(2)
    # the estimates: q̂, v̂, â, f̂, θ̂ per side
    eq = np.empty((2, n))
    ev = np.empty((2, n))
    ea = np.empty((2, n))
    ef = np.empty((2, m))
    eth = np.empty((2, p))
    # the drivers' scratch
    ework, nwork, zwork = eaob_work(n, nx), nicosia_work(n, m), eso_work(n, m, pr.eso_order)
    mwork, swork, pwork = master_work(n, m), slave_work(n, m), plant_work(n, m)
    kwork = task_work(n, m)
    J, f = np.empty((m, n)), np.empty(m)
    L = np.zeros((nx, nx))
    # the coupling (`channel.coupling`): the packets sent and held, the ports' books
    wf, wb = pr.rx_f0.size, pr.rx_b0.size
    sent_f, sent_b = np.empty((n_steps, wf)), np.empty((n_steps, wb))
    rx_f, rx_b = pr.rx_f0.copy(), pr.rx_b0.copy()
    st = np.zeros((2, port_size(n)))
    ref = pr.q0.copy() if pr.method == WAVE else np.zeros(n)
    effort, tau_rx, tau_s = np.empty(n), np.empty(n), np.empty(n)
    q_d, v_d, a_d = np.empty(n), np.empty(n), np.empty(n)
    pc = np.zeros(2)
    t_obs = 0.0
    # the observer that gives q̂, v̂ (the momentum observer's velocity source)
    inner = pr.vsource if pr.observer == MOMENTUM else pr.observer
    for k in range(n_steps):
        ctrl[1] = k
        if k % STOP_EVERY == 0 and ctrl[0] != 0:
            return k, STOPPED, 0, 0.0
        t = k * dt
        # 1 sense
        for s in range(2):
            sense(xa[s, :n], draws.noise[min(k, draws.noise.shape[0] - 1), s],
                  draws.faults[min(k, draws.faults.shape[0] - 1), s], sigma, dropout, p_out,
                  out_scale, resolution, pr.faulty, y[s], n)
            if all_finite(y[s], n):
                y_held[s] = y[s]
        # 2 estimate
        h_obs = t - t_obs
        for s in range(2):
            if inner == EAOB:
                # one compiled call (not inlined: `_jit.njit`), the paper's S = 1 with its
                # sizes constants (numba compiles literal arguments in); a longer chain with
                # the size read from Q
                if pr.eaob_order == 1:
                    used[s] = eaob_step(geo, X[s], P[s], h_obs, tau[s], y[s], signs[s], NQ,
                                        N_TASK, NX1, 1, pr.Q[s], pr.R_d[s], pr.R_inv[s], pr.disc,
                                        pr.obs_substeps, pr.gate, pr.theta_min,
                                        pr.theta_max, ework)
                else:
                    used[s] = eaob_step_chain(geo, X[s], P[s], h_obs, tau[s], y[s], signs[s],
                                              pr.eaob_order, pr.Q[s], pr.R_d[s], pr.R_inv[s],
                                              pr.disc, pr.obs_substeps, pr.gate,
                                              pr.theta_min, pr.theta_max, ework)
                eq[s], ev[s] = X[s, :n], X[s, n:2 * n]
                ef[s], eth[s] = X[s, 2 * n:2 * n + m], X[s, 2 * n + m:2 * n + m + p]
                force_accel(geo, eq[s], ev[s], tau[s], ef[s], eth[s], signs[s], ea[s])
            elif inner == ESO:
                # a missing sample: the last usable one (y_held), interpolated from itself
                used[s] = 0.0 if all_finite(y[s], n) else 1.0
                eso_step(geo, ZE[s], h_obs, tau[s], y_eso[s], y_held[s], pr.L[s], pr.theta0,
                         pr.eso_order, pr.obs_substeps, zwork, n)
                y_eso[s] = y_held[s]
                eso_estimate(geo, ZE[s], tau[s], pr.theta0, signs[s], pr.sing_threshold,
                             pr.damping, zwork, ef[s], ea[s], n, m)
                eq[s], ev[s], eth[s] = ZE[s, :n], ZE[s, n:2 * n], pr.theta0
            elif inner == NICOSIA:
                # a missing sample: the last one that arrived, held
                used[s] = 0.0 if all_finite(y[s], n) else 1.0
                nicosia_step(geo, NX[s], h_obs, tau[s], y_held[s], pr.K1[s], pr.K2[s],
                             pr.theta0, pr.obs_substeps, nwork, n)
                nicosia_estimate(geo, NX[s], tau[s], y_held[s], pr.K2[s], pr.theta0, signs[s],
                                 pr.sing_threshold, pr.damping, nwork, ef[s], ea[s], n, m)
                eq[s], ev[s], eth[s] = NX[s, :n], NX[s, n:], pr.theta0
            elif inner == STA:
                # a missing sample: the last one that arrived, held
                used[s] = 0.0 if all_finite(y[s], n) else 1.0
                sta_step(geo, XS[s], h_obs, tau[s], y_sta[s], y_held[s], pr.sta_alpha[s],
                         pr.sta_lam[s], pr.sta_cutoff, pr.theta0, pr.obs_substeps, twork, n)
                y_sta[s] = y_held[s]
                sta_torque(geo, XS[s], y_held[s], pr.theta0, twork, twork[3], n)
                eso_estimate(geo, twork[3], tau[s], pr.theta0, signs[s], pr.sing_threshold,
                             pr.damping, twork[4], ef[s], ea[s], n, m)
                eq[s], ev[s], eth[s] = XS[s, :n], XS[s, n:2 * n], pr.theta0
            else:
                # the sample and its filtered difference; a missing sample skips them
                used[s] = 0.0 if all_finite(y[s], n) else 1.0
                if used[s] == 0.0:
                    velocity_difference(QV[s], y[s], t - t_mom[s], pr.v_cutoff, n)
                eq[s], ev[s] = QV[s, :n], QV[s, n:]
            if pr.observer == MOMENTUM:
                for i in range(n):
                    acc[s, i] += tau[s, i] * h_obs
                if inner != DIFFERENCE or used[s] == 0.0:
                    momentum_step(geo, RM[s], PD[s], t - t_mom[s], acc[s], eq[s], ev[s],
                                  pr.mom_K[s], pr.mom_theta, pr.mom_order, pr.mom_exact,
                                  mowork, n)
                    t_mom[s] = t
                    acc[s] = 0.0
                ZM[s, :n], ZM[s, n:2 * n], ZM[s, 2 * n:] = eq[s], ev[s], RM[s, :n]
                eso_estimate(geo, ZM[s], tau[s], pr.mom_theta, signs[s], pr.mom_threshold,
                             pr.mom_damping, zwork, ef[s], ea[s], n, m)
                eth[s] = pr.mom_theta
        t_obs = t
        # 3 communicate (`channel.coupling`, its order in a sample)
        if pr.method != NONE:
            for i in range(n):
                tau_rx[i] = rx_b[m + i]
            pc[0] = master_effort(pr.method, pr.b, dt, pr.max_damping, pr.drift, ev[0], tau_rx,
                                  rx_b, st[0], effort, n, m)
        master_packet(pr.method, pr.b, eq[0], ev[0], ea[0], st[0], sent_f[k], dt, n)
        _deliver(net.deliver[0, k], sent_f, rx_f)
        jacobian(geo, eq[1], J)
        mtv(J, ef[1], tau_s, m, n)
        pc[1] = slave_port(pr.method, pr.b, dt, pr.max_damping, pr.drift, rx_f, tau_s, ef[1],
                           st[1], ref, q_d, v_d, a_d, sent_b[k], n, m)
        _deliver(net.deliver[1, k], sent_b, rx_b)
        if pr.method == NONE:
            jacobian(geo, eq[0], J)
            mtv(J, rx_b[:m], tau_rx, m, n)
            pc[0] = master_effort(pr.method, pr.b, dt, pr.max_damping, pr.drift, ev[0], tau_rx,
                                  rx_b, st[0], effort, n, m)
        # 4 control
        if pr.law == TASK:
            task_torque(geo, eq[0], ev[0], ef[0], rx_b[:m], eth[0], tstate, pr.task[0],
                        pr.task[1], pr.task[2], pr.task[3], pr.K_md, pr.K_mp, dt, pr.q_ref,
                        kwork, tau[0], n, m)
        else:
            master_torque(geo, eq[0], ev[0], ef[0], rx_b[:m], effort, pr.method != NONE,
                          eth[0], integral, pr.K_mc, pr.K_mic, pr.K_md, pr.K_mp, dt, pr.q_ref,
                          mwork, tau[0], n, m)
        slave_torque(geo, eq[1], ev[1], ef[1], eth[1], q_d, v_d, a_d, pr.K_sd, pr.K_sp,
                     swork, tau[1], n, m)
        # 6 record (before 5 moves the arms on)
        row = rec[k]
        row[off[_T]] = t
        _put(row, off, _QM, xa[0, :n])
        _put(row, off, _VM, xa[0, n:])
        _put(row, off, _QS, xa[1, :n])
        _put(row, off, _VS, xa[1, n:])
        _put(row, off, _YM, y_held[0])
        _put(row, off, _YS, y_held[1])
        _put(row, off, _QMH, eq[0])
        _put(row, off, _VMH, ev[0])
        _put(row, off, _QSH, eq[1])
        _put(row, off, _VSH, ev[1])
        for s in range(2):
            # the force the plant feels first over [t, t + dt) (tau held: a hand's mass)
            contact_force(geo, pr.agent_kind[s], pr.agent[s], t, xa[s, :n], xa[s, n:], tau[s],
                          pr.theta[s], signs[s], pwork, f, n, m)
            _put(row, off, _ZM if s == 0 else _ZS, pwork[2])
            _put(row, off, _FH if s == 0 else _FE, f)
        _put(row, off, _FHH, ef[0])
        _put(row, off, _FEH, ef[1])
        _put(row, off, _THM, eth[0])
        _put(row, off, _THS, eth[1])
        _put(row, off, _TAUM, tau[0])
        _put(row, off, _TAUS, tau[1])
        _put(row, off, _STATUS, used)
        row[off[_ECH]] = channel_energy(st[0], st[1])
        row[off[_EOBS]], row[off[_EOBS] + 1] = observed(st[0]), observed(st[1])
        row[off[_AGE]], row[off[_AGE] + 1] = net.age[0, k], net.age[1, k]
        _put(row, off, _PC, pc)
        # health (`health`)
        code, side, value = row_health(row, off, lim[0], lim[1], pr.positive_theta)
        if code != OK:
            return k, code, side, value
        side = innovation_health(row, off, failed, lim[2], lim[3])
        if side >= 0:
            return k, DIV_INNOVATION, side, failed[side]
        if inner == EAOB:  # the EAOB's own, or the momentum observer's velocity source
            for s in range(2):
                if not covariance_ok(P[s], L, nx):
                    return k, DIV_COVARIANCE, s, 0.0
                if k % EIG_EVERY == 0:
                    track_eigenvalues(P[s], cov[s])
        # 5 actuate: torques held over [t, t + dt)
        for s in range(2):
            plant_step(geo, xa[s], tau[s], t, dt, signs[s], pr.agent_kind[s], pr.agent[s],
                       pr.theta[s], pr.plant_substeps, pwork, n, m)
    return n_steps, OK, 0, 0.0


__all__ = ["DIFFERENCE", "EAOB", "ESO", "JOINT", "LAWS", "MOMENTUM", "NICOSIA", "OBSERVERS",
           "SOURCES", "STA", "STOP_EVERY", "TASK", "Draws", "Net", "Params", "run"]
