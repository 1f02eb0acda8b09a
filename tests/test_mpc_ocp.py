"""The MPC optimal control problems (gnc.mpc): contract ports, the limits from the fleet files,
the interior-point QP against clarabel, and the converged SQP against ipopt on
the same OCP (first input to 1e-6)."""

from __future__ import annotations

import casadi as ca
import cvxpy as cp
import numpy as np
import pytest
from mpc_random_qp import NR, NX, NZ, qp_solver, random_mpc_qp, solve_qp
from mpc_random_qp import N as NQP

from gnc.allocation import dynamic_function
from gnc.allocation.config import DynamicConfig
from gnc.allocation.layout import configuration_matrix, force_slices
from gnc.errors import ArgumentError, ConfigError
from gnc.models import fleet
from gnc.mpc import MpcConfig, build_ocp, load_mpc_config, mpc_config_from_table, mpc_functions
from gnc.mpc.limits import tau_box, thruster_decisions
from gnc.mpc.solver import mpc_function, reference_solver, warm_start_size

WALLS = (-3.0, 3.0, -3.0, 3.0)
SPEED = (0.4, 0.3, 0.5)


def _call(F: ca.Function, **kw: np.ndarray) -> dict[str, np.ndarray]:
    return {k: np.array(v, dtype=float).ravel() for k, v in F(**kw).items()}


def _inputs(F: ca.Function, x0: np.ndarray, goal: np.ndarray, N: int) -> dict:
    return {
        "x0": x0,
        "eta_ref": np.tile(goal, N + 1),
        "nu_ref": np.zeros(3 * (N + 1)),
        "u_prev": np.zeros(F.size1_in("u_prev")),
        "w": np.zeros(F.size1_in("w")),
        "mask": np.ones(F.size1_in("mask")),
        "d": np.zeros(3),
    }


@pytest.mark.parametrize(("vessel", "variant"), [("voyager", "tau"), ("enterprise", "thruster")])
def test_contract_ports_match_the_allocator_layout(vessel: str, variant: str) -> None:
    cfg = MpcConfig(N=8, variant=variant)
    fns = mpc_functions(vessel, cfg)
    name = f"{vessel}_3dof_mpc_{variant}"
    assert list(fns) == [name]
    F = fns[name]
    assert F.name_in() == ["x0", "eta_ref", "nu_ref", "u_prev", "w", "mask", "d"]
    assert F.name_out() == ["tau", "f", "alpha", "w_next", "status", "cost", "iters"]
    p = fleet.load(vessel)
    alloc = dynamic_function(p, DynamicConfig(dt=0.02))  # the bundle allocator: f, alpha, mask
    nf, n_az = alloc.size1_out("f"), alloc.size1_out("alpha")
    ocp = build_ocp(vessel, cfg)
    sizes_in = {"x0": 6, "eta_ref": 27, "nu_ref": 27, "w": warm_start_size(ocp)}
    sizes_in["u_prev"] = 3 if variant == "tau" else nf + n_az
    sizes_in["mask"] = alloc.size1_in("mask")
    sizes_in["d"] = 3
    for port, n in sizes_in.items():
        assert F.size_in(port) == (n, 1), port
    sizes_out = {"tau": 3, "f": nf, "alpha": n_az, "w_next": sizes_in["w"]}
    sizes_out |= {"status": 1, "cost": 1, "iters": 1}
    for port, n in sizes_out.items():
        assert F.size_out(port) == (n, 1), port


def test_tau_box_corners_are_attainable_and_the_box_is_maximal() -> None:
    """Every corner of the inner box has an allocation within the exact limits (cvxpy with the
    azimuth discs, not the LP's polygons), and 1 % more on every axis does not; the outer box
    is the per-axis reach."""
    for vessel in ("voyager", "enterprise", "saucer", "drillship"):
        p = fleet.load(vessel)
        box = tau_box(p)
        B = configuration_matrix(p, 3)

        def limits(f: cp.Variable, p: object = p) -> list:
            cons = []
            for t, sl in zip(p.thrusters, force_slices(p), strict=True):
                if t.kind == "fixed":
                    cons += [f[sl] >= t.force_min_N, f[sl] <= t.force_max_N]
                elif t.kind == "vectored":
                    cons += [cp.abs(f[sl]) <= t.force_max_N]
                else:
                    cons += [cp.norm(f[sl], 2) <= t.force_max_N]
            return cons

        def feasible(tau: np.ndarray, B: np.ndarray = B) -> bool:
            f = cp.Variable(B.shape[1])
            prob = cp.Problem(cp.Minimize(0), [B @ f == tau, *limits(f)])
            prob.solve(solver=cp.CLARABEL)
            return prob.status == cp.OPTIMAL

        def reach(i: int, B: np.ndarray = B) -> float:
            f = cp.Variable(B.shape[1])
            prob = cp.Problem(cp.Maximize(B[i] @ f), limits(f))
            prob.solve(solver=cp.CLARABEL)
            return float(prob.value)

        corners = [np.where(np.array(bits, bool), box.hi, box.lo) for bits in np.ndindex(2, 2, 2)]
        assert all(feasible(c) for c in corners), vessel
        assert not all(feasible(1.01 * c) for c in corners), vessel
        # the outer box: each axis's largest value over the attainable set (others free)
        outer = tau_box(p, inner=False)
        np.testing.assert_allclose(box.hi, box.scale * outer.hi, rtol=1e-12)
        np.testing.assert_allclose(outer.hi, [reach(i) for i in range(3)], rtol=1e-6)


def test_thruster_limits_are_the_plants() -> None:
    p = fleet.load("voyager")
    dec = thruster_decisions(p)
    assert dec.labels == ("tunnel", "port_T", "port_alpha", "starboard_T", "starboard_alpha")
    port = p.thruster("port")
    lo, hi = port.actuator.servo_range_rad
    i = dec.labels.index("port_alpha")
    assert (dec.lb[i], dec.ub[i], dec.rate[i]) == (lo, hi, port.slew_rate_rad_s)
    i = dec.labels.index("port_T")
    assert (dec.lb[i], dec.ub[i]) == (-port.force_max_N, port.force_max_N)  # thrust reversal
    # Enterprise's Voith-Schneider: spin rates of the actuator table
    e = fleet.load("enterprise")
    de = thruster_decisions(e)
    vsp = e.thruster("vsp_port")
    i = de.labels.index("vsp_port_Fx")
    assert de.rate[i] == min(vsp.actuator.spin_rate_up_N_s, vsp.actuator.spin_rate_down_N_s)
    # Drillship: continuous rotation, forward thrust only
    d = thruster_decisions(fleet.load("drillship"))
    i = d.labels.index("bow_port_T")
    assert d.lb[i] == 0.0 and np.isinf(d.ub[i + 1]) and d.wrap[i + 1]


def test_riccati_ipm_equals_clarabel() -> None:
    """The stage-wise interior point on a random MPC-shaped QP (bounds, coupled rows, slacks
    eliminated per stage) against clarabel on the same QP."""
    rng = np.random.default_rng(3)
    qp_data = random_mpc_qp(rng)
    C, Hs, xi0 = qp_data["C"], qp_data["H"], qp_data["xi0"]
    nx, nr, nz, N = NX, NR, NZ, NQP
    d_stage = qp_data["d"][:, 0]
    hs = list(qp_data["h"].T)
    As = [qp_data["A"][:, k * nx : (k + 1) * nx] for k in range(N)]
    Bs = [qp_data["B"][:, k * nr : (k + 1) * nr] for k in range(N)]
    bs = list(qp_data["b"].T)
    qp = qp_solver("t_ipm", qp_data, max_iter=50, tol=1e-12)
    zero = np.zeros((C.shape[0], N + 1))
    out = solve_qp(qp, qp_data, np.zeros((nz, N + 1)), zero, zero)
    Z = np.array(out["z"])
    # the same QP for clarabel (through cvxpy), written stage by stage
    z = cp.Variable((nz, N + 1))
    cost = sum(0.5 * cp.quad_form(z[:, k], Hs[k]) + hs[k] @ z[:, k] for k in range(N + 1))
    cons = [z[:nx, 0] == xi0]
    cons += [
        z[:nx, k + 1] == As[k] @ z[:nx, k] + Bs[k] @ z[nx : nx + nr, k] + bs[k] for k in range(N)
    ]
    cons += [C @ z[:, k] <= d_stage for k in range(N + 1)]
    prob = cp.Problem(cp.Minimize(cost), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    assert prob.status == cp.OPTIMAL
    Zr = z.value
    assert out["iters"].item() < 50
    np.testing.assert_allclose(Z, Zr, atol=1e-6)
    J = sum(0.5 * Z[:, k] @ Hs[k] @ Z[:, k] + hs[k] @ Z[:, k] for k in range(N + 1))
    np.testing.assert_allclose(J, prob.value, rtol=1e-10)
    assert max(np.max(C @ Z[:, k] - d_stage) for k in range(N + 1)) <= 1e-12


@pytest.mark.parametrize(("vessel", "variant"), [("voyager", "tau"), ("voyager", "thruster")])
def test_converged_first_input_equals_ipopt(vessel: str, variant: str) -> None:
    """Converged Gauss-Newton SQP vs ipopt on the same OCP (walls and speed limits on, random
    states, some of them beyond the walls, a random load disturbance ``d`` and a moving
    reference, so that the targets ``u_ss`` are not zero): the first input to 1e-6."""
    cfg = MpcConfig(
        N=10, variant=variant, solver="sqp", max_iter=60, tol=1e-5, qp_tol=1e-13,
        qp_max_iter=60, walls=WALLS, speed_max=SPEED,
    )  # fmt: skip
    F = mpc_function(vessel, cfg)
    ocp = build_ocp(vessel, cfg)
    ipopt, bounds = reference_solver(ocp)
    rng, rng_d = np.random.default_rng(11), np.random.default_rng(12)
    for trial in range(3):
        x0 = np.concatenate(
            [rng.uniform([-3.3, -2.5, -np.pi], [3.3, 2.5, np.pi]), rng.uniform(-0.3, 0.3, 3)]
        )
        goal = rng.uniform([-2.0, -2.0, -1.0], [2.0, 2.0, 1.0])
        kw = _inputs(F, x0, goal, cfg.N)
        kw["d"] = rng_d.uniform([-0.3, -0.3, -0.05], [0.3, 0.3, 0.05])
        kw["nu_ref"] = np.tile(rng_d.uniform(-0.1, 0.1, 3), cfg.N + 1)
        out = _call(F, **kw)
        assert out["status"][0] == 0, (trial, out["iters"])
        p = ocp.parameters(x0, kw["eta_ref"], kw["nu_ref"], kw["u_prev"], kw["mask"], kw["d"])
        lbx, ubx, lbg, ubg = bounds(p)
        w0 = out["w_next"][: ocp.nw]  # start ipopt near the same local optimum (shifted)
        sol = ipopt(x0=w0, p=p, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
        assert ipopt.stats()["success"], trial
        u0_ref = np.array(sol["x"]).ravel()[6 : 6 + ocp.m]
        tau_ref, f_ref, _ = (np.array(v).ravel() for v in ocp.outputs(u0_ref, kw["mask"]))
        np.testing.assert_allclose(out["tau"], tau_ref, atol=1e-6)
        np.testing.assert_allclose(out["f"], f_ref, atol=1e-6)
        np.testing.assert_allclose(out["cost"][0], float(sol["f"]), rtol=1e-7)


def test_first_stage_keeps_the_rate_and_slew_limits() -> None:
    cfg = MpcConfig(N=8, variant="thruster", walls=WALLS)
    F = mpc_function("voyager", cfg)
    p = fleet.load("voyager")
    kw = _inputs(F, np.zeros(6), np.array([2.0, -1.0, 1.5]), cfg.N)
    alpha_prev = np.array([0.3, -0.2])
    f_prev = np.array([0.1, 0.2 * np.cos(0.3), 0.2 * np.sin(0.3), 0.0, 0.0])
    kw["u_prev"] = np.concatenate([f_prev, alpha_prev])
    out = _call(F, **kw)
    assert out["status"][0] in (0, 1)
    slew = p.thruster("port").slew_rate_rad_s * cfg.dt
    assert np.all(np.abs(out["alpha"] - alpha_prev) <= slew + 1e-9)
    T = np.hypot(out["f"][1], out["f"][2])
    assert abs(T - 0.2) <= cfg.default_rate_limit_N_s * cfg.dt + 1e-6
    assert abs(out["f"][0] - 0.1) <= cfg.default_rate_limit_N_s * cfg.dt + 1e-6
    # tau is B f of the thrusters' forces
    np.testing.assert_allclose(out["tau"], configuration_matrix(p, 3) @ out["f"], atol=1e-12)


def test_failed_thruster_gets_exactly_zero_force() -> None:
    cfg = MpcConfig(N=8, variant="thruster")
    F = mpc_function("voyager", cfg)
    kw = _inputs(F, np.zeros(6), np.array([1.0, 1.0, 0.5]), cfg.N)
    kw["mask"] = np.array([0.0, 1.0, 1.0])  # tunnel failed
    out = _call(F, **kw)
    assert out["f"][0] == 0.0 and np.abs(out["f"][1:]).max() > 0
    healthy = _call(F, **(kw | {"mask": np.ones(3)}))
    assert healthy["f"][0] != 0.0


def test_non_finite_input_is_status_2_and_zero_force() -> None:
    cfg = MpcConfig(N=6)
    F = mpc_function("voyager", cfg)
    kw = _inputs(F, np.zeros(6), np.array([1.0, 0.0, 0.0]), cfg.N)
    ok = _call(F, **kw)
    assert ok["status"][0] in (0, 1) and np.isfinite(ok["cost"][0])
    for port in ("x0", "eta_ref", "w"):
        bad = dict(kw)
        bad[port] = kw[port].copy()
        bad[port][0] = np.nan
        out = _call(F, **bad)
        assert out["status"][0] == 2, port
        assert np.all(out["tau"] == 0) and np.all(out["w_next"] == 0) and np.isnan(out["cost"][0])


def test_heading_turns_and_warm_start_shift() -> None:
    cfg = MpcConfig(N=8)
    F = mpc_function("voyager", cfg)
    x0 = np.array([0.5, -0.3, 0.4, 0.05, 0.0, 0.02])
    kw = _inputs(F, x0, np.array([0.0, 0.0, 0.3]), cfg.N)
    a = _call(F, **kw)
    b = _call(F, **(kw | {"x0": x0 + np.array([0, 0, 2 * np.pi, 0, 0, 0])}))
    np.testing.assert_allclose(b["tau"], a["tau"], atol=1e-9)
    # w_next is the solution shifted by one stage (the last stage repeated)
    ocp = build_ocp("voyager", cfg)
    W = a["w_next"][: ocp.nw].reshape(cfg.N + 1, ocp.nzw)
    np.testing.assert_array_equal(W[-1], W[-2])
    warm = _call(F, **(kw | {"w": a["w_next"], "u_prev": a["tau"]}))
    assert warm["status"][0] in (0, 1) and np.isfinite(warm["cost"][0])


def test_config_table_strict_and_round_trip(tmp_path) -> None:
    cfg = MpcConfig(N=12, walls=WALLS, speed_max=SPEED, variant="thruster", R=(0.1,))
    again = mpc_config_from_table(cfg.to_table())
    assert again == cfg
    path = tmp_path / "mpc.toml"
    path.write_text('[mpc]\nN = 15\nvariant = "thruster"\nwalls = [-4, 4, -3, 3]\n')
    got = load_mpc_config(path)
    assert (got.N, got.variant, got.walls) == (15, "thruster", (-4.0, 4.0, -3.0, 3.0))
    path.write_text("[mpc]\nhorizon = 15\n")
    with pytest.raises(ConfigError, match=r"mpc.toml \[mpc\]: unknown key horizon"):
        load_mpc_config(path)
    path.write_text("[mpc]\nQ_etta = [1, 1, 1]\n")
    with pytest.raises(ConfigError, match=r"did you mean Q_eta\?"):
        load_mpc_config(path)
    path.write_text('[mpc]\nsolver = "fatrop"\n')
    with pytest.raises(ConfigError, match="solver"):
        load_mpc_config(path)
    with pytest.raises(ArgumentError, match="walls"):
        MpcConfig(walls=(0.0, 0.3, -1.0, 1.0), wall_margin=0.2)
    with pytest.raises(ArgumentError, match="Q_eta"):
        MpcConfig(Q_eta=(1.0, 0.0, 1.0))


def test_weights_default_per_variant() -> None:
    """Weights left out take the variant's defaults (`VARIANT_WEIGHTS`), also after
    ``dataclasses.replace(cfg, variant=...)``; configured ones are kept; the OCP's stage Hessian
    in the decisions is ``2 (R + R_rate + R_rate)`` (this stage's and the next stage's rate
    term share ``u_k``; here ``2 (R + R_rate)`` of one stage's cost)."""
    import dataclasses

    from gnc.mpc.config import VARIANT_WEIGHTS, WEIGHTS
    from gnc.mpc.solver import _qp_data

    assert VARIANT_WEIGHTS["tau"]["R_rate"] != VARIANT_WEIGHTS["thruster"]["R_rate"]
    tau = MpcConfig(N=4)
    thr = dataclasses.replace(tau, variant="thruster")
    for name in WEIGHTS:
        assert tau.weight(name) == VARIANT_WEIGHTS["tau"][name]
        assert thr.weight(name) == VARIANT_WEIGHTS["thruster"][name]
    assert thr == MpcConfig(N=4, variant="thruster")
    given = dataclasses.replace(MpcConfig(N=4, R_rate=(3.0,)), variant="thruster")
    assert given.weight("R_rate") == (3.0,) and given.weight("Q_eta") == thr.weight("Q_eta")
    assert "R_rate" not in tau.to_table() and mpc_config_from_table(tau.to_table()) == tau
    for cfg in (tau, given):
        ocp = build_ocp("voyager", cfg)
        H = np.array(ca.DM(_qp_data(ocp)[0](np.zeros(3), np.zeros(3), np.zeros(ocp.m))[0]))
        iu = 6 + ocp.m
        force = ~ocp.is_angle
        r_u = cfg.weights("R", int(force.sum()))
        r_du = cfg.weights("R_rate", int(force.sum()))
        np.testing.assert_allclose(np.diag(H)[iu : iu + ocp.m][force], 2 * (r_u + r_du))
        np.testing.assert_allclose(np.diag(H)[2], 2 * cfg.weight("Q_eta")[2])
    with pytest.raises(ArgumentError, match="weights"):
        tau.weight("N")
