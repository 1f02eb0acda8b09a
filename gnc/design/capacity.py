"""Pure-axis load capacity of a thruster layout (a design-time number, not an allocator).

For each DOF of ``tau = [X, Y, N]`` the largest load reachable with the other two held at zero,
solved as a small conic programme (cvxpy + clarabel) over the thruster forces:

- fixed: ``f`` in ``[force_min_N, force_max_N]`` along ``direction``;
- azimuth: ``(Fx, Fy)`` with ``|F| <= force_max_N``;
- vectored: ``|Fx|, |Fy| <= force_max_N``.

``N = x Fy - y Fx`` for a thruster at body position ``(x, y)``. The capacity is the smaller of
the positive and negative directions.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from gnc.errors import ParameterError
from gnc.models.params import VesselParams

if TYPE_CHECKING:
    import cvxpy as cp

__all__ = ["load_capacity"]


def _load_terms(params: VesselParams) -> tuple[list[cp.Expression], list[cp.Constraint]]:
    import cvxpy as cp  # imported here: only design-time code needs it

    X, Y, N, cons = [], [], [], []
    for t in params.thrusters:
        x, y = float(t.position[0]), float(t.position[1])
        if t.kind == "fixed":
            f = cp.Variable()
            dx, dy = float(t.direction[0]), float(t.direction[1])
            cons += [f >= t.force_min_N, f <= t.force_max_N]
            fx, fy = dx * f, dy * f
        else:
            F = cp.Variable(2)
            if t.kind == "azimuth":
                cons.append(cp.norm(F, 2) <= t.force_max_N)
            else:
                cons.append(cp.norm(F, "inf") <= t.force_max_N)
            fx, fy = F[0], F[1]
        X.append(fx)
        Y.append(fy)
        N.append(x * fy - y * fx)
    return [cp.sum(cp.hstack(X)), cp.sum(cp.hstack(Y)), cp.sum(cp.hstack(N))], cons


def load_capacity(params: VesselParams) -> np.ndarray:
    """Pure-axis capacity ``[X_max, Y_max, N_max]`` [N, N, N m] of the vessel's thrusters.

    Raises
    ------
    ParameterError
        If the vessel has no thrusters or an axis has no capacity.

    Examples
    --------
    >>> from gnc.models import fleet
    >>> bool(abs(load_capacity(fleet.load("voyager"))[0] - 2.0) < 1e-5)
    True
    """
    import cvxpy as cp

    if not params.thrusters:
        raise ParameterError(f"{params.name}: no thrusters, cannot compute a load capacity")
    cap = np.zeros(3)
    for i in range(3):
        vals = []
        for sign in (1.0, -1.0):
            tau, cons = _load_terms(params)
            others = [tau[j] == 0 for j in range(3) if j != i]
            prob = cp.Problem(cp.Maximize(sign * tau[i]), cons + others)
            prob.solve(solver=cp.CLARABEL)
            if prob.status not in ("optimal", "optimal_inaccurate"):
                raise ParameterError(f"{params.name}: capacity LP for DOF {i} is {prob.status}")
            vals.append(float(prob.value))
        cap[i] = min(vals)
    if np.any(cap <= 1e-9):
        raise ParameterError(f"{params.name}: thrusters give no capacity in some DOF: {cap}")
    return cap
