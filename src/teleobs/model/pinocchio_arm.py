r"""Any serial arm from a URDF, through Pinocchio, behind the `ManipulatorModel` interface.

The inertial parameters the observers estimate are an affine function of ``θ`` (p,)::

    π(θ) = π0 + B θ        π: Pinocchio's 10 standard parameters per link, (10n,)
                           [m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz]

(inertia about the joint frame's origin), so the dynamics stay linear in ``θ`` and
``∂τ/∂θ = Y(q, v, a) B`` with Y from ``pinocchio.computeJointTorqueRegressor``. Two
parameterisations are built here: `payload_parameters` (θ = the mass of a point payload at a
fixed place in the tool frame, the links as the URDF says) and `planar_point_masses` (the
paper's ``θ = [m1 l1², m2 l2²]``).

Task space: the position of the tool frame's origin in world axes, restricted to ``axes``;
``J`` is the matching rows of its ``LOCAL_WORLD_ALIGNED`` frame Jacobian. ``∂(Jᵀ f)/∂q`` is
analytic for revolute joints: with ``z_k`` the joint axes and ``J_k`` the Jacobian columns
(world axes), ``∂J_i/∂q_j = z_min(i,j) × J_max(i,j)``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .._types import Matrix, Vector
from .base import DynamicsDerivatives

_REVOLUTE = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


def _sym(upper: Matrix) -> Matrix:
    # Pinocchio fills the upper triangle of M and M⁻¹ only
    return np.triu(upper) + np.triu(upper, 1).T


class PinocchioArm:
    """A Pinocchio-backed `ManipulatorModel` (module docstring).

    Parameters
    ----------
    model : a ``pinocchio.Model`` of a serial arm with revolute joints (it is copied).
    tool_frame : name of the frame whose origin is the end effector.
    axes : world axes of the task space (0 x, 1 y, 2 z).
    B, pi0 : the parameterisation ``π(θ) = π0 + B θ``, (10n, p) and (10n,).
    gravity : world gravity acceleration (3,), m/s².
    """

    def __init__(self, model: pin.Model, tool_frame: str, axes: tuple[int, ...], B: Matrix,
                 pi0: Vector, gravity: Vector):
        self.model = model.copy()
        names = [j.shortname() for j in self.model.joints][1:]
        if any(n not in _REVOLUTE for n in names):
            raise ValueError(f"only revolute joints are supported, got {names}")
        if not self.model.existFrame(tool_frame):
            frames = [f.name for f in self.model.frames]
            raise ValueError(f"no frame {tool_frame!r} in the model; it has {frames}")
        self.model.gravity = pin.Motion(np.asarray(gravity, float), np.zeros(3))
        self.data = self.model.createData()
        self.fid = self.model.getFrameId(tool_frame)
        self.axes = tuple(int(a) for a in axes)
        n = self.model.nv
        self.B = np.asarray(B, dtype=float).reshape(10 * n, -1)
        self.pi0 = np.asarray(pi0, dtype=float).reshape(10 * n)
        # links whose inertia depends on θ (the others keep π0 once and for all)
        self._links = [j for j in range(n) if np.any(self.B[10 * j:10 * j + 10])]
        for j in range(n):
            self.model.inertias[j + 1] = pin.Inertia.FromDynamicParameters(
                self.pi0[10 * j:10 * j + 10])
        self._theta: Vector | None = None

    # -- sizes -------------------------------------------------------------------------------

    @property
    def nq(self) -> int:
        """Number of joints."""
        return int(self.model.nv)

    @property
    def n_task(self) -> int:
        """Number of task axes."""
        return len(self.axes)

    @property
    def n_theta(self) -> int:
        """Number of estimated parameters."""
        return int(self.B.shape[1])

    def _set(self, theta: Vector) -> None:
        if self._theta is not None and np.array_equal(theta, self._theta):
            return
        pi = self.pi0 + self.B @ theta
        for j in self._links:
            self.model.inertias[j + 1] = pin.Inertia.FromDynamicParameters(pi[10 * j:10 * j + 10])
        self._theta = np.array(theta, dtype=float)

    # -- kinematics --------------------------------------------------------------------------

    def forward_kinematics(self, q: Vector) -> Vector:
        """Tool-frame origin, world axes ``axes`` (m)."""
        pin.framesForwardKinematics(self.model, self.data, q)
        return self.data.oMf[self.fid].translation[list(self.axes)].copy()

    def _frame_jacobian(self, q: Vector) -> Matrix:
        # (6, n): linear rows 0-2, angular rows 3-5, world-aligned at the tool-frame origin
        return pin.computeFrameJacobian(self.model, self.data, q, self.fid,
                                        pin.LOCAL_WORLD_ALIGNED)

    def jacobian(self, q: Vector) -> Matrix:
        """``∂Z/∂q`` (m, n)."""
        return self._frame_jacobian(q)[list(self.axes), :].copy()

    def jacobian_transpose_derivative(self, q: Vector, f: Vector) -> Matrix:
        """``∂(J(q)ᵀ f)/∂q`` at fixed world-frame ``f`` (module docstring), (n, n)."""
        J6 = self._frame_jacobian(q)
        fw = np.zeros(3)
        fw[list(self.axes)] = f
        lin, z = J6[:3], J6[3:]
        n = self.nq
        # D[i, j] = fᵀ (z_a × J_b), a = min(i, j), b = max(i, j)
        cross = np.cross(z.T[:, None, :], lin.T[None, :, :]) @ fw  # [a, b] = fᵀ (z_a × J_b)
        upper = np.triu(cross)
        D = upper + np.triu(upper, 1).T
        return D.reshape(n, n)

    # -- dynamics ----------------------------------------------------------------------------

    def mass_matrix(self, q: Vector, theta: Vector) -> Matrix:
        """``M(q, θ)`` by CRBA."""
        self._set(theta)
        return _sym(pin.crba(self.model, self.data, q))

    def coriolis_matrix(self, q: Vector, v: Vector, theta: Vector) -> Matrix:
        """Pinocchio's Christoffel-consistent ``C(q, v, θ)``."""
        self._set(theta)
        return pin.computeCoriolisMatrix(self.model, self.data, q, v).copy()

    def gravity(self, q: Vector, theta: Vector) -> Vector:
        """``g(q, θ)``."""
        self._set(theta)
        return pin.computeGeneralizedGravity(self.model, self.data, q).copy()

    def forward_dynamics(self, q: Vector, v: Vector, tau: Vector, theta: Vector) -> Vector:
        """``a`` by ABA."""
        self._set(theta)
        return pin.aba(self.model, self.data, q, v, tau).copy()

    def inverse_dynamics(self, q: Vector, v: Vector, a: Vector, theta: Vector) -> Vector:
        """``τ`` by RNEA."""
        self._set(theta)
        return pin.rnea(self.model, self.data, q, v, a).copy()

    def regressor(self, q: Vector, v: Vector, a: Vector) -> Matrix:
        """``∂τ/∂θ = Y(q, v, a) B`` (n, p); ``τ = Y(q, v, a) (π0 + B θ)``."""
        Y = pin.computeJointTorqueRegressor(self.model, self.data, q, v, a)
        return Y @ self.B

    def forward_dynamics_derivatives(self, q: Vector, v: Vector, tau: Vector,
                                     theta: Vector) -> DynamicsDerivatives:
        """ABA and ``computeABADerivatives``; ``∂a/∂θ = −M⁻¹ Y B``."""
        self._set(theta)
        pin.computeABADerivatives(self.model, self.data, q, v, tau)
        a = self.data.ddq.copy()
        minv = _sym(self.data.Minv)
        return DynamicsDerivatives(a=a, da_dq=self.data.ddq_dq.copy(),
                                   da_dv=self.data.ddq_dv.copy(), da_dtau=minv,
                                   da_dtheta=-minv @ self.regressor(q, v, a))


def link_parameters(model: pin.Model) -> Vector:
    """The URDF's standard parameters of every link, (10n,)."""
    return np.concatenate([model.inertias[j].toDynamicParameters()
                           for j in range(1, model.njoints)])


def point_mass_parameters(lever: Vector) -> Vector:
    """Standard parameters of a unit point mass at ``lever`` (m) in its link's joint frame."""
    return pin.Inertia(1.0, np.asarray(lever, float), np.zeros((3, 3))).toDynamicParameters()


def payload_parameters(model: pin.Model, tool_frame: str,
                       offset: Vector = (0.0, 0.0, 0.0)) -> tuple[Matrix, Vector]:
    """``(B, π0)`` for θ = [payload mass] (kg): a point mass at ``offset`` (m) in the tool
    frame, carried by the tool frame's joint; the links as the URDF says."""
    frame = model.frames[model.getFrameId(tool_frame)]
    j = frame.parentJoint  # joint index (1-based)
    lever = frame.placement.act(np.asarray(offset, float))
    B = np.zeros((10 * model.nv, 1))
    B[10 * (j - 1):10 * j, 0] = point_mass_parameters(lever)
    return B, link_parameters(model)


def planar_point_masses(link_lengths: tuple[float, float]) -> tuple[Matrix, Vector]:
    """``(B, π0)`` for the paper's ``θ = [m1 l1², m2 l2²]``: massless links, point masses at
    their ends (x of each link frame)."""
    B = np.zeros((20, 2))
    for j, length in enumerate(link_lengths):
        B[10 * j:10 * j + 10, j] = point_mass_parameters((length, 0.0, 0.0)) / length**2
    return B, np.zeros(20)


__all__ = ["PinocchioArm", "link_parameters", "payload_parameters", "planar_point_masses",
           "point_mass_parameters"]
