r"""The agents' forces as one compiled kernel (the only place they are written), called by the
readable agents and by every plant driver.

``agent_force(kind, params, t, z, zdot, out, m)``: the end-effector force (N) at time ``t`` on an
end effector at ``z`` moving at ``zdot``, for

- `FILTERED_STEP`, ``params = [ω, A₁ … A_m]``: ``f_h = A (1 − e^{−ωt} (1 + ωt))`` (4.3.1);
- `SPRING`, ``params = [k, rest₁ … rest_m]``: ``f_e = k (z − rest)``;
- `WALL`, ``params = [k, point₁ … point_m, normal₁ … normal_m]`` (unit normal into the wall):
  ``f_e = k max(0, (z − point)·n) n``.
"""

from __future__ import annotations

import math

from .._jit import njit

FILTERED_STEP, SPRING, WALL = 0, 1, 2


@njit(inline="always")
def agent_force(kind, params, t, z, zdot, out, m):
    """The force of agent ``kind`` into ``out`` (m,) (module docstring)."""
    if kind == FILTERED_STEP:
        wt = params[0] * max(t, 0.0)
        s = 1.0 - math.exp(-wt) * (1.0 + wt)
        for i in range(m):
            out[i] = params[1 + i] * s
    elif kind == SPRING:
        for i in range(m):
            out[i] = params[0] * (z[i] - params[1 + i])
    elif kind == WALL:
        depth = 0.0
        for i in range(m):
            depth += (z[i] - params[1 + i]) * params[1 + m + i]
        for i in range(m):
            out[i] = params[0] * max(depth, 0.0) * params[1 + m + i]
    else:
        # not a ValueError: the loops take those for numerical trouble (a divergence); this is a bug
        raise NotImplementedError("unknown agent kind: agent_force has no such law")


__all__ = ["FILTERED_STEP", "SPRING", "WALL", "agent_force"]
