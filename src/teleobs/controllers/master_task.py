"""Master task-space admittance law (beyond the paper): ``controller.master.law = "task"``.

::

    e   = f̂_h − f̂_e                                        force error, task axes (N)
    x_r = Z(q_ref) + K_tc e + K_tic ∫₀ᵗ e dτ                end-effector reference (m)
    Δx  = x_r − Z(q_r), clipped to ‖Δx‖ ≤ v_max dt
    q_r ← q_r + J(q_r)ᵀ (J(q_r) J(q_r)ᵀ + λ² I)⁻¹ Δx        damped least squares, once a sample
    a_m = −K_md v̂ + K_mp (q_r − q̂)
    T_m = M(q̂,θ̂) a_m + C(q̂,v̂,θ̂) v̂ + g(q̂,θ̂) − J(q̂)ᵀ f̂_h                 as the paper's (11)

The paper's law (13) turns the force error into a *joint* offset through ``Jᵀ``: at a
stretched arm ``Jᵀ`` loses rank, and which way the arm folds is decided by rounding. Here the
force error moves a point of the task space and the joint reference ``q_r`` follows it by a
resolved-rate step: a minimum-norm one, so a tangential error folds a stretched elbow the same
way every time, damped by ``λ`` where ``J`` loses rank. Guards keep it off the
workspace's boundary, where no joint torque shows a force along the arm, so that no observer
can estimate it:

- a step is cut (bisection) where it would bring ``q_r`` closer to a singular configuration
  than ``μ = (λ/2)²`` (μ about σ_min(J)², `distance_to_singular`), or closer than it is, when
  it starts closer; first the part of the step along which μ falls is projected out, so
  that the arm goes round a singular point rather than stopping at it;
- at a singular configuration where the step barely moves the end effector (an error along
  a stretched arm, from exactly q = 0), a joint step of `ESCAPE_STEP` that moves Z only to
  second order is added, the one that brings Z closest to x_r, the positive one on a tie:
  the elbow is chosen by the rule, not by rounding;
- the reference moves at most ``v_max`` (m/s);
- when either limits a step, the integral is set back so that ``x_r = Z(q_r)`` (back-calculation:
  no wind-up against the boundary or the speed limit, hence no limit cycle from it).

The integral is accumulated by the rectangle rule including the current sample, as (13b).
``K_tc`` (m/N) and ``K_tic`` (m/(N·s)) are the same on every task axis.

Inputs: estimates only, as (11), (13): ``q̂, v̂, θ̂, f̂_h`` from the master's observer, ``f̂_e``
as delivered by the channel. State: `TaskState` (``[∫e (m), q_r (n)]`` in the compiled loop).
Output: ``T_m``. The law is the driver `task_torque`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._jit import njit
from .._linalg import cholesky, cholesky_solve, mtv, mv
from .._types import Matrix, Vector, check_shapes
from ..channel import SlaveToMaster
from ..model import ManipulatorModel, driver_for
from ..model.planar2r_kernels import jacobian, kinematics
from ..observers import ForceEstimate
from .master_force import hold_accel, master_output


@dataclass(frozen=True, slots=True)
class TaskGains:
    """``K_tc`` (m/N), ``K_tic`` (m/(N·s)), ``damping`` λ (m), ``max_speed`` v_max (m/s), and
    the joint gain matrices ``K_md`` (1/s), ``K_mp`` (1/s²) (n, n)."""

    K_tc: float
    K_tic: float
    damping: float
    max_speed: float
    K_md: Matrix
    K_mp: Matrix


#: the scalar fields of `TaskGains`, in the compiled loop's order
TASK_GAINS = ("K_tc", "K_tic", "damping", "max_speed")


@dataclass(frozen=True, slots=True)
class TaskState:
    """``integral`` of ``f̂_h − f̂_e`` (N·s), (m,); the joint reference ``q_r`` (rad), (n,)."""

    integral: Vector
    q_r: Vector


#: bisection steps of the singularity guard, and its finite-difference step (rad)
GUARD_STEPS = 12
GRADIENT_STEP = 1e-6
#: the joint step (rad) that leaves a singular configuration where the reference stalls
ESCAPE_STEP = 0.01


@njit
def task_work(n, m):
    """Scratch arrays of `task_torque`."""
    return (np.empty((m, n)), np.empty(m), np.empty(m), np.empty((m, m)), np.empty(n),
            np.empty(n), np.empty(n), np.empty(n), np.empty(m), np.empty(m))


@njit
def gram(J, damping, A, n, m):
    """``A = J Jᵀ + λ² I`` (m, m)."""
    for r in range(m):
        for c in range(m):
            e = 0.0
            for i in range(n):
                e += J[r, i] * J[c, i]
            A[r, c] = e + (damping * damping if r == c else 0.0)


@njit
def distance_to_singular(model, q, z, J, A, n, m):
    """``μ = det(G) / (tr(G)/(k−1))^(k−1)`` at ``q`` (m²), with ``G`` the smaller of ``J Jᵀ``
    and ``Jᵀ J`` (k × k): about σ_min(J)² near a singular configuration (at most it), 0 at
    one. ``J`` is left at ``J(q)``."""
    kinematics(model, q, z, J)
    k = m if m <= n else n
    tr = 0.0
    for r in range(k):
        for c in range(k):
            e = 0.0
            if m <= n:
                for i in range(n):
                    e += J[r, i] * J[c, i]
            else:
                for i in range(m):
                    e += J[i, r] * J[i, c]
            A[r, c] = e
        tr += A[r, r]
    if tr <= 0.0 or not cholesky(A, k, 0.0):
        return 0.0
    det = 1.0
    for c in range(k):
        det *= A[c, c] * A[c, c]
    return det / (tr / (k - 1)) ** (k - 1) if k > 1 else det


@njit
def _error_at(model, q, xr, z, J, m):
    """‖x_r − Z(q)‖."""
    kinematics(model, q, z, J)
    e = 0.0
    for c in range(m):
        e += (xr[c] - z[c]) ** 2
    return math.sqrt(e)


@njit
def task_torque(model, q, v, f_h, f_e, theta, state, K_tc, K_tic, damping, max_speed, K_md,
                K_mp, dt, q_ref, work, tau, n, m):
    """``T_m`` into ``tau``; ``state`` ``[∫e (m), q_r (n)]`` updated in place; ``n`` joints,
    ``m`` task axes (the module's docstring gives the law and its guards). Returns the share
    of the reference step taken; a step limited by ``v_max`` or the guard sets the integral
    back (``limited``)."""
    J, z, dx, A, u, a_m, q_c, g, xr, w = work
    for c in range(m):
        state[c] = state[c] + dt * (f_h[c] - f_e[c])
    # x_r = Z(q_ref) + K_tc e + K_tic ∫e, and Δx = x_r − Z(q_r)
    kinematics(model, q_ref, xr, J)
    kinematics(model, state[m:], z, J)
    norm = 0.0
    for c in range(m):
        xr[c] = xr[c] + K_tc * (f_h[c] - f_e[c]) + K_tic * state[c]
        dx[c] = xr[c] - z[c]
        norm += dx[c] * dx[c]
    # a reference step of at most v_max dt: bounded joint motion under any force estimate
    norm = math.sqrt(norm)
    limited = norm > max_speed * dt
    if limited:
        for c in range(m):
            dx[c] = dx[c] * (max_speed * dt / norm)
        norm = max_speed * dt
    # Δq = Jᵀ (J Jᵀ + λ² I)⁻¹ Δx at q_r (J is J(q_r) here)
    gram(J, damping, A, n, m)
    if not cholesky(A, m):
        share = 0.0
    else:
        cholesky_solve(A, dx, m)
        mtv(J, dx, u, m, n)
        mv(J, u, w, m, n)
        moved = math.sqrt(np.sum(w * w))
        mu_r = distance_to_singular(model, state[m:], z, J, A, n, m)
        if mu_r < 0.25 * damping * damping and moved < 0.5 * norm:
            _escape(model, state[m:], u, xr, damping, z, J, A, q_c, g, w, n, m)
        # the guard: never closer to a singular configuration than (λ/2)², or than q_r is
        floor = min(0.25 * damping * damping, mu_r)
        share = 1.0
        for i in range(n):
            q_c[i] = state[m + i] + u[i]
        if distance_to_singular(model, q_c, z, J, A, n, m) < floor:
            limited = True
            _project(model, state[m:], u, mu_r, max_speed * dt, z, J, A, q_c, g, w, n, m)
            for i in range(n):
                q_c[i] = state[m + i] + u[i]
            if distance_to_singular(model, q_c, z, J, A, n, m) < floor:
                lo, hi = 0.0, 1.0
                for _ in range(GUARD_STEPS):
                    mid = 0.5 * (lo + hi)
                    for i in range(n):
                        q_c[i] = state[m + i] + mid * u[i]
                    if distance_to_singular(model, q_c, z, J, A, n, m) >= floor:
                        lo = mid
                    else:
                        hi = mid
                share = lo
        for i in range(n):
            state[m + i] = state[m + i] + share * u[i]
        if limited and K_tic > 0.0:
            # back-calculation: x_r ← Z(q_r), the integral holding no wind-up against the
            # speed limit or the guard
            kinematics(model, q_ref, dx, J)
            kinematics(model, state[m:], z, J)
            for c in range(m):
                state[c] = (z[c] - dx[c] - K_tc * (f_h[c] - f_e[c])) / K_tic
    # (13a) about q_r, then (11)
    for i in range(n):
        g[i] = state[m + i] - q[i]
    hold_accel(K_md, K_mp, v, g, u, a_m, n)
    jacobian(model, q, J)
    master_output(model, q, v, a_m, theta, f_h, J, u, tau, n, m)
    return share


@njit
def _free_direction(model, q_r, i, damping, z, J, A, w, d, n, m):
    """``d`` ← ``(I − Jᵀ (J Jᵀ + λ² I)⁻¹ J) e_i`` at ``q_r``: joint ``i``'s motion without its
    first-order motion of Z. Returns its length."""
    kinematics(model, q_r, z, J)
    gram(J, damping, A, n, m)
    cholesky(A, m)
    for c in range(m):
        w[c] = J[c, i]
    cholesky_solve(A, w, m)
    mtv(J, w, d, m, n)
    size = 0.0
    for j in range(n):
        d[j] = (1.0 if j == i else 0.0) - d[j]
        size += d[j] * d[j]
    return math.sqrt(size)


@njit
def _escape(model, q_r, u, xr, damping, z, J, A, q_c, d, w, n, m):
    """A step stalled at a singular configuration (it barely moves Z): add the joint
    direction of ``ESCAPE_STEP`` rad without first-order motion of Z (`_free_direction`)
    that brings Z(q_r + u) closest to x_r; the positive one on a tie (within 1e-6), so that
    rounding never chooses the elbow."""
    for i in range(n):
        q_c[i] = q_r[i] + u[i]
    best = _error_at(model, q_c, xr, z, J, m)
    pick, sign = -1, 0.0
    for i in range(n):
        size = _free_direction(model, q_r, i, damping, z, J, A, w, d, n, m)
        if size < 1e-12:
            continue
        for s in (1.0, -1.0):
            for j in range(n):
                q_c[j] = q_r[j] + u[j] + s * ESCAPE_STEP * d[j] / size
            err = _error_at(model, q_c, xr, z, J, m)
            if err < best * (1.0 - 1e-6):
                best, pick, sign = err, i, s
    if pick >= 0:
        size = _free_direction(model, q_r, pick, damping, z, J, A, w, d, n, m)
        for j in range(n):
            u[j] = u[j] + sign * ESCAPE_STEP * d[j] / size


@njit
def _project(model, q_r, u, mu_r, limit, z, J, A, q_c, g, w, n, m):
    """``u`` without its part along which μ falls (μ's gradient by forward differences), its
    end-effector motion at most ``limit`` (to first order): a singular point is gone round
    rather than stopped at."""
    gg, gu = 0.0, 0.0
    for i in range(n):
        for j in range(n):
            q_c[j] = q_r[j]
        q_c[i] = q_c[i] + GRADIENT_STEP
        g[i] = (distance_to_singular(model, q_c, z, J, A, n, m) - mu_r) / GRADIENT_STEP
        gg += g[i] * g[i]
        gu += g[i] * u[i]
    if gu >= 0.0 or gg <= 0.0:
        return
    for i in range(n):
        u[i] = u[i] - (gu / gg) * g[i]
    kinematics(model, q_r, z, J)
    mv(J, u, w, m, n)
    norm = math.sqrt(np.sum(w * w))
    if norm > limit:
        for i in range(n):
            u[i] = u[i] * (limit / norm)


class MasterTaskController:
    """Task-space admittance on the master: the estimated environment force follows the
    operator's without winding the arm through a singular configuration."""

    def __init__(self, model: ManipulatorModel, gains: TaskGains, dt: float,
                 q_ref: Vector | None = None):
        self.model = model
        self.gains = gains
        self.dt = dt
        self.q_ref = np.zeros(model.nq) if q_ref is None else np.asarray(q_ref, dtype=float)
        n = model.nq
        check_shapes("MasterTaskController", K_md=(gains.K_md, (n, n)),
                     K_mp=(gains.K_mp, (n, n)), q_ref=(self.q_ref, (n,)))
        self._torque = driver_for(task_torque, model)

    def init(self) -> TaskState:
        """Zero integral; the joint reference at ``q_ref``."""
        return TaskState(np.zeros(self.model.n_task), self.q_ref.copy())

    def step(self, state: TaskState, t: float, est: ForceEstimate,
             packet: SlaveToMaster) -> tuple[TaskState, Vector]:
        """The torque ``T_m`` to hold over ``[t, t + dt)``, from the master's estimate and the
        slave's last delivered ``f̂_e``."""
        if packet.effort is not None:
            raise ValueError("the task law needs the slave's f̂_e (channel.method = none)")
        g, model, m = self.gains, self.model, self.model.n_task
        x = np.concatenate([state.integral, state.q_r])
        tau = np.empty(model.nq)
        self._torque(model.params, est.q, est.v, est.f, np.ascontiguousarray(packet.f_e),
                     est.theta, x, float(g.K_tc), float(g.K_tic), float(g.damping),
                     float(g.max_speed), g.K_md, g.K_mp, float(self.dt), self.q_ref,
                     task_work(model.nq, m), tau, model.nq, m)
        return TaskState(x[:m], x[m:]), tau


__all__ = ["TASK_GAINS", "MasterTaskController", "TaskGains", "TaskState", "task_torque",
           "task_work"]
