"""QP allocation with rate box + slew cone + forbidden sectors: the optimum, not only feasibility.

Oracle: the same per-step convex problem (polygon, rate box around the previous forces, the
two half-planes of the per-step angle cone built independently from the documented rule) in
cvxpy, solved by clarabel, then polished to an exact KKT point (the equality QP of its active
set, accepted only if it satisfies the KKT conditions); and the polygon projection of
`gnc.allocation._halfplanes` against clarabel with its kinks checked by evaluation.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import cvxpy as cp
import numpy as np
import pytest

from gnc.allocation import QpAllocator, QpConfig
from gnc.allocation._cone import cone_lines
from gnc.allocation._core import allowed_pieces, load_error_weights
from gnc.allocation._halfplanes import box_lines, polygon_lines, project_halfplanes
from gnc.allocation.qp import polygon_normals, qp_problem_data
from gnc.models import fleet

SECTORS = ((2.0, 2.8), (-2.0, -1.2))  # (start, end) [rad], counter-clockwise
SLEW, RATE, DT = 2.0, 0.5, 0.1  # rad/s, N/s, s
AZ = {1: slice(1, 3), 2: slice(3, 5)}  # voyager: tunnel, port, starboard
#: (slew, sectors) of the port and starboard azimuths
LAYOUTS = {
    "slew+rate+sectors": ((SLEW, SECTORS), (SLEW, SECTORS)),
    "slew+rate | rate+sectors": ((SLEW, ()), (None, SECTORS)),
}


def _params(layout: str):
    base = fleet.load("voyager")
    th = [dataclasses.replace(base.thrusters[0], rate_limit_N_s=RATE)]
    for k, (slew, sectors) in zip((1, 2), LAYOUTS[layout], strict=True):
        th.append(
            dataclasses.replace(
                base.thrusters[k],
                slew_rate_rad_s=slew,
                actuator=dataclasses.replace(base.thrusters[k].actuator, servo_range_rad=None),
                forbidden_sectors_rad=sectors,
                rate_limit_N_s=RATE,
            )
        )
    return dataclasses.replace(base, thrusters=tuple(th))


def _cone(alpha: float, slew: float | None, sectors) -> tuple[float, float] | None:
    """Oracle cone [lo, hi] from the previous angle alpha: the free arc around alpha split into
    ceil(width / pi) equal pieces, the piece holding alpha, cut by the slew arc."""
    w = None if slew is None else min(slew * DT, np.pi / 2)
    if not sectors:
        return None if w is None else (alpha - w, alpha + w)
    below = min(np.mod(alpha - e + 1e-9, 2 * np.pi) for _, e in sectors) - 1e-9
    above = min(np.mod(s - alpha + 1e-9, 2 * np.pi) for s, _ in sectors) - 1e-9
    lo, width = alpha - below, below + above
    k = int(np.ceil(width / np.pi))
    j = min(max(int(np.floor((alpha - lo) / (width / k))), 0), k - 1)
    lo, hi = lo + j * width / k, lo + (j + 1) * width / k
    return (lo, hi) if w is None else (max(lo, alpha - w), min(hi, alpha + w))


def _inside_sector(a: float, sectors) -> bool:
    """a strictly inside a forbidden sector (by more than 1e-9 rad)."""
    return any(
        1e-9 < np.mod(a - s, 2 * np.pi) < np.mod(e - s, 2 * np.pi) - 1e-9 for s, e in sectors
    )


def _constraints(p, cfg, f_prev, cones):
    """G f <= h: tunnel interval and rate, azimuth polygon, rate box and cone half-planes."""
    normals, ap = polygon_normals(cfg.n_polygon)
    G, h = [], []

    def row(idx, coef, rhs):
        g = np.zeros(5)
        g[idx] = coef
        G.append(g)
        h.append(rhs)

    t0, r = p.thrusters[0], RATE * DT
    row([0], [1.0], t0.force_max_N)
    row([0], [-1.0], -t0.force_min_N)
    row([0], [1.0], f_prev[0] + r)
    row([0], [-1.0], r - f_prev[0])
    for k, sl in AZ.items():
        i = [sl.start, sl.start + 1]
        for n in normals:
            row(i, n, p.thrusters[k].force_max_N * ap)
        for a in range(2):
            row([i[a]], [1.0], f_prev[i[a]] + r)
            row([i[a]], [-1.0], r - f_prev[i[a]])
        if cones[k] is not None:
            lo, hi = cones[k]
            row(i, [np.sin(lo), -np.cos(lo)], 0.0)
            row(i, [-np.sin(hi), np.cos(hi)], 0.0)
    return np.array(G), np.array(h)


def _polish(d, G, h, tau, f0, s0) -> tuple[np.ndarray, bool]:
    """Exact KKT point from clarabel's active set, with a few active-set corrections."""
    B, w, q1, q2 = d["B"], d["w_f"], d["q1"], d["q2"]
    nt, nf = B.shape
    Z, sg = np.abs(s0) <= 1e-7, np.sign(s0)  # zero slacks, signs of the others
    A = (h - G @ f0) <= 1e-7  # active inequalities
    for _ in range(8):
        H = np.diag(np.concatenate([w, q2]))
        c = np.concatenate([np.zeros(nf), np.where(Z, 0.0, q1 * sg)])
        E = np.vstack(
            [
                np.hstack([B, -np.eye(nt)]),
                np.hstack([np.zeros((Z.sum(), nf)), np.eye(nt)[Z]]),
                np.hstack([G[A], np.zeros((A.sum(), nt))]),
            ]
        )
        e = np.concatenate([tau, np.zeros(Z.sum()), h[A]])
        K = np.block([[H, E.T], [E, np.zeros((len(e), len(e)))]])
        rhs = np.concatenate([-c, e])
        sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
        f, s, y = sol[:nf], sol[nf : nf + nt], sol[nf + nt :]
        y_z, y_a = y[nt : nt + Z.sum()], y[nt + Z.sum() :]
        viol = G @ f - h
        if np.abs(K @ sol - rhs).max() > 1e-8:
            return f, False
        if viol.max() > 1e-9:  # add the most violated inequality
            A[np.argmax(viol)] = True
        elif len(y_a) and y_a.min() < -1e-8:  # drop the most negative multiplier
            A[np.flatnonzero(A)[np.argmin(y_a)]] = False
        elif Z.any() and (np.abs(y_z) - q1[Z]).max() > 1e-8:  # release a zero slack
            k = int(np.argmax(np.abs(y_z) - q1[Z]))
            j = np.flatnonzero(Z)[k]
            Z[j], sg[j] = False, np.sign(y_z[k])
        elif (~Z).any() and (sg[~Z] * s[~Z]).min() <= 0:  # a slack changed sign: zero it
            Z[np.flatnonzero(~Z)[np.argmin(sg[~Z] * s[~Z])]] = True
        else:
            return f, True
    return f0, False


def _oracle(p, cfg, tau, f_prev, cones) -> tuple[np.ndarray, bool]:
    d = qp_problem_data(p, cfg)
    G, h = _constraints(p, cfg, f_prev, cones)
    nt, nf = d["B"].shape
    f, s = cp.Variable(nf), cp.Variable(nt)
    obj = 0.5 * cp.sum(cp.multiply(d["w_f"], cp.square(f))) + d["q1"] @ cp.abs(s)
    obj += 0.5 * cp.sum(cp.multiply(d["q2"], cp.square(s)))
    prob = cp.Problem(cp.Minimize(obj), [d["B"] @ f - s == tau, G @ f <= h])
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    f0, s0 = np.asarray(f.value), np.asarray(s.value)
    fp, ok = _polish(d, G, h, tau, f0, s0)
    return (fp if ok else f0), ok


def _demands(kind: str, n: int, rng) -> np.ndarray:
    """Steps, ramps and spirals, feasible and infeasible (up to 2.4 N surge)."""
    k = np.arange(n)[:, None]
    if kind == "steps":
        levels = rng.uniform(-1, 1, (n // 8 + 1, 3)) * [2.4, 1.6, 0.3]
        return np.repeat(levels, 8, axis=0)[:n]
    if kind == "ramps":
        a, b = rng.uniform(-1, 1, (2, 3)) * [2.0, 1.2, 0.25]
        return a + (b - a) * (k / n)
    r, ph = 0.2 + 2.0 * k / n, rng.uniform(0, 2 * np.pi)
    return np.hstack([r * np.cos(k / 4 + ph), r * np.sin(k / 4 + ph), 0.2 * np.sin(k / 3)])


def _campaign(layout: str, seed: int, weights: str = "unit"):
    """Run sequences through the QP; compare each step with the oracle where the cone is
    defined (around the servo angle with a slew limit; else a nonzero previous force), not on
    a boundary between two pieces. ``weights``: generalised-force priority all 1 ("unit") or
    the moment-arm weights of `load_error_weights` ("arm": 1 on forces, 1/l^2 on yaw)."""
    p = _params(layout)
    prio = (1.0, 1.0, 1.0) if weights == "unit" else tuple(load_error_weights(p, 3).tolist())
    cfg = QpConfig(dt=DT, tau_priority=prio)
    alloc = QpAllocator(p, cfg)
    specs = dict(zip((1, 2), LAYOUTS[layout], strict=True))
    ends = {k: [s for s, _ in allowed_pieces(sec) or ()] for k, (_, sec) in specs.items()}
    rng = np.random.default_rng(seed)
    errs, n_polished = [], 0
    for kind in ("steps", "ramps", "spirals", "steps", "spirals"):
        alloc.reset(np.array([0.1, 0.3, 0.1, 0.3, -0.1]))
        for tau in _demands(kind, 60, rng):
            f_prev = alloc.f
            servo = dict(zip(AZ, alloc.alpha.tolist(), strict=True))
            f = alloc(tau)["f"]
            # slew: the cone is centred on the servo angle (defined at zero force too);
            # sectors only: on the previous force's angle (undefined at zero force)
            alpha = {
                k: servo[k]
                if specs[k][0] is not None
                else float(np.arctan2(f_prev[sl][1], f_prev[sl][0]))
                for k, sl in AZ.items()
            }
            if any(specs[k][0] is None and np.hypot(*f_prev[sl]) <= 1e-9 for k, sl in AZ.items()):
                continue
            if any(_inside_sector(alpha[k], specs[k][1]) for k in AZ):
                continue  # a servo crossing a forbidden sector at zero force: no oracle cone
            if any(
                ends[k]
                and np.abs(np.angle(np.exp(1j * (alpha[k] - np.array(ends[k]))))).min() < 1e-7
                for k in AZ
            ):
                continue
            cones = {k: _cone(alpha[k], *specs[k]) for k in AZ}
            ref, ok = _oracle(p, cfg, tau, f_prev, cones)
            errs.append(float(np.abs(f - ref).max()))
            n_polished += ok
    return np.array(errs), n_polished


@pytest.mark.parametrize("layout", list(LAYOUTS))
@pytest.mark.parametrize("seed", [0, 1])
@pytest.mark.parametrize("weights", ["unit", "arm"])
def test_qp_reaches_the_optimum_with_rate_box_cone_and_sectors(
    layout: str, seed: int, weights: str
) -> None:
    """With moment-arm weights (yaw ~5x surge) a walk once stopped on a clip bound it could
    not step past (the kink nudge, relative to a flat direction's huge entry of d, was lost
    in rounding on the other entries): objective 1656 against 1559 at one step."""
    errs, n_polished = _campaign(layout, seed, weights)
    print(
        f"{layout} seed {seed} {weights}: {len(errs)} steps, max |f - f_oracle| = {errs.max():.2e}"
    )
    assert len(errs) >= 150
    assert n_polished >= 0.95 * len(errs)
    assert errs.max() <= 1e-6, np.flatnonzero(errs > 1e-6)


@pytest.mark.parametrize("max_iter", [1, 2])
def test_every_iterate_respects_the_limits(max_iter: int) -> None:
    """With 1 or 2 iterations the answer is not optimal, but it is a projection: polygon,
    rate box, slew and sectors hold."""
    p = _params("slew+rate+sectors")
    normals, ap = polygon_normals(16)
    alloc = QpAllocator(p, QpConfig(dt=DT, max_iter=max_iter))
    alloc.reset(np.array([0.1, 0.3, 0.1, 0.3, -0.1]))
    rng = np.random.default_rng(5)
    prev = alloc.f
    for tau in np.vstack([_demands(k, 40, rng) for k in ("steps", "spirals")]):
        f = alloc(tau)["f"]
        assert np.abs(f - prev).max() <= RATE * DT + 1e-12
        for sl in AZ.values():
            F0, F1 = prev[sl], f[sl]
            assert (normals @ F1).max() <= ap + 1e-12
            if np.hypot(*F1) > 1e-9:
                a = np.arctan2(F1[1], F1[0])
                assert not any(
                    1e-9 < np.mod(a - s, 2 * np.pi) < np.mod(e - s, 2 * np.pi) - 1e-9
                    for s, e in SECTORS
                )
                if np.hypot(*F0) > 1e-9:
                    assert abs(np.angle(complex(*F1) / complex(*F0))) <= SLEW * DT + 1e-9
        prev = f


def test_rate_limit_holds_from_a_force_at_a_polygon_vertex() -> None:
    """The rate box is centred on the previous force itself (it used to be shrunk onto the
    inscribed disc, moving the box by up to 2 % of the force)."""
    p = _params("slew+rate | rate+sectors")
    alloc = QpAllocator(p, QpConfig(dt=DT))
    f_prev = np.array([0.0, 1.0, 0.0, 1.0, 0.0])  # both azimuths at the vertex at angle 0
    alloc.reset(f_prev)
    f = alloc(np.zeros(3))["f"]
    np.testing.assert_allclose(f, [0.0, 1.0 - RATE * DT, 0.0, 1.0 - RATE * DT, 0.0], atol=1e-12)


def _projection_function():
    p, dp, F = ca.SX.sym("p", 2), ca.SX.sym("dp", 2), ca.SX.sym("F", 2)
    r, th, on = ca.SX.sym("r"), ca.SX.sym("th", 2), ca.SX.sym("on")
    u_lo = ca.vertcat(ca.cos(th[0]), ca.sin(th[0]))
    u_hi = ca.vertcat(ca.cos(th[1]), ca.sin(th[1]))
    lines = polygon_lines(16, 1.0) + box_lines(F, r) + cone_lines(u_lo, u_hi, on)
    v, J, alpha, nonempty, _ = project_halfplanes(p, dp, lines, 1e-12)
    return ca.Function("proj", [p, dp, F, r, th, on], [v, J, alpha, nonempty])


def test_halfplane_projection_and_its_kinks() -> None:
    """Projection onto polygon ∩ box ∩ cone against clarabel; v(p + a dp) affine (slope J dp)
    up to the reported kink."""
    fn = _projection_function()
    normals, ap = polygon_normals(16)
    rng = np.random.default_rng(0)
    worst, finite = 0.0, 0
    for _ in range(400):
        ang, rad = rng.uniform(-np.pi, np.pi), rng.uniform(0, 0.98)
        F = rad * np.array([np.cos(ang), np.sin(ang)])
        r, w = rng.uniform(0.01, 0.6), rng.uniform(0.05, np.pi)
        c = ang + (rng.uniform(-w / 2, w / 2) if rng.uniform() < 0.8 else rng.uniform(-3, 3))
        th, on = np.array([c - w / 2, c + w / 2]), float(rng.uniform() < 0.9)
        p, dp = rng.normal(size=2) * 1.2, rng.normal(size=2)
        v, J, alpha, nonempty = (np.asarray(o, dtype=float) for o in fn(p, dp, F, r, th, on))
        alpha, nonempty = alpha.item(), nonempty.item()
        x = cp.Variable(2)
        cons = [normals @ x <= ap, cp.abs(x - F) <= r]
        if on:
            cons += [np.sin(th[0]) * x[0] - np.cos(th[0]) * x[1] <= 0]
            cons += [np.cos(th[1]) * x[1] - np.sin(th[1]) * x[0] <= 0]
        prob = cp.Problem(cp.Minimize(cp.sum_squares(x - p)), cons)
        prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
        if prob.status != "optimal":
            assert nonempty == 0.0, prob.status
            continue
        assert nonempty == 1.0
        worst = max(worst, float(np.abs(v.ravel() - x.value).max()))
        a_max = min(alpha, 5.0)
        finite += alpha < 5.0
        for frac in (0.3, 0.7, 0.999):
            v2 = np.asarray(fn(p + frac * a_max * dp, 0 * dp, F, r, th, on)[0]).ravel()
            np.testing.assert_allclose(v2, v.ravel() + frac * a_max * (J @ dp), atol=1e-9)
    assert worst <= 1e-8
    assert finite >= 200
