"""Path following on the MPC (mode ``mpc_path``, `gnc.tick_mpc`) on CasADi Functions: the
horizon reference of the LOS segment, the tick's MPC load and its fallback to ILOS + PI-RFF,
bumpless switches between ``path`` and ``mpc_path``, the stack's mode guard.

Oracles: the closed form of a point moving at ``U_d`` along a straight line (checked through
distances and angles, not the module's formula), the bundle's LOS cross-track error ``e_y``,
the bundle's MPC Function called directly, the PID tick of `gnc.tick` in mode ``path``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from test_mpc_tick import DT, PREFIX, N, _call, parts, tick_layout_state  # noqa: F401

from gnc.errors import ArgumentError
from gnc.models import VesselModel, rk4
from gnc.mpc import mpc_functions, tau_box
from gnc.rt import runtime
from gnc.rt.modes import Mode
from gnc.rt.stack import ControlStack
from gnc.tick_mpc import path_horizon_reference

WP_FROM, WP_TO, U_D = np.array([-1.0, 0.5]), np.array([3.0, 2.5]), 0.2


@pytest.fixture(scope="module")
def mpc_parts(request):
    """`test_mpc_tick`'s bundle Functions and ticks (C/S Voyager, variant tau, RTI)."""
    return request.getfixturevalue("parts")


def _vec(v: ca.DM) -> np.ndarray:
    return np.array(v, dtype=float).reshape(-1)


def _path_ref() -> ca.Function:
    p, a, b = ca.MX.sym("p", 2), ca.MX.sym("a", 2), ca.MX.sym("b", 2)
    U, psi0 = ca.MX.sym("U"), ca.MX.sym("psi0")
    out = path_horizon_reference(p, a, b, U, DT, N, psi0)
    return ca.Function("path_ref", [p, a, b, U, psi0], list(out))


def test_path_horizon_lies_on_the_segment_spaced_U_d_dt():
    """Straight segment, random positions and headings: every stage on the line, stage 0 the
    foot of the perpendicular from the position, consecutive stages ``U_d dt`` apart towards
    ``wp_to``; heading the tangent (within pi of the estimate's), body velocity [U_d, 0, 0]."""
    f = _path_ref()
    rng = np.random.default_rng(0)
    for _ in range(20):
        a, b = rng.uniform(-10, 10, 2), rng.uniform(-10, 10, 2)
        p, U, psi0 = rng.uniform(-10, 10, 2), rng.uniform(0.05, 0.5), rng.uniform(-9, 9)
        eta, nu = (np.array(v).reshape(N + 1, 3) for v in f(p, a, b, U, psi0))
        d = b - a
        for e in eta:  # on the line: zero cross product with the direction
            assert abs(np.cross(d, e[:2] - a)) / np.linalg.norm(d) < 1e-9
        assert abs(np.dot(eta[0, :2] - p, d)) < 1e-9  # the perpendicular's foot
        steps = np.diff(eta[:, :2], axis=0)
        np.testing.assert_allclose(np.linalg.norm(steps, axis=1), U * DT, rtol=1e-9)
        assert np.all(steps @ d > 0)  # towards wp_to
        np.testing.assert_allclose(np.cos(eta[:, 2]) * np.linalg.norm(d), d[0], atol=1e-9)
        np.testing.assert_allclose(np.sin(eta[:, 2]) * np.linalg.norm(d), d[1], atol=1e-9)
        assert np.all(np.abs(eta[:, 2] - psi0) <= np.pi + 1e-12)
        np.testing.assert_allclose(nu, np.tile([U, 0.0, 0.0], (N + 1, 1)), atol=0)


def test_lateral_pose_error_is_the_los_cross_track_error(mpc_parts):
    """The OCP's pose error in the reference's body axes at stage 0 is ``[0, e_y]``, ``e_y``
    the bundle's LOS cross-track error (+ starboard): what makes the pose cost a cross-track
    penalty."""
    f, los = _path_ref(), mpc_parts["by"][f"{PREFIX}_los"]
    rng = np.random.default_rng(1)
    for _ in range(10):
        p = rng.uniform(-5, 5, 2)
        eta = np.array(f(p, WP_FROM, WP_TO, U_D, 0.3)[0]).reshape(N + 1, 3)
        c, s = np.cos(eta[0, 2]), np.sin(eta[0, 2])
        err = np.array([[c, s], [-s, c]]) @ (p - eta[0, :2])
        e_y = float(los(np.zeros(2), np.r_[p, 0.3], WP_FROM, WP_TO, U_D)[3])
        np.testing.assert_allclose(err, [0.0, e_y], atol=1e-9)


def _path_inputs(tick: ca.Function, rng: np.random.Generator, mode: Mode) -> dict:
    """Tick inputs of a vessel near the segment, moving along it; memory code ``path``."""
    args = {n: np.zeros(tick.numel_in(n)) for n in tick.name_in()}
    psi = float(np.arctan2(*(WP_TO - WP_FROM)[::-1]))
    p = WP_FROM + np.array([0.8, 0.1]) + rng.uniform(-0.2, 0.2, 2)
    x = np.r_[p, psi + 0.1, 0.15, 0.01, 0.0]
    args.update(x_true=x, mode=np.array([float(mode)]), U_d=np.array([U_D]))
    args.update(wp_from=WP_FROM, wp_to=WP_TO, mask=np.ones(tick.numel_in("mask")))
    args["m_mux"][0] = float(Mode.PATH)
    args["m_mux"][4:7] = rng.uniform(-0.1, 0.1, 3)
    args["z_pi"][:] = rng.uniform(-0.02, 0.02, args["z_pi"].size)
    return args


def test_mpc_path_mode_applies_the_mpc_on_the_path_reference(mpc_parts):
    """Mode ``mpc_path``: the load is the bundle's MPC solved on the path horizon (called
    here directly), the multiplexer remembers it under code 5, the LOS outputs are logged,
    and DP is idle (its filter follows the estimate)."""
    tick = mpc_parts["rti"]
    args = _path_inputs(tick, np.random.default_rng(2), Mode.MPC_PATH)
    got = _call(tick, args)
    assert got["mpc_fallback"][0] == 0
    x = args["x_true"]
    eta_h, nu_h = _path_ref()(x[:2], WP_FROM, WP_TO, U_D, x[2])
    mpc = mpc_functions(mpc_parts["params"], mpc_parts["cfg"])[f"{PREFIX}_mpc_tau"]
    want = mpc(x0=x, eta_ref=eta_h, nu_ref=nu_h, u_prev=args["m_mux"][4:7],
               w=args["w_mpc"], mask=args["mask"])  # fmt: skip
    np.testing.assert_allclose(got["tau_cmd"], _vec(want["tau"]), rtol=0, atol=1e-12)
    np.testing.assert_allclose(got["w_mpc_next"], _vec(want["w_next"]), atol=1e-12)
    np.testing.assert_allclose(got["m_mux_next"], np.r_[5.0, 0, 0, 0, got["tau_cmd"]])
    pid = _call(mpc_parts["pid"], dict(args, mode=np.array([float(Mode.PATH)])))
    for name in ("e_y", "psi_d", "y_int_next", "z_pi_next", "x_d_next", "z_pid_next"):
        np.testing.assert_allclose(got[name], pid[name], rtol=0, atol=1e-12, err_msg=name)
    assert abs(got["e_y"][0]) > 1e-3
    assert np.max(np.abs(got["tau_cmd"] - pid["tau_cmd"])) > 1e-6  # not the PID's load


def test_mpc_path_falls_back_to_ilos_pi_rff(mpc_parts):
    """A non-finite warm start in mode ``mpc_path``: status 2, fallback counted, and the
    tick is the PID tick in mode ``path`` output for output (ILOS + PI-RFF's load)."""
    args = _path_inputs(mpc_parts["rti"], np.random.default_rng(3), Mode.MPC_PATH)
    args["w_mpc"][5] = np.inf
    got = _call(mpc_parts["rti"], args)
    assert got["mpc_status"][0] == 2 and got["mpc_fallback"][0] == 1
    want = _call(mpc_parts["pid"], dict(args, mode=np.array([float(Mode.PATH)])))
    for name in ("tau_cmd", "f", "tau_ach", "m_mux_next", "y_int_next", "z_pi_next", "e_y"):
        np.testing.assert_allclose(got[name], want[name], rtol=0, atol=1e-12, err_msg=name)
    assert np.all(np.isfinite(got["w_mpc_next"]))


def test_switching_path_mpc_path_is_bumpless(mpc_parts):
    """path -> mpc_path -> path on the 3 DOF model: into the MPC the load moves by no more
    than its rate limit over one period, back to ILOS + PI-RFF not at all at the switch (the
    multiplexer's blend from the MPC's last load), then smoothly; no fallback."""
    tick = mpc_parts["rti"]
    plant = rk4(VesselModel(mpc_parts["params"], dof=3), DT / 2)
    lay = tick_layout_state(tick)
    s = {p: np.zeros(k) for p, k, _src in lay}
    s["m_mux"][0] = float(Mode.PATH)
    args = _path_inputs(tick, np.random.default_rng(4), Mode.PATH)
    # at speed, and slow enough for PI-RFF's load to lie inside the MPC's box (0.2 m/s needs
    # about 0.70 N of surge on C/S Voyager, the inner box gives 0.68 N)
    args["U_d"] = np.array([0.15])
    x = np.r_[args["x_true"][:3], 0.15, 0.0, 0.0]
    k1, k2, n = 20, 60, 90
    taus, fallbacks = [], []
    for k in range(n):
        mode = Mode.MPC_PATH if k1 <= k < k2 else Mode.PATH
        args.update(s, mode=np.array([float(mode)]), x_true=x)
        out = _call(tick, args)
        s = {p: out[src] for p, _k, src in lay}
        taus.append(out["tau_cmd"])
        fallbacks.append(out["mpc_fallback"][0])
        for _ in range(2):
            x = _vec(plant(x, out["tau_ach"], np.zeros(2)))
    taus = np.array(taus)
    assert not any(fallbacks)
    box = tau_box(mpc_parts["params"], mpc_parts["cfg"].default_rate_limit_N_s)
    rate = box.rate
    # the precondition of a bumpless entry: the load before it is one the MPC may apply
    assert np.all(np.abs(taus[k1 - 1]) <= box.hi), (taus[k1 - 1], box.hi)
    jumps = np.abs(np.diff(taus, axis=0))
    # (within the interior-point QP's tolerance, qp_tol 1e-6)
    assert np.all(jumps[k1 - 1] <= rate * DT + 1e-6), (jumps[k1 - 1] - rate * DT)
    np.testing.assert_allclose(jumps[k2 - 1], 0.0, atol=1e-12)
    assert np.all(jumps[k2 : k2 + 20] <= rate * DT + 1e-6)


def test_mpc_path_needs_an_mpc_bundle(voyager_library):
    """A bundle without MPC refuses mode ``mpc_path`` in one line, as it refuses ``mpc``."""
    rt = runtime.load(voyager_library)
    with pytest.raises(ArgumentError, match="^mode 'mpc_path' needs an MPC bundle"):
        ControlStack(rt, observer="truth", mode="mpc_path")
    stack = ControlStack(rt, observer="truth", mode="path")
    with pytest.raises(ArgumentError, match="^mode 'mpc_path' needs an MPC bundle"):
        stack.set_mode(Mode.MPC_PATH)
