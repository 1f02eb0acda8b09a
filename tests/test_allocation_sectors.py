"""QP allocation with azimuth slew-rate limits and forbidden sectors (vs cvxpy + clarabel)."""

from __future__ import annotations

import dataclasses

import cvxpy as cp
import numpy as np
import pytest

from gnc.allocation import QpAllocator, QpConfig
from gnc.allocation._core import allowed_pieces
from gnc.allocation.qp import polygon_normals, qp_problem_data
from gnc.errors import ArgumentError
from gnc.models import fleet

#: Forbidden sectors (start, end) [rad], counter-clockwise from start to end.
SECTORS = ((2.0, 2.8), (-2.0, -1.2))
SLEW = 2.0  # rad/s
DT = 0.1  # s
AZ = {1: slice(1, 3), 2: slice(3, 5)}  # voyager: tunnel, port, starboard


def _params(rate: float | None = None):
    base = fleet.load("voyager")
    th = tuple(
        dataclasses.replace(
            t,
            slew_rate_rad_s=SLEW,
            forbidden_sectors_rad=SECTORS,
            rate_limit_N_s=rate,
            actuator=dataclasses.replace(t.actuator, servo_range_rad=None),  # continuous
        )
        if t.kind == "azimuth"
        else t
        for t in base.thrusters
    )
    return dataclasses.replace(base, thrusters=th)


def _forbidden(a: float, tol: float = 0.0) -> bool:
    """True if the angle a lies inside a forbidden sector by more than tol."""
    return any(tol < np.mod(a - s, 2 * np.pi) < np.mod(e - s, 2 * np.pi) - tol for s, e in SECTORS)


def _cone(alpha: float, w: float) -> tuple[float, float]:
    """Oracle cone: the free arc around alpha (nearest sector end below, start above), split
    into ceil(width / pi) equal pieces, the piece holding alpha, cut by the slew arc."""
    db = min(np.mod(alpha - e + 1e-9, 2 * np.pi) for _, e in SECTORS) - 1e-9
    du = min(np.mod(s - alpha + 1e-9, 2 * np.pi) for s, _ in SECTORS) - 1e-9
    lo, width = alpha - db, db + du
    k = int(np.ceil(width / np.pi))
    wp = width / k
    j = min(max(int(np.floor((alpha - lo) / wp)), 0), k - 1)
    return max(lo + j * wp, alpha - w), min(lo + (j + 1) * wp, alpha + w)


def _cvxpy(p, cfg: QpConfig, tau, cones) -> np.ndarray:
    """The same convex problem (same polygon, same two half-planes per azimuth), by clarabel."""
    d = qp_problem_data(p, cfg)
    normals, _ = polygon_normals(cfg.n_polygon)
    ap = np.cos(np.pi / cfg.n_polygon)
    nt, nf = d["B"].shape
    f, s = cp.Variable(nf), cp.Variable(nt)
    cons = [d["B"] @ f - s == tau, f[0] >= p.thrusters[0].force_min_N]
    cons.append(f[0] <= p.thrusters[0].force_max_N)
    for k, sl in AZ.items():
        fi = f[sl]
        lo, hi = cones[k]
        cons += [normals @ fi <= p.thrusters[k].force_max_N * ap]
        cons += [np.cos(lo) * fi[1] - np.sin(lo) * fi[0] >= 0]
        cons += [np.sin(hi) * fi[0] - np.cos(hi) * fi[1] >= 0]
    obj = 0.5 * cp.sum(cp.multiply(d["w_f"], cp.square(f))) + d["q1"] @ cp.abs(s)
    obj += 0.5 * cp.sum(cp.multiply(d["q2"], cp.square(s)))
    prob = cp.Problem(cp.Minimize(obj), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    return np.asarray(f.value)


def _demands(kind: str, n: int, rng) -> np.ndarray:
    k = np.arange(n)[:, None]
    if kind == "steps":
        levels = rng.uniform(-1, 1, (n // 8 + 1, 3)) * [1.2, 0.8, 0.15]
        return np.repeat(levels, 8, axis=0)[:n]
    if kind == "ramps":
        return (k / n) * np.array([[1.5, -0.8, 0.12]]) - np.array([[0.6, -0.3, 0.05]])
    r = 0.2 + 1.2 * k / n  # spiral
    return np.hstack([r * np.cos(k / 4), r * np.sin(k / 4), 0.1 * np.sin(k / 3)])


def _angle(v) -> float:
    return float(np.arctan2(v[1], v[0]))


def test_allowed_pieces_cover_the_allowed_angles() -> None:
    pieces = allowed_pieces(SECTORS)
    assert allowed_pieces(()) is None
    assert all(0 < w <= np.pi + 1e-12 for _, w in pieces)
    for a in np.linspace(-np.pi, np.pi, 2001)[:-1] + 1e-4:
        inside = sum(np.mod(a - s, 2 * np.pi) < w for s, w in pieces)
        assert inside == (0 if _forbidden(a) else 1), a
    with pytest.raises(ArgumentError):
        allowed_pieces(((0.0, 3.5), (3.0, 6.5)))


@pytest.mark.parametrize("rate", [None, 0.5])
@pytest.mark.parametrize("kind", ["steps", "ramps", "spirals"])
def test_slew_and_sectors_hold_at_every_sample(kind: str, rate: float | None) -> None:
    p = _params(rate)
    cfg = QpConfig(dt=DT)
    alloc = QpAllocator(p, cfg)
    alloc.reset(np.array([0.1, 0.3, 0.1, 0.3, -0.1]))
    normals, ap = polygon_normals(cfg.n_polygon)
    prev = alloc.f
    moved = 0.0
    for tau in _demands(kind, 80, np.random.default_rng(7)):
        f = alloc(tau)["f"]
        assert np.all(np.isfinite(f))
        for sl in AZ.values():
            F0, F1 = prev[sl], f[sl]
            assert (normals @ F1).max() <= ap + 1e-9
            if rate is not None:
                assert np.abs(F1 - F0).max() <= rate * DT + 1e-9
            if np.hypot(*F1) > 1e-9:
                assert not _forbidden(_angle(F1), 1e-9), _angle(F1)
                if np.hypot(*F0) > 1e-9:
                    d = abs(np.angle(complex(*F1) / complex(*F0)))
                    assert d <= SLEW * DT + 1e-9
                    moved = max(moved, d)
        prev = f
    assert moved > 0.9 * SLEW * DT  # the slew limit is active somewhere


def test_slew_and_sectors_match_cvxpy_clarabel() -> None:
    p = _params()
    cfg = QpConfig(dt=DT)
    alloc = QpAllocator(p, cfg)
    alloc.reset(np.array([0.1, 0.3, 0.1, 0.3, -0.1]))
    ends = np.array([s for s, _ in allowed_pieces(SECTORS)])

    compared, feasible, worst, bad = 0, 0, 0.0, []
    rng = np.random.default_rng(11)
    demands = np.vstack([_demands("spirals", 60, rng), _demands("steps", 40, rng)])
    for k, tau in enumerate(demands):
        # the cone is centred on the servo angles before the step (at zero force too)
        alphas = dict(zip(AZ, alloc.alpha.tolist(), strict=True))
        out = alloc(tau)
        if any(_forbidden(a, 1e-9) for a in alphas.values()):
            continue  # a servo crossing a sector at zero force: the oracle cone is not defined
        if any(np.abs(np.angle(np.exp(1j * (a - ends)))).min() < 1e-7 for a in alphas.values()):
            continue  # on a boundary between two convex pieces: either piece is a valid choice
        ref = _cvxpy(p, cfg, tau, {i: _cone(a, SLEW * DT) for i, a in alphas.items()})
        err = float(np.abs(out["f"] - ref).max())
        compared += 1
        feasible += bool(np.abs(out["tau_err"]).max() < 1e-9)
        if err > 1e-6:
            bad.append((k, err))
        worst = max(worst, err if err <= 1e-6 else 0.0)
    assert not bad, bad[:5]
    assert compared >= 50 and feasible >= 15, (compared, feasible)
    assert worst <= 1e-6


def test_previous_force_in_a_forbidden_sector_gives_zero_then_recovers() -> None:
    """Servo and force set into a forbidden sector (reset: the servo angle follows the force)
    give zero force; the servo turns out of the sector at zero force (at most slew dt per
    step) and the azimuth thrusts again outside it."""
    alloc = QpAllocator(_params(), QpConfig(dt=DT))
    a = -1.6  # in the middle of (-2.0, -1.2): 0.4 rad from the allowed angles > slew dt
    alloc.reset(np.array([0.0, 0.5 * np.cos(a), 0.5 * np.sin(a), 0.3, 0.0]))
    assert alloc.alpha[0] == pytest.approx(a)
    out = alloc(np.array([0.3, -0.2, 0.02]))
    np.testing.assert_array_equal(out["f"][1:3], 0.0)
    prev = out["alpha"][0]
    for _ in range(10):
        out = alloc(np.array([0.3, -0.2, 0.02]))
        f = out["f"]
        assert np.all(np.isfinite(f))
        assert not _forbidden(_angle(f[1:3]), 1e-9) or np.hypot(*f[1:3]) <= 1e-9
        assert abs(np.angle(np.exp(1j * (out["alpha"][0] - prev)))) <= SLEW * DT * (1 + 1e-12)
        prev = out["alpha"][0]
    assert np.hypot(*f[1:3]) > 1e-3


def test_compiled_equals_casadi_with_sectors(tmp_path) -> None:
    from gnc.allocation.qp import qp_function
    from gnc.codegen import Bundle, build
    from gnc.rt import runtime

    p = _params()
    fn = qp_function(p, QpConfig(dt=DT))
    rt = runtime.load(build(Bundle("voyager_sectors", (fn,), params=p), cache_dir=tmp_path).path)
    state_c = state_r = np.zeros(fn.size1_in(0))
    for tau in _demands("spirals", 40, np.random.default_rng(3)):
        ref = fn(state=state_c, tau_cmd=tau, mask=np.ones(3))
        out = rt[fn.name()](state=state_r, tau_cmd=tau, mask=np.ones(3))
        np.testing.assert_allclose(out["f"], np.asarray(ref["f"]).ravel(), atol=1e-9)
        state_c, state_r = ref["state_next"], np.array(out["state_next"], copy=True)
