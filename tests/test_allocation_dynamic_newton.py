"""The dynamic allocator's structured Newton solve (Woodbury, `newton_direction`) gives the
dense solve's step to round-off.

Oracle: ``numpy.linalg.solve`` of the dense Newton matrix ``I - J (I - gamma H)``,
``H = W + B^T c Q B``, on generalised Jacobians of every kind the projections produce (box
corner, edge and interior, disc boundary, cone ray, zero, a failed thruster's scaled block),
on the fleet's layouts (fixed, vectored and azimuth thrusters; nf = 5 to 12).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest

from gnc.allocation._core import Layout
from gnc.allocation.config import DynamicConfig
from gnc.allocation.dynamic import newton_direction
from gnc.models import fleet


def _block(rng: np.random.Generator, n: int) -> np.ndarray:
    """A random projection Jacobian of an ``n``-force set (symmetric, eigenvalues in [0, 1])."""
    if n == 1:
        return np.array([[float(rng.integers(0, 2))]])
    kind = rng.integers(0, 5)
    if kind == 0:  # box: corner, edge or interior
        return np.diag(rng.integers(0, 2, 2).astype(float))
    a = rng.uniform(-np.pi, np.pi)
    u = np.array([np.cos(a), np.sin(a)])
    if kind == 1:  # disc boundary: (R / |p|) (I - n n^T), R < |p|
        t = np.array([-u[1], u[0]])
        return rng.uniform(0.05, 1.0) * np.outer(t, t)
    if kind == 2:  # cone ray: u u^T
        return np.outer(u, u)
    if kind == 3:  # a thruster at partial health: the block times m in [0, 1]
        return rng.uniform(0.0, 1.0) * np.outer(u, u)
    return np.zeros((2, 2))


@pytest.mark.parametrize("vessel", ["voyager", "enterprise", "drillship", "saucer"])
def test_structured_newton_step_equals_dense_solve(vessel: str) -> None:
    cfg = DynamicConfig()
    lay = Layout(fleet.load(vessel), 3, (1.0,) * len(fleet.load(vessel).thrusters))
    q = cfg.tracking_weight * lay.tau_weight
    H = np.diag(lay.w_f) + lay.B.T @ np.diag(q) @ lay.B
    gamma = 1.0 / np.linalg.eigvalsh(H).max()
    J_s = [ca.SX.sym(f"J{i}", sl.stop - sl.start, sl.stop - sl.start) for i, sl in
           enumerate(lay.slices)]  # fmt: skip
    r_s = ca.SX.sym("r", lay.nf)
    f = ca.Function("d", [r_s, *J_s], [newton_direction(J_s, r_s, lay, gamma, q)])
    rng = np.random.default_rng(12)
    worst = 0.0
    for _ in range(300):
        blocks = [_block(rng, sl.stop - sl.start) for sl in lay.slices]
        J = np.zeros((lay.nf, lay.nf))
        for sl, b in zip(lay.slices, blocks, strict=True):
            J[sl, sl] = b
        r = rng.normal(size=lay.nf) * lay.f_scale
        N = np.eye(lay.nf) - J @ (np.eye(lay.nf) - gamma * H)
        dense = np.linalg.solve(N, r)
        got = np.asarray(f(r, *blocks)).ravel()
        scale = np.linalg.cond(N) * np.abs(dense).max()
        worst = max(worst, float(np.abs(got - dense).max() / scale))
    assert worst < 1e-13, worst
