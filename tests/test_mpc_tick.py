"""The MPC tick (`gnc.tick_mpc`) on CasADi Functions: modes, horizon reference, bumpless
switching to and from the DP PID, the fallback on a failed MPC, the stack's mode guard.

Oracles: the PID tick of `gnc.tick` (the MPC tick must equal it outside mode ``mpc`` and on a
fallback), the reference filter stepped numerically, the tau rate limit of `gnc.mpc.tau_box`.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from gnc import allocation, control, observers
from gnc.allocation.config import DynamicConfig
from gnc.bundles import DEFAULT_DYNAMIC_ALLOCATOR
from gnc.design.gains import default_gains
from gnc.models import VesselModel, fleet, rk4
from gnc.mpc import MpcConfig, mpc_functions, tau_box
from gnc.observers.noise import load_ekf_noise
from gnc.rt.modes import Mode
from gnc.tick import control_tick_function
from gnc.tick_mpc import MPC_OUTPUTS, horizon_reference, mpc_tick_function

VESSEL, PREFIX, DT, N = "voyager", "voyager_3dof", 0.02, 20


@pytest.fixture(scope="module")
def parts():
    """The bundle Functions of C/S Voyager, the PID tick and the MPC ticks (tau variant: RTI;
    an iterated SQP capped at one step, whose status is then always 1)."""
    params = fleet.load(VESSEL)
    gains = default_gains(params, controller_rate_hz=1 / DT)
    fs = [
        *observers.bundle_functions(params, dt=DT),
        *control.bundle_functions(params, gains=gains, dt=DT, feedforward=True),
        *allocation.bundle_functions(
            params, dt=DT, dynamic=DynamicConfig(dt=DT, **dict(DEFAULT_DYNAMIC_ALLOCATOR))
        ),
    ]
    by = {f.name(): f for f in fs}
    noise = load_ekf_noise(params, dof=3, dt=DT, bias=False)
    kw = {"observer": "truth", "Q": noise.Q, "R_pose": noise.R_pose, "gate": np.inf}
    cfg = MpcConfig(N=N, dt=DT)
    ticks = {}
    for key, c, cap in (
        ("rti", cfg, False),
        ("capped", dataclasses.replace(cfg, solver="sqp", max_iter=1, tol=1e-300), True),
    ):
        fns = dict(by, **mpc_functions(params, c))
        ticks[key] = mpc_tick_function(
            fns, PREFIX, params, horizon=N, dt=DT, fallback_on_cap=cap, **kw
        )
    pid = control_tick_function(by, PREFIX, **kw)
    return {"params": params, "by": by, "pid": pid, "cfg": cfg, **ticks}


def _inputs(tick: ca.Function, rng: np.random.Generator, mode: Mode) -> dict:
    """Random but sane tick inputs (random controller states, the target 0.5 m away)."""
    args = {n: np.zeros(tick.numel_in(n)) for n in tick.name_in()}
    x = np.concatenate([rng.uniform(-0.3, 0.3, 3), rng.uniform(-0.05, 0.05, 3)])
    args["x_true"] = x
    args["x_d"][:6] = x + rng.uniform(-0.05, 0.05, 6)
    args["z_pid"][:3] = rng.uniform(-0.05, 0.05, 3)
    args["eta_r"] = x[:3] + np.array([0.4, -0.3, 0.2])
    args["m_mux"][0] = float(mode)
    args["mask"] = np.ones(tick.numel_in("mask"))
    args["mode"] = np.array([float(mode)])
    args["U_d"] = np.array([0.2])
    args["wp_to"] = np.array([2.0, 1.0])
    return args


def _call(tick: ca.Function, args: dict) -> dict:
    out = tick.call({n: ca.DM(v) for n, v in args.items() if n in tick.name_in()})
    return {k: np.array(v, dtype=float).reshape(-1) for k, v in out.items()}


@pytest.mark.parametrize("mode", [Mode.DP, Mode.VELOCITY, Mode.MANUAL, Mode.PATH])
def test_other_modes_equal_the_pid_tick(parts, mode):
    """Outside mode 'mpc' the MPC tick is the PID tick, output for output, and the MPC
    is not run (warm start held, status 0)."""
    rng = np.random.default_rng(int(mode))
    args = _inputs(parts["rti"], rng, mode)
    args["tau_manual"] = np.array([0.3, -0.2, 0.05])
    args["w_mpc"] = rng.normal(size=args["w_mpc"].size)
    got, want = _call(parts["rti"], args), _call(parts["pid"], args)
    for name, value in want.items():
        np.testing.assert_allclose(got[name], value, rtol=0, atol=1e-12, err_msg=name)
    np.testing.assert_array_equal(got["w_mpc_next"], args["w_mpc"])
    assert got["mpc_status"][0] == 0 and got["mpc_fallback"][0] == 0


def test_horizon_reference_is_the_filter_propagated(parts):
    """Stage k of the horizon is the reference filter stepped k times from the tick's filter
    state (pose NED, yaw unwrapped around the estimate's heading; velocity in the body)."""
    ref = parts["by"][f"{PREFIX}_ref_filter"]
    x_d, eta_r, psi0 = ca.MX.sym("x_d", 9), ca.MX.sym("eta_r", 3), ca.MX.sym("psi0")
    f = ca.Function("h", [x_d, eta_r, psi0], [*horizon_reference(ref, x_d, eta_r, N, psi0)])
    xd0 = np.array([0.1, -0.2, 3.1, 0.02, 0.01, 0.05, 0, 0, 0])
    target = np.array([1.0, 0.5, -3.0])  # across +-pi: the filter turns the short way
    psi_hat = -3.1  # the estimate on the other side of the wrap
    eta_h, nu_h = (np.array(a).reshape(N + 1, 3) for a in f(xd0, target, psi_hat))
    xk = xd0
    for k in range(N + 1):
        psi = float(xk[2])
        d = np.angle(np.exp(1j * (psi - psi_hat)))  # independent wrap: complex argument
        np.testing.assert_allclose(eta_h[k], [xk[0], xk[1], psi_hat + d], atol=1e-12)
        c, s = np.cos(psi), np.sin(psi)
        R_T = np.array([[c, s, 0], [-s, c, 0], [0, 0, 1]])
        np.testing.assert_allclose(nu_h[k], R_T @ xk[3:6], atol=1e-12)
        xk = np.array(ref(xk, target)[0]).reshape(-1)
    assert np.all(np.abs(np.diff(eta_h[:, 2])) < 0.5)  # continuous across the wrap


def _closed_loop(
    parts, key: str, schedule: list[tuple[int, Mode]], n: int, m0: Mode | None = None
) -> dict:
    """``n`` ticks of the truth-observer tick on the 3 DOF model (RK4 at the plant rate,
    2 steps per tick), the mode switched per ``schedule`` ``[(tick, mode), ...]``; the
    multiplexer starts in ``m0`` (default: the first mode)."""
    tick = parts[key]
    plant = rk4(VesselModel(parts["params"], dof=3), DT / 2)
    lay = tick_layout_state(tick)
    s = {p: np.zeros(k) for p, k, _src in lay}
    x = np.zeros(6)
    args = {n_: np.zeros(tick.numel_in(n_)) for n_ in tick.name_in()}
    args["mask"][:] = 1.0
    args["eta_r"] = np.array([0.6, -0.4, 0.4])
    modes = dict(schedule)
    s["m_mux"][0] = float(modes[0] if m0 is None else m0)
    log = {"tau": [], "fallback": [], "status": [], "x": [], "args": []}
    for k in range(n):
        mode = modes.get(k, None)
        if mode is not None:
            args["mode"] = np.array([float(mode)])
        args.update(s)
        args["x_true"] = x
        log["args"].append({a: np.copy(v) for a, v in args.items()})
        out = _call(tick, args)
        for p, _k, src in lay:
            s[p] = out[src]
        tau = out["tau_ach"]
        B = np.asarray(allocation.configuration_matrix(parts["params"], 3))
        for _ in range(2):
            x = np.array(plant(x, B @ out["f"], np.zeros(2))).reshape(-1)
        log["tau"].append(out["tau_cmd"])
        log["fallback"].append(out["mpc_fallback"][0])
        log["status"].append(out["mpc_status"][0])
        log["x"].append(x)
        assert np.all(np.isfinite(tau))
    return {k: v if k == "args" else np.array(v) for k, v in log.items()}


def tick_layout_state(tick: ca.Function) -> list:
    from gnc.tick import tick_layout

    return tick_layout(tick)["state"]


def test_switching_pid_mpc_pid_is_bumpless(parts):
    """PID -> MPC -> PID: the load changes at each switch by no more than the MPC's tau rate
    limit over one period (not at all on the way back: the blend); the MPC keeps the vessel
    moving to the target."""
    k1, k2, n = 15, 45, 120
    log = _closed_loop(parts, "rti", [(0, Mode.DP), (k1, Mode.MPC), (k2, Mode.DP)], n)
    rate = tau_box(parts["params"], parts["cfg"].default_rate_limit_N_s).rate
    assert not log["fallback"].any()
    jumps = np.abs(np.diff(log["tau"], axis=0))
    # into the MPC: its rate limits on u_prev (the load applied last tick)
    assert np.all(jumps[k1 - 1] <= rate * DT + 1e-9), (jumps[k1 - 1], rate * DT)
    # back to the PID: the multiplexer holds the MPC's last load at the switch, then blends
    np.testing.assert_allclose(jumps[k2 - 1], 0.0, atol=1e-12)
    assert np.all(jumps[k2 : k2 + 20] <= rate * DT)
    # ... which is what makes it bumpless: the PID's own load at k2 (the PID tick on the same
    # state, no blend pending) differs from the MPC's last one
    raw_args = dict(log["args"][k2])
    raw_args["m_mux"] = np.copy(raw_args["m_mux"])
    raw_args["m_mux"][0] = float(Mode.DP)
    raw = _call(parts["pid"], raw_args)["tau_cmd"]
    assert np.max(np.abs(raw - log["tau"][k2 - 1])) > 1e-2
    d0 = np.hypot(*log["x"][k1 - 1, :2] - [0.6, -0.4])
    d1 = np.hypot(*log["x"][k2 - 1, :2] - [0.6, -0.4])
    assert d1 < d0


def test_nan_warm_start_falls_back_to_the_pid(parts):
    """A non-finite warm start: status 2, the PID's command (as the PID tick in mode dp),
    a finite warm start for the next tick."""
    rng = np.random.default_rng(7)
    args = _inputs(parts["rti"], rng, Mode.MPC)
    args["m_mux"][0] = float(Mode.DP)  # the previous tick ran the PID: no blend pending
    args["w_mpc"][3] = np.nan
    got = _call(parts["rti"], args)
    assert got["mpc_status"][0] == 2 and got["mpc_fallback"][0] == 1
    pid_args = dict(args, mode=np.array([float(Mode.DP)]))
    want = _call(parts["pid"], pid_args)
    for name in ("tau_cmd", "f", "tau_ach", "z_pid_next", "x_d_next", "m_mux_next"):
        np.testing.assert_allclose(got[name], want[name], rtol=0, atol=1e-12, err_msg=name)
    assert np.all(np.isfinite(got["w_mpc_next"]))
    # the same tick with a finite warm start runs the MPC (the test can fail)
    args["w_mpc"][:] = 0.0
    ok = _call(parts["rti"], args)
    assert ok["mpc_fallback"][0] == 0
    assert np.max(np.abs(ok["tau_cmd"] - want["tau_cmd"])) > 1e-6


def test_iteration_cap_falls_back_for_an_iterated_sqp(parts):
    """An SQP capped before convergence (status 1) falls back on every MPC tick: the closed
    loop then is the PID's, counted tick by tick."""
    n = 40
    log = _closed_loop(parts, "capped", [(0, Mode.MPC)], n, m0=Mode.DP)
    assert np.all(log["status"] == 1) and np.all(log["fallback"] == 1)
    pid = _closed_loop({**parts, "capped": parts["rti"]}, "capped", [(0, Mode.DP)], n)
    np.testing.assert_allclose(log["tau"], pid["tau"], rtol=0, atol=1e-9)


def test_mpc_outputs_are_logged():
    """The harness logs the MPC tick's outputs (`gnc.tick.tick_layout` row)."""
    from gnc.tick import _ROW_OUTPUTS

    assert set(MPC_OUTPUTS) <= set(_ROW_OUTPUTS)


def test_thruster_variant_applies_and_hands_over_its_forces(parts):
    """Variant 'thruster': the tick applies the MPC's forces and servo angles, writes them into
    the allocator state (the next u_prev, and where the allocator resumes), sets the
    multiplexer's memory to their load; the switch back to the PID then moves every force by
    no more than the allocator's rate limit."""
    params = parts["params"]
    cfg = dataclasses.replace(parts["cfg"], variant="thruster")
    fns = dict(parts["by"], **mpc_functions(params, cfg))
    noise = load_ekf_noise(params, dof=3, dt=DT, bias=False)
    tick = mpc_tick_function(
        fns, PREFIX, params, observer="truth", Q=noise.Q, R_pose=noise.R_pose, gate=np.inf,
        horizon=N, dt=DT, fallback_on_cap=False,
    )  # fmt: skip
    args = _inputs(tick, np.random.default_rng(3), Mode.MPC)
    lay = tick_layout_state(tick)
    for _ in range(25):  # the vessel held still: the MPC's forces grow at their rate limits
        out = _call(tick, args)
        assert out["mpc_fallback"][0] == 0
        args.update({p: out[src] for p, _k, src in lay})
    nf, n_az = out["f"].size, out["alpha"].size
    z = out["z_alloc_next"]
    np.testing.assert_array_equal(z[:nf], out["f"])
    np.testing.assert_array_equal(z[z.size - n_az :], out["alpha"])
    B = np.asarray(allocation.configuration_matrix(params, 3))
    np.testing.assert_allclose(out["tau_ach"], B @ out["f"], atol=1e-12)
    np.testing.assert_allclose(out["m_mux_next"], [Mode.MPC, 0, 0, 0, *out["tau_ach"]], atol=1e-12)
    rates = np.concatenate(
        [[t.rate_limit_N_s or 2.0] * (1 if t.kind == "fixed" else 2) for t in params.thrusters]
    )
    # far from zero: an allocator restarting from its own (zero) forces could not reach them
    assert np.max(np.abs(out["f"]) - 2 * rates * DT) > 0
    # next tick on the PID (mode dp): the allocator starts from the MPC's forces
    nxt = dict(args, mode=np.array([float(Mode.DP)]))
    out2 = _call(tick, nxt)
    assert out2["mpc_fallback"][0] == 0
    assert np.all(np.abs(out2["f"] - out["f"]) <= rates * DT + 1e-9)
