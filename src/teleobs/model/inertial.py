"""Inertial data a physical arm can have, checked when a URDF model is built.

A link's mass is finite and ≥ 0, its rotational inertia (about its centre of mass) symmetric
positive semi-definite and within the triangle inequality of its principal moments, and a
massless link has none. A massless link is legal (fixed frames, dummy links between joints);
the arm's mass matrix at q = 0 must then still be positive definite, which Pinocchio does not
check (its forward dynamics return inf or nan, and a run "diverges at 0.0").
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

#: relative tolerance of the triangle inequality and of definiteness (URDF values are often
#: rounded to 6 digits)
TOLERANCE = 1e-6


def inertial_problem(model: pin.Model) -> str | None:
    """Why ``model``'s inertial data are not physical (one line naming the link), or None."""
    links = {f.parentFrame: f.name for f in model.frames if f.type == pin.FrameType.BODY}
    # a fixed link's own inertia sits on its joint's frame (Pinocchio merges it into the body)
    for k, frame in enumerate(model.frames):
        if frame.type == pin.FrameType.FIXED_JOINT and _nonzero(frame.inertia):
            why = _link_problem(frame.inertia)
            if why:
                return f"link {short_name(links.get(k, frame.name))}: {why}"
    for i in range(1, model.njoints):
        k = model.getFrameId(model.names[i], pin.FrameType.JOINT)
        why = _link_problem(model.inertias[i])
        if why:
            return f"link {short_name(links.get(k, model.names[i]))}: {why}"
    return _singular(model)


def _nonzero(inertia: pin.Inertia) -> bool:
    return bool(np.any(inertia.toDynamicParameters() != 0.0))


def _link_problem(inertia: pin.Inertia) -> str | None:
    mass, lever, rot = float(inertia.mass), np.asarray(inertia.lever), np.asarray(inertia.inertia)
    if not (np.isfinite(mass) and np.all(np.isfinite(lever)) and np.all(np.isfinite(rot))):
        return f"inertial data not finite (mass {mass:g})"
    if mass < 0.0:
        return f"mass {mass:g} kg, below 0"
    moments = np.linalg.eigvalsh(0.5 * (rot + rot.T))
    scale = float(np.abs(moments).max())
    if mass == 0.0 and scale > 0.0:
        return "mass 0 with a rotational inertia (a massless link has none)"
    if moments[0] < -TOLERANCE * scale:
        return (f"inertia not positive semi-definite (principal moments "
                f"{', '.join(f'{x:.3g}' for x in moments)} kg·m²)")
    if moments[0] + moments[1] < moments[2] * (1.0 - TOLERANCE):
        return (f"principal moments {', '.join(f'{x:.3g}' for x in moments)} kg·m² break the "
                "triangle inequality (no body has them)")
    return None


def _singular(model: pin.Model) -> str | None:
    """The mass matrix at q = 0 not positive definite: name a joint that moves nothing."""
    data = model.createData()
    upper = pin.crba(model, data, pin.neutral(model))
    M = np.triu(upper) + np.triu(upper, 1).T
    eig = np.linalg.eigvalsh(M)
    if eig[0] > 1e-12 * max(float(eig[-1]), 0.0):
        return None
    j = int(np.argmin(np.diag(M)))
    return (f"the mass matrix at q = 0 is singular (smallest eigenvalue {eig[0]:.3g}): joint "
            f"{short_name(model.names[j + 1])} moves no inertia; give the links it moves a mass "
            "and an inertia")


def short_name(name: str) -> str:
    """A name from a URDF for a one-line message: quoted, escaped, at most 40 characters."""
    text = repr(name)
    return text if len(text) <= 40 else text[:37] + "..."


__all__ = ["TOLERANCE", "inertial_problem", "short_name"]
