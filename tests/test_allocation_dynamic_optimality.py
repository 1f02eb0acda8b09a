"""The dynamic allocator's per-step CLF-CBF QP is solved, not only kept feasible.

Oracle: the same per-step problem, ``min 1/2 |v - v_nom|_W^2 + c/2 |B v - tau|_Q^2`` (``Q``
the allocator's default load-error weights, `gnc.allocation._core.load_error_weights`,
written here from the thruster positions) over the
product of each thruster's set (fixed: the rate and CBF interval; azimuth: the CBF disc, the
rate box and the slew cone's two half-planes), written in cvxpy and solved by clarabel, with
the problem data (``v_nom``, the previous forces, the disc radius and the cone rays) read from
the allocator's own pre-processing sub-Functions at each sample of a closed-loop run on its own
state (C/S Voyager with the bundle's allocator options: the rate box and the slew cone bind in
most samples).
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import pytest

from gnc.allocation import dynamic as dyn
from gnc.allocation._core import Layout
from gnc.allocation.config import DynamicConfig
from gnc.bundles import DEFAULT_DYNAMIC_ALLOCATOR
from gnc.models import fleet

DT = 0.02


def _q(lay: Layout) -> np.ndarray:
    """Load-error weights: 1 on surge and sway, 1/l^2 on yaw (l: RMS horizontal arm [m])."""
    r = np.array([t.position[:2] for t in lay.thrusters])
    return np.array([1.0, 1.0, 1.0 / np.mean(np.sum(r**2, axis=1))])


def _reference(lay: Layout, cfg: DynamicConfig):
    """Parametrised cvxpy problem of one step and a function setting its parameters."""
    nf, nt = lay.nf, lay.nt
    U = dyn._rates(lay, cfg)
    lam_h = cfg.dt / cfg.rho
    slewed = [i for i, t in enumerate(lay.thrusters) if dyn.slew_half_width(t, cfg.dt)]
    v, vn, tau = cp.Variable(nf), cp.Parameter(nf), cp.Parameter(nt)
    cons, par = [], {}
    for i, (t, sl) in enumerate(zip(lay.thrusters, lay.slices, strict=True)):
        if t.kind == "azimuth":
            F, R = cp.Parameter(2), cp.Parameter(nonneg=True)
            a, b = cp.Parameter(2), cp.Parameter(2)
            par[i] = (F, R, a, b)
            cons += [cp.norm(v[sl], 2) <= R, cp.abs(v[sl] - F) <= U[i] * cfg.dt]
            cons += [a @ v[sl] >= 0, b @ v[sl] >= 0]
        else:
            lo, hi = cp.Parameter(), cp.Parameter()
            par[i] = (lo, hi)
            cons += [v[sl] >= lo, v[sl] <= hi]
    c = cfg.tracking_weight
    obj = 0.5 * cp.sum(cp.multiply(lay.w_f, cp.square(v - vn)))
    obj = obj + 0.5 * c * cp.sum(cp.multiply(_q(lay), cp.square(lay.B @ v - tau)))
    prob = cp.Problem(cp.Minimize(obj), cons)

    def solve(vn_a, xi_a, tau_a, geo_a, cone_a) -> float:
        vn.value, tau.value = vn_a, tau_a
        at = 0
        for i, (t, sl) in enumerate(zip(lay.thrusters, lay.slices, strict=True)):
            F = xi_a[sl]
            if t.kind == "azimuth":
                R, a, b = geo_a[at], np.zeros(2), np.zeros(2)
                at += 26 + (4 if i in slewed else 0)
                if i in slewed:
                    active, empty, u_lo, u_hi = np.split(
                        cone_a[6 * slewed.index(i) : 6 * slewed.index(i) + 6], [1, 2, 4]
                    )
                    R = 0.0 if empty[0] > 0.5 else R
                    if active[0] > 0.5:  # cross(u_lo, v) >= 0, cross(v, u_hi) >= 0
                        a, b = np.array([-u_lo[1], u_lo[0]]), np.array([u_hi[1], -u_hi[0]])
                for p, x in zip(par[i], (F, max(R, 0.0), a, b), strict=True):
                    p.value = x
            else:
                f_lo = t.force_min_N if t.kind == "fixed" else -t.force_max_N
                par[i][0].value = max(F[0] - U[i] * cfg.dt, F[0] - lam_h * (F[0] - f_lo))
                par[i][1].value = min(F[0] + U[i] * cfg.dt, F[0] + lam_h * (t.force_max_N - F[0]))
        prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
        return float(prob.value)

    return solve


@pytest.mark.filterwarnings("ignore:Solution may be inaccurate")  # clarabel at 1e-12 gaps
def test_steps_solve_the_per_step_qp() -> None:
    params = fleet.load("voyager")
    cfg = DynamicConfig(dt=DT, **dict(DEFAULT_DYNAMIC_ALLOCATOR))
    f = dyn.dynamic_function(params, cfg)
    lay = Layout(params, cfg.dof, cfg.thrust_weight)
    sub = {n: f.find_function(n) for n in ("dyn_pinv", "dyn_pre", "dyn_geometry")}
    solve = _reference(lay, cfg)
    W, B, c, Q = lay.w_f, lay.B, cfg.tracking_weight, _q(lay)
    state = np.zeros(f.size1_in(0))
    ones = np.ones(f.size1_in(4))
    gaps = []
    for k in range(300):  # demands that keep the rate box and the slew cones binding
        t = k * DT
        tau = np.array([0.6 * np.sin(0.8 * t), 0.5 * np.cos(0.5 * t), 0.15 * np.sin(1.1 * t)])
        ins = [state, tau, np.zeros(3), 0.0, ones]
        out = f(*ins)
        vn, _m, _z, _e, _xd, xi, tt, *rest = sub["dyn_pre"](*ins, *sub["dyn_pinv"](ones))
        geo = sub["dyn_geometry"](xi, *rest[2:])
        vn, xi, tt, geo, cone = (np.asarray(x, float).ravel() for x in (vn, xi, tt, geo, rest[2]))
        v = np.asarray(out[1], float).ravel()
        j = 0.5 * np.sum(W * (v - vn) ** 2) + 0.5 * c * np.sum(Q * (B @ v - tt) ** 2)
        j_ref = solve(vn, xi, tt, geo, cone)
        gaps.append((j - j_ref) / (1.0 + j_ref))
        state = np.asarray(out[0], float).ravel()
    gaps = np.array(gaps)
    assert gaps.min() > -1e-7  # never better than the optimum: the oracle is the same problem
    # the dual Newton this replaced (four damped steps) left 24 % of these samples above 1e-7
    # and a 95th percentile of 0.52 (checked: this test fails on it)
    # (measured: 100 % within 1e-7, 95th percentile 1e-14, worst 4.6e-13 from the projected
    # unconstrained optimum; 98.7 %, 4e-14 and 0.023 from the last multiplier's dual point,
    # which fails the bounds below)
    assert np.mean(gaps <= 1e-7) >= 0.99, np.percentile(gaps, [50, 80, 95])
    assert np.percentile(gaps, 95) <= 1e-6 and gaps.max() <= 1e-6, gaps.max()
