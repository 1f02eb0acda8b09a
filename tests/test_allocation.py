"""Thrust allocation: layout and B, hardware outputs, pseudo-inverse, QP (vs cvxpy + clarabel)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import cvxpy as cp
import numpy as np
import pytest

from gnc.allocation import (
    CommandMapper,
    PinvAllocator,
    PinvConfig,
    QpAllocator,
    QpConfig,
    commands_from_forces,
    configuration_matrix,
    layout_meta,
)
from gnc.allocation.qp import polygon_normals, qp_problem_data
from gnc.errors import ArgumentError, DimensionError
from gnc.models import fleet
from gnc.rt.angles import wrap_angle

LAYOUTS = ("voyager", "enterprise", "drillship")
ALL = (*LAYOUTS, "saucer")


def _free(p):
    """The vessel without servo slew limits: the oracles below have no per-step angle cone
    (the slew-limited allocators are checked in test_allocation_servo and the sector tests)."""
    th = tuple(
        dataclasses.replace(t, slew_rate_rad_s=None) if t.kind == "azimuth" else t
        for t in p.thrusters
    )
    return dataclasses.replace(p, thrusters=th)


def _healthy(p) -> np.ndarray:
    return np.ones(len(p.thrusters))


def _random_inside(p, rng, frac=0.8) -> np.ndarray:
    """Random forces strictly inside every limit (azimuth disc, boxes, intervals)."""
    f = []
    for t in p.thrusters:
        if t.kind == "fixed":
            f.append(rng.uniform(t.force_min_N, t.force_max_N) * frac)
        elif t.kind == "vectored":
            f += list(rng.uniform(-1, 1, 2) * t.force_max_N * frac)
        else:
            r, a = np.sqrt(rng.uniform()) * t.force_max_N * frac, rng.uniform(-np.pi, np.pi)
            f += [r * np.cos(a), r * np.sin(a)]
    return np.array(f)


def _limit_violation(p, f, *, polygon: int | None = None) -> float:
    """Largest excess [N] of f over the limits (0 if inside)."""
    worst, i = 0.0, 0
    for t in p.thrusters:
        if t.kind == "fixed":
            worst = max(worst, f[i] - t.force_max_N, t.force_min_N - f[i])
        elif t.kind == "vectored":
            worst = max(worst, np.abs(f[i : i + 2]).max() - t.force_max_N)
        else:
            R = t.force_max_N * (np.cos(np.pi / polygon) if polygon else 1.0)
            worst = max(worst, np.hypot(f[i], f[i + 1]) - (t.force_max_N if not polygon else 1e9))
            if polygon:
                ang = (2 * np.arange(polygon) + 1) * np.pi / polygon
                worst = max(worst, (np.cos(ang) * f[i] + np.sin(ang) * f[i + 1]).max() - R)
        i += t.n_forces
    return float(worst)


# ----------------------------------------------------------------------------- layout


def test_configuration_matrix_against_cross_products() -> None:
    p = fleet.load("voyager")
    B6 = configuration_matrix(p, dof=6)
    # independent: tau = sum r_i x F_i for unit forces
    col = 0
    for t in p.thrusters:
        dirs = [t.direction] if t.kind == "fixed" else [np.eye(3)[0], np.eye(3)[1]]
        for d in dirs:
            np.testing.assert_allclose(B6[:3, col], d)
            np.testing.assert_allclose(B6[3:, col], np.cross(t.position, d))
            col += 1
    np.testing.assert_array_equal(configuration_matrix(p, 3), B6[[0, 1, 5]])
    # tunnel at x = 0.3875 thrusting +y gives yaw +0.3875
    assert configuration_matrix(p)[2, 0] == pytest.approx(0.3875)
    with pytest.raises(ArgumentError):
        configuration_matrix(p, dof=4)


def test_layout_meta_is_json_and_drives_outputs() -> None:
    import json

    p = fleet.load("enterprise")
    meta = json.loads(json.dumps(layout_meta(p)))
    assert meta["labels"] == [
        "tunnel",
        "vsp_port_Fx",
        "vsp_port_Fy",
        "vsp_starboard_Fx",
        "vsp_starboard_Fy",
    ]
    cmds = commands_from_forces(np.array([0.25, 0.1, -0.2, 0.3, 0.4]), meta)
    assert cmds["tunnel"] == {"force": 0.25, "command": 0.25}  # max_force_N = 1, limit 0.5
    assert cmds["vsp_port"] == {"Fx": 0.1, "Fy": -0.2}


def test_outputs_import_without_casadi() -> None:
    code = (
        "import sys; import gnc.allocation.outputs, gnc.allocation.layout; "
        "assert 'casadi' not in sys.modules, 'casadi imported'"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def test_azimuth_angle_wrapping_and_shorter_rotation() -> None:
    meta = {
        "n_forces": 2,
        "thrusters": [{"name": "a", "kind": "azimuth", "index": 0, "force_max_N": 1.0}],
    }
    m = CommandMapper(meta)
    c = m([0.0, 0.5])
    assert c["a"]["angle"] == pytest.approx(np.pi / 2) and c["a"]["force"] == pytest.approx(0.5)
    # from 170 deg to -170 deg: +20 deg through 180, not -340
    m.angles["a"] = np.deg2rad(170)
    c = m([np.cos(np.deg2rad(-170)), np.sin(np.deg2rad(-170))])
    assert c["a"]["rotation"] == pytest.approx(np.deg2rad(20))
    assert c["a"]["angle"] == pytest.approx(np.deg2rad(-170))
    # zero force keeps the angle (continuity)
    assert m([0.0, 0.0])["a"]["angle"] == pytest.approx(np.deg2rad(-170))
    # reverse thrust when allowed and shorter
    mr = CommandMapper(meta, allow_reverse=True, angles={"a": 0.0})
    c = mr([-0.5, 0.01])
    assert c["a"]["force"] < 0 and abs(c["a"]["rotation"]) < 0.1
    assert wrap_angle(3 * np.pi, upper=True) == pytest.approx(np.pi)  # azimuths: (-pi, pi]
    assert wrap_angle(-np.pi, upper=True) == pytest.approx(np.pi)
    with pytest.raises(DimensionError):
        commands_from_forces(np.zeros(3), meta)


def _azimuth_reference(fx, fy, prev, allow_reverse):
    """Independent NumPy (array-path) azimuth command: nearest realising angle to ``prev``."""

    def wrap(a):
        a = np.mod(np.asarray(a, dtype=float) + np.pi, 2.0 * np.pi) - np.pi
        return float(np.where(a <= -np.pi, a + 2.0 * np.pi, a))

    mag = float(np.hypot(fx, fy))
    if mag < 1e-9:
        return wrap(prev), 0.0, 0.0
    alpha = float(np.arctan2(fy, fx))
    d, force = wrap(alpha - prev), mag
    if allow_reverse and abs(wrap(alpha + np.pi - prev)) < abs(d):
        d, force = wrap(alpha + np.pi - prev), -mag
    return wrap(prev + d), force, d


@pytest.mark.parametrize("allow_reverse", [False, True])
def test_command_mapper_scalar_path_matches_numpy(allow_reverse: bool) -> None:
    meta = layout_meta(fleet.load("drillship"))
    rng = np.random.default_rng(11)
    mapper = CommandMapper(meta, allow_reverse=allow_reverse)
    prev = {t["name"]: 0.0 for t in meta["thrusters"]}
    for k in range(300):
        f = rng.uniform(-1.0, 1.0, meta["n_forces"])
        if k % 7 == 0:
            f[:2] = 0.0  # zero force keeps the angle
        cmds = mapper(f)
        for t in meta["thrusters"]:
            i, c = t["index"], cmds[t["name"]]
            ref = _azimuth_reference(f[i], f[i + 1], prev[t["name"]], allow_reverse)
            assert all(type(v) is float for v in c.values())
            np.testing.assert_allclose(
                [c["angle"], c["force"], c["rotation"]], ref, rtol=0, atol=1e-12
            )
            prev[t["name"]] = c["angle"]
    # scalar and array paths of wrap_angle agree (incl. the branch points)
    x = np.concatenate([rng.uniform(-20, 20, 500), np.pi * np.arange(-4, 5)])
    for upper in (False, True):
        w = wrap_angle(x, upper=upper)
        np.testing.assert_array_equal([wrap_angle(float(v), upper=upper) for v in x], w)
    assert isinstance(wrap_angle(np.float64(4.0), upper=True), float)


# ----------------------------------------------------------------------------- pinv


@pytest.mark.parametrize("name", LAYOUTS)
def test_pinv_exact_and_null_space(name: str) -> None:
    p = fleet.load(name)
    B = configuration_matrix(p)
    rng = np.random.default_rng(1)
    W = np.ones(B.shape[1])
    for _ in range(20):
        f_pref = rng.normal(size=B.shape[1]) * 0.1
        tau = B @ _random_inside(p, rng, 0.3)
        a = PinvAllocator(p, f_pref=f_pref)
        out = a(tau)
        # closed form: B_W^+ tau + (I - B_W^+ B) f_pref  (numpy, independent)
        Bp = np.diag(1 / W) @ B.T @ np.linalg.inv(B @ np.diag(1 / W) @ B.T)
        ref = Bp @ tau + (np.eye(B.shape[1]) - Bp @ B) @ f_pref
        np.testing.assert_allclose(out["f_unsat"], ref, atol=1e-10)
        if _limit_violation(p, ref) <= 0:
            np.testing.assert_allclose(B @ out["f"], tau, atol=1e-9)
            np.testing.assert_allclose(out["tau_err"], 0, atol=1e-9)


@pytest.mark.parametrize("name", ALL)
def test_pinv_saturated_failed_never_nan(name: str) -> None:
    p = fleet.load(name)
    B = configuration_matrix(p)
    a = PinvAllocator(p)
    for k in range(len(p.thrusters)):
        mask = _healthy(p)
        mask[k] = 0
        out = a(np.array([5.0, -3.0, 2.0]), mask=mask)
        assert np.all(np.isfinite(out["f"]))
        assert _limit_violation(p, out["f"]) <= 1e-12
        sl = slice(sum(t.n_forces for t in p.thrusters[:k]), None)
        assert np.all(out["f"][sl][: p.thrusters[k].n_forces] == 0.0)
        np.testing.assert_allclose(out["tau_ach"], B @ out["f"], atol=1e-12)
        np.testing.assert_allclose(out["tau_err"], [5.0, -3.0, 2.0] - B @ out["f"], atol=1e-12)


def test_pinv_config_validation() -> None:
    with pytest.raises(ArgumentError):
        PinvConfig(regularisation=-1)
    with pytest.raises(ArgumentError):
        PinvAllocator(fleet.load("voyager"), PinvConfig(thrust_weight=(1.0, 2.0)))


# ----------------------------------------------------------------------------- QP


def _cvxpy_qp(p, cfg: QpConfig, tau, mask, f_prev=None) -> np.ndarray:
    """The same QP (same polygon) in cvxpy, solved by clarabel."""
    d = qp_problem_data(p, cfg)
    normals, _ = polygon_normals(cfg.n_polygon)
    ap = np.cos(np.pi / cfg.n_polygon)
    nt, nf = d["B"].shape
    f, s = cp.Variable(nf), cp.Variable(nt)
    cons = [d["B"] @ f - s == tau]
    i = 0
    if f_prev is not None:  # projected into the limits exactly as the QP does
        fp = f_prev.copy()
    for k, t in enumerate(p.thrusters):
        n = t.n_forces
        fi = f[i : i + n]
        if mask[k] < 0.5:
            cons.append(fi == 0)
        else:
            if t.kind == "fixed":
                cons += [fi >= t.force_min_N, fi <= t.force_max_N]
            elif t.kind == "vectored":
                cons += [cp.abs(fi) <= t.force_max_N]
            else:
                cons += [normals @ fi <= t.force_max_N * ap]
            if f_prev is not None and t.rate_limit_N_s is not None:
                pi = fp[i : i + n]
                if t.kind == "fixed":
                    pi = np.clip(pi, t.force_min_N, t.force_max_N)
                elif t.kind == "vectored":
                    pi = np.clip(pi, -t.force_max_N, t.force_max_N)
                else:
                    r = np.hypot(*pi)
                    pi = pi * min(1.0, t.force_max_N * ap / r) if r > 0 else pi
                cons.append(cp.abs(fi - pi) <= t.rate_limit_N_s * cfg.dt)
        i += n
    obj = 0.5 * cp.sum(cp.multiply(d["w_f"], cp.square(f))) + d["q1"] @ cp.abs(s)
    obj += 0.5 * cp.sum(cp.multiply(d["q2"], cp.square(s)))
    prob = cp.Problem(cp.Minimize(obj), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-10, tol_gap_rel=1e-10, tol_feas=1e-10)
    return np.asarray(f.value)


def _qp_objective(p, cfg: QpConfig, f, tau) -> float:
    d = qp_problem_data(p, cfg)
    s = d["B"] @ f - tau
    return float(0.5 * f @ (d["w_f"] * f) + d["q1"] @ np.abs(s) + 0.5 * d["q2"] @ (s * s))


def _qp_campaign():
    """500 random feasible / infeasible demands (some with a failed thruster) on every layout:
    (max |f - f_cvxpy| over the matches, the mismatches, worst limit violation). A result
    that differs from clarabel's by more than 1e-6 counts as a match only when it is feasible
    and its objective is lower than clarabel's (the oracle then is the inaccurate one: its
    interior point stops near degenerate kinks of the L1 slack)."""
    rng = np.random.default_rng(42)
    worst, bad, viol, count = 0.0, [], 0.0, 0
    for name, n in (("voyager", 150), ("enterprise", 100), ("drillship", 100), ("saucer", 150)):
        p = _free(fleet.load(name))
        B = configuration_matrix(p)
        cfg = QpConfig(tau_priority=(1.0, 1.0, 10.0))
        alloc = QpAllocator(p, cfg)
        for k in range(n):
            scale = 0.6 if k % 2 == 0 else 3.0  # feasible / infeasible
            tau = B @ _random_inside(p, rng, 1.0) * scale
            mask = _healthy(p)
            if k % 5 == 4:
                mask[rng.integers(len(mask))] = 0.0
            out = alloc(tau, mask=mask)  # warm-started from the previous demand
            assert np.all(np.isfinite(out["f"]))
            ref = _cvxpy_qp(p, cfg, tau, mask)
            err = float(np.abs(out["f"] - ref).max())
            better = _qp_objective(p, cfg, out["f"], tau) < _qp_objective(p, cfg, ref, tau)
            if err > 1e-6 and not better:
                bad.append((name, k, err))
            elif err <= 1e-6:
                worst = max(worst, err)
            viol = max(viol, _limit_violation(p, out["f"], polygon=cfg.n_polygon))
            count += 1
    assert count == 500
    return worst, bad, viol


@pytest.fixture(scope="module")
def qp_campaign():
    return _qp_campaign()


def test_qp_limits_hold_on_500_random_demands(qp_campaign) -> None:
    assert qp_campaign[2] <= 1e-9


def test_qp_matches_cvxpy_clarabel_on_500_random_demands(qp_campaign) -> None:
    worst, bad, _ = qp_campaign
    assert not bad, f"{len(bad)} of 500 differ by more than 1e-6: {bad[:5]}"
    assert worst <= 1e-6


def test_qp_rate_limits_against_cvxpy() -> None:
    base = _free(fleet.load("voyager"))
    p = dataclasses.replace(
        base, thrusters=tuple(dataclasses.replace(t, rate_limit_N_s=0.5) for t in base.thrusters)
    )
    cfg = QpConfig(dt=0.1)
    alloc = QpAllocator(p, cfg)
    rng = np.random.default_rng(3)
    f_prev = np.zeros(5)
    for _ in range(40):
        tau = rng.uniform(-1.5, 1.5, 3) * [1, 0.5, 0.2]
        out = alloc(tau)
        ref = _cvxpy_qp(p, cfg, tau, _healthy(p), f_prev)
        np.testing.assert_allclose(out["f"], ref, atol=1e-6)
        assert np.abs(out["f"] - f_prev).max() <= 0.5 * 0.1 + 1e-9
        f_prev = out["f"]


@pytest.mark.parametrize("name", LAYOUTS)
def test_qp_feasible_exact(name: str) -> None:
    p = _free(fleet.load(name))
    B = configuration_matrix(p)
    alloc = QpAllocator(p)
    rng = np.random.default_rng(7)
    for _ in range(20):
        tau = B @ _random_inside(p, rng, 0.5)
        out = alloc(tau)
        np.testing.assert_allclose(B @ out["f"], tau, atol=1e-9)
        np.testing.assert_allclose(out["slack"], 0.0, atol=1e-9)


def test_qp_yaw_priority_under_saturation() -> None:
    p = fleet.load("voyager")
    tau = np.array([3.0, 0.0, 0.1])  # surge infeasible (2 N at most)
    out = QpAllocator(p, QpConfig(tau_priority=(1.0, 1.0, 100.0)))(tau)
    assert abs(out["tau_err"][2]) < 1e-6
    assert out["tau_err"][0] > 0.9
