"""The MPC tick: the fused control tick with the model-predictive controller in place of DP PID.

``<prefix>_tick_<observer>_mpc`` is `gnc.tick.control_tick_function`'s tick (same ports, same
modes 0-3, composed from the same bundle Functions) plus the mode ``4`` (`gnc.rt.modes.Mode.MPC`):
dynamic positioning on the bundle's compiled MPC ``<prefix>_mpc_<variant>`` (`gnc.mpc`), with
the DP PID as its fallback. Extra ports: the state ``w_mpc`` (the MPC's warm start, fed by
``w_mpc_next``) and the outputs ``mpc_status``, ``mpc_fallback``, ``mpc_cost``,
``mpc_iters``.

In mode 4, per tick:

1. the observer's estimate ``x_hat`` (as in the PID tick);
2. the DP reference filter steps from its state as in mode 0 and is propagated ``N`` further
   steps towards the held target ``eta_r`` (`horizon_reference`): the MPC tracks that
   trajectory, ``eta_ref`` / ``nu_ref`` (stage-major, stage 0 = this tick's ``eta_d``);
3. the DP PID runs as in mode 0 (its back-calculation anti-windup on the achieved load keeps
   it tracking the applied command, so that the fallback and a switch to mode 0 take over
   from where the MPC was);
4. the MPC solves from ``x_hat`` with the previous applied input ``u_prev`` (variant ``tau``:
   the multiplexer's previous load; variant ``thruster``: the allocator state's forces and
   servo angles, which hold the applied ones in every mode) and the warm start ``w_mpc``;
5. if the MPC is healthy (``status`` 0, or 1 for the real-time iteration whose one step per
   tick is the iteration cap by design; every output finite; the warm start finite) its load
   is applied: variant ``tau`` through the dynamic allocator; variant ``thruster`` its own
   forces and servo angles (clamped into the thruster limits), the allocator's state then
   set to them. The multiplexer's memory is set to the applied load (`gnc.control.mux.held_memory`).
   Otherwise (``mpc_fallback`` 1) the tick runs the DP PID's command through the
   multiplexer as mode 0, which blends from the MPC's last load (bumpless).

Mode ``5`` (`gnc.rt.modes.Mode.MPC_PATH`): path following on the same MPC. The horizon
reference is the LOS segment ``wp_from -> wp_to`` at the speed ``U_d``
(`path_horizon_reference`: the estimate's projection on the line advanced ``U_d k dt`` per
stage, heading the path tangent, body velocity ``[U_d, 0, 0]``), fed through the OCP's own
ports ``eta_ref`` / ``nu_ref``. ILOS and PI-RFF run as in mode 3 (``y_int``, ``z_pi``,
``e_y``, ``psi_d`` as there, DP idle, its filter following the estimate), and their load is
the fallback: on a failed MPC the multiplexer passes it as in mode 3, blending from the MPC's
last load. The multiplexer's memory holds the code 4 or 5 of the tick the MPC ran.

Offset-free MPC: the MPC's disturbance input ``d`` (a slowly varying load, NED forces and the
yaw moment [N, N, N m], `gnc.mpc.ocp`) is the passive observer's bias estimate ``b_hat``, and
for the EKF (no bias state in the bundle's) and the truth observer the estimate of
`gnc.mpc.disturbance` (the state ``z_dist`` (10) -> ``z_dist_next``; a non-finite one
restarts at zero). It runs in every mode, so that the MPC starts with a settled estimate;
the output ``mpc_d`` (3) is the ``d`` of the tick.

Switching from PID (or any mode) to MPC is bumpless by the MPC's own rate limits on its input
relative to ``u_prev``; switching from MPC to any mode goes through the multiplexer's blend.
In modes 0-3 the MPC is not evaluated (a conditional call), its warm start is held and
``mpc_status`` reads 0.

``mpc_status``: the MPC's ``status`` (0 converged, 1 iteration cap, 2 non-finite or
infeasible; 2 also for a non-finite warm start, then the MPC runs from the zero warm start);
``mpc_fallback``: 1 where mode 4 or 5 fell back to the PID; ``mpc_cost`` and ``mpc_iters`` the
MPC's.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import casadi as ca
import numpy as np

from gnc.allocation._core import Layout, clamp_limits
from gnc.control._common import ssa
from gnc.control.mux import held_memory
from gnc.errors import ArgumentError
from gnc.rt.modes import Mode
from gnc.symbolic import Rz
from gnc.tick import ControllerBlock, _guard_states, _named_function, _Observer, _sane

__all__ = [
    "MPC_OUTPUTS",
    "horizon_reference",
    "mpc_tick_function",
    "mpc_variant",
    "path_horizon_reference",
]

#: Outputs of the MPC tick beyond the PID tick's (logged by the harness in this order).
MPC_OUTPUTS = ("mpc_status", "mpc_fallback", "mpc_cost", "mpc_iters")

_MPC_IN = ("x0", "eta_ref", "nu_ref", "u_prev", "w", "mask", "d")
_MPC_OUT = ("tau", "f", "alpha", "w_next", "status", "cost", "iters")


def mpc_variant(mpc: ca.Function) -> str:
    """``"tau"`` or ``"thruster"``: the variant of an MPC Function named ``..._mpc_<variant>``.

    Raises
    ------
    ArgumentError
        Another name, or ports other than the MPC contract's.
    """
    name = mpc.name()
    variant = name.rsplit("_mpc_", 1)[-1] if "_mpc_" in name else ""
    if variant not in ("tau", "thruster"):
        raise ArgumentError(f"MPC function {name!r} must be named <prefix>_mpc_tau or _thruster")
    if tuple(mpc.name_in()) != _MPC_IN or tuple(mpc.name_out()) != _MPC_OUT:
        raise ArgumentError(
            f"{name}: ports must be {_MPC_IN} -> {_MPC_OUT}, got "
            f"{tuple(mpc.name_in())} -> {tuple(mpc.name_out())}"
        )
    return variant


def horizon_reference(
    ref: ca.Function, x_d: ca.MX, eta_r: ca.MX, horizon: int, psi0: ca.MX
) -> tuple[ca.MX, ca.MX]:
    """The DP reference filter's trajectory over the MPC horizon, stage-major.

    Parameters
    ----------
    ref : casadi.Function
        ``<prefix>_ref_filter(x_d, eta_r) -> x_d_next, eta_d, eta_d_dot, eta_d_ddot``.
    x_d : MX (9)
        Filter state of stage 0 (``[eta_d; eta_d_dot; eta_d_ddot]``, NED).
    eta_r : MX (3)
        Target pose, held over the horizon [m, m, rad].
    horizon : int
        ``N``: stages ``0..N`` are returned (``N + 1``).
    psi0 : MX (1)
        Heading [rad] the reference yaw is unwrapped around (the estimate's): stage ``k``'s
        yaw is ``psi0 + ssa(psi_d_k - psi0)``, continuous across ``+-pi``.

    Returns
    -------
    eta_ref, nu_ref : MX (3 (N + 1))
        ``[eta_d_0; eta_d_1; ...]`` (NED pose) and ``[nu_d_0; ...]``, ``nu_d_k =
        R(psi_d_k)^T eta_d_dot_k`` (body velocity).
    """
    if horizon < 1:
        raise ArgumentError(f"horizon must be >= 1, got {horizon}")
    etas, nus = [], []
    xk = x_d
    for k in range(horizon + 1):
        eta_k, v_k = xk[0:3], xk[3:6]
        psi_k = psi0 + ssa(eta_k[2] - psi0)
        etas.append(ca.vertcat(eta_k[0], eta_k[1], psi_k))
        nus.append(Rz(eta_k[2]).T @ v_k)
        if k < horizon:
            xk = ref(xk, eta_r)[0]
    return ca.vertcat(*etas), ca.vertcat(*nus)


def path_horizon_reference(
    p: ca.MX,
    wp_from: ca.MX,
    wp_to: ca.MX,
    U_d: ca.MX,
    dt: float,
    horizon: int,
    psi0: ca.MX,
) -> tuple[ca.MX, ca.MX]:
    """The LOS path's reference over the MPC horizon (mode ``mpc_path``), stage-major.

    Stage ``k``'s pose lies on the straight line through ``wp_from -> wp_to`` at the
    along-track distance ``s_k = s_0 + U_d k dt``, ``s_0`` that of the projection of ``p``
    onto the line; its heading is the path tangent ``psi_p = atan2(dE, dN)`` and its body
    velocity ``[U_d, 0, 0]``. The line continues beyond ``wp_to`` (the mission switches the
    segment at the waypoint; a stop there would contradict the speed reference).

    The OCP's pose error is taken in the reference's body axes, ``R(psi_ref)^T (p - p_ref)``
    (`gnc.mpc.ocp`): with the reference on the path and its x axis along the tangent, the
    lateral entry is the cross-track error of the predicted position and the longitudinal one
    its lag behind a point moving at ``U_d`` (0 at stage 0 by construction). So the tracking
    cost penalises cross-track error with ``Q_eta[1]``, along-track lag with ``Q_eta[0]``,
    heading off the tangent with ``Q_eta[2]`` and speed error with ``Q_nu``, through the OCP's
    unchanged ports ``eta_ref`` / ``nu_ref``.

    Parameters
    ----------
    p : MX (2)
        Estimated position [m] NED.
    wp_from, wp_to : MX (2)
        The segment's waypoints [m] NED (coincident: every stage at ``wp_from``, heading 0).
    U_d : MX (1)
        Surge speed along the path [m/s].
    dt : float
        Stage spacing [s] (the control period).
    horizon : int
        ``N``: stages ``0..N`` are returned.
    psi0 : MX (1)
        Heading [rad] the tangent is unwrapped around: ``psi0 + ssa(psi_p - psi0)``.

    Returns
    -------
    eta_ref, nu_ref : MX (3 (N + 1))
        ``[x_k, y_k, psi_k]`` (NED pose) and ``[U_d, 0, 0]`` (body) per stage.
    """
    if horizon < 1:
        raise ArgumentError(f"horizon must be >= 1, got {horizon}")
    d = wp_to - wp_from
    length = ca.sqrt(ca.sumsqr(d))
    t = ca.if_else(length > 1e-9, d / ca.fmax(length, 1e-9), ca.DM.zeros(2))
    s0 = ca.dot(t, p - wp_from)
    psi_p = ca.atan2(t[1], t[0])
    psi_k = psi0 + ssa(psi_p - psi0)
    etas, nus = [], []
    for k in range(horizon + 1):
        pk = wp_from + (s0 + U_d * (k * dt)) * t
        etas.append(ca.vertcat(pk, psi_k))
        nus.append(ca.vertcat(U_d, 0.0, 0.0))
    return ca.vertcat(*etas), ca.vertcat(*nus)


def _idle_mpc(mpc: ca.Function) -> ca.Function:
    """The MPC's stand-in outside mode 4: zero outputs, warm start held, status 0."""
    ins = [ca.MX.sym(n, mpc.sparsity_in(n)) for n in _MPC_IN]
    w = ins[_MPC_IN.index("w")]
    outs = [w if n == "w_next" else ca.MX.zeros(mpc.sparsity_out(n)) for n in _MPC_OUT]
    return ca.Function(f"{mpc.name()}_idle", ins, outs, list(_MPC_IN), list(_MPC_OUT))


def mpc_tick_function(
    functions: Mapping[str, ca.Function],
    prefix: str,
    params: Any,
    *,
    observer: str,
    Q: np.ndarray,
    R_pose: np.ndarray,
    gate: float,
    horizon: int,
    dt: float,
    fallback_on_cap: bool = True,
    disturbance_T: float = 3.0,
) -> ca.Function:
    """Build ``<prefix>_tick_<observer>_mpc`` from the bundle's Functions (module docstring).

    Parameters
    ----------
    functions : mapping of name -> casadi.Function
        Those of `gnc.tick.control_tick_function` and one MPC ``<prefix>_mpc_tau`` or
        ``<prefix>_mpc_thruster`` (`gnc.mpc.mpc_functions`).
    prefix : str
        ``<vessel>_3dof``.
    params : VesselParams
        The vessel (thruster limits for the clamp of the thruster variant's forces; the model
        of the disturbance estimate).
    observer : {'ekf', 'passive', 'truth'}
    Q, R_pose, gate
        As `gnc.tick.control_tick_function`.
    horizon : int
        The MPC's horizon ``N`` (its ``eta_ref`` has ``3 (N + 1)`` entries).
    dt : float
        The MPC's stage period [s] (the control period): the spacing of the path reference.
    fallback_on_cap : bool
        Fall back to the PID also on ``status`` 1 (iteration cap): right for an iterated SQP
        (``sqp``, ``sqpmethod``: the cap means not converged); ``False`` for the real-time
        iteration (``rti``), whose single iteration per tick is status 1 by design. A status
        2 or a non-finite output always falls back.
    disturbance_T : float
        Time constant [s] of the disturbance estimate (observers ``ekf``, ``truth``;
        `gnc.mpc.disturbance`, `MpcConfig.disturbance_T`).

    Returns
    -------
    casadi.Function
        The PID tick's ports plus ``w_mpc`` -> ``w_mpc_next`` (and ``z_dist`` ->
        ``z_dist_next`` for ``ekf`` and ``truth``), `MPC_OUTPUTS` (1 each) and ``mpc_d`` (3).
    """
    from gnc.mpc.disturbance import DISTURBANCE_STATE_SIZE, disturbance_estimator

    found = [n for n in (f"{prefix}_mpc_thruster", f"{prefix}_mpc_tau") if n in functions]
    if len(found) != 1:
        raise ArgumentError(
            f"mpc_tick_function needs exactly one of {prefix}_mpc_tau, {prefix}_mpc_thruster "
            f"among the functions, got {found or 'none'}"
        )
    mpc = functions[found[0]]
    variant = mpc_variant(mpc)
    if int(mpc.numel_in("eta_ref")) != 3 * (horizon + 1):
        raise ArgumentError(
            f"{mpc.name()}: eta_ref has {mpc.numel_in('eta_ref')} entries, the horizon "
            f"{horizon} needs {3 * (horizon + 1)}"
        )
    ob = _Observer(functions, prefix, observer, Q, R_pose, gate)
    blk = ControllerBlock(functions, prefix, ob, dp_modes=(Mode.MPC,), path_modes=(Mode.MPC_PATH,))
    v, x_hat, z_alloc, mask = blk.v, blk.x_hat, blk.z_alloc, blk.mask
    w_mpc = ca.MX.sym("w_mpc", mpc.size1_in("w"))
    states = {"w_mpc": w_mpc}
    mpc_dp, mpc_path = blk.is_mode(Mode.MPC), blk.is_mode(Mode.MPC_PATH)
    mpc_on = ca.logic_or(mpc_dp, mpc_path)
    # the load disturbance: the observer's bias, else this tick's own estimate
    if ob.b_hat is not None:
        d_hat, dist_next = ob.b_hat, {}
    else:
        est = disturbance_estimator(params, dt=dt, T=disturbance_T)
        z_dist = states["z_dist"] = ca.MX.sym("z_dist", DISTURBANCE_STATE_SIZE)
        # a corrupted estimator state restarts (zeros: unprimed, no disturbance)
        z_dist_next, d_hat = est(ca.if_else(_sane(z_dist), z_dist, 0.0), x_hat, ob.tau_prev)
        dist_next = {"z_dist_next": z_dist_next}
    # the MPC, evaluated in modes 4 and 5 only
    alloc = blk.alloc
    ns = int(alloc.size1_in("state"))
    nf, n_az = int(alloc.numel_out("f")), int(alloc.numel_out("alpha"))
    if variant == "tau":
        u_prev = v["m_mux"][4:7]  # the load applied last tick
    else:
        u_prev = ca.vertcat(z_alloc[0:nf], z_alloc[ns - n_az : ns])
    eta_dp, nu_dp_h = horizon_reference(
        functions[f"{prefix}_ref_filter"], blk.x_d_dp, v["eta_r"], horizon, x_hat[2]
    )
    eta_pa, nu_pa = path_horizon_reference(
        x_hat[0:2], v["wp_from"], v["wp_to"], v["U_d"], dt, horizon, x_hat[2]
    )
    eta_h = ca.if_else(mpc_path, eta_pa, eta_dp)
    nu_h = ca.if_else(mpc_path, nu_pa, nu_dp_h)
    w_ok = _sane(w_mpc)
    solve = ca.Function.if_else(f"{mpc.name()}_switch", mpc, _idle_mpc(mpc))
    m_out = solve(mpc_on, x_hat, eta_h, nu_h, u_prev, ca.if_else(w_ok, w_mpc, 0.0), mask, d_hat)
    r = dict(zip(_MPC_OUT, m_out, strict=True))
    finite = _sane(ca.vertcat(r["tau"], r["f"], r["alpha"], r["cost"]))
    healthy = r["status"] < (0.5 if fallback_on_cap else 1.5)
    ok = ca.logic_and(ca.logic_and(healthy, finite), w_ok)
    use = ca.logic_and(mpc_on, ok)
    # the multiplexer: mode 4 counts as DP (the PID's load, the fallback), mode 5 as path
    # (ILOS + PI-RFF's load, the fallback)
    mode_mux = ca.if_else(mpc_dp, float(Mode.DP), ca.if_else(mpc_path, float(Mode.PATH), v["mode"]))
    m_mux_mux, tau_mux = blk.mux(mode_mux)
    if variant == "tau":
        tau_mpc = ca.if_else(use, r["tau"], 0.0)
        tau_cmd = ca.if_else(use, tau_mpc, tau_mux)
        alloc_out = blk.allocate(tau_cmd)
        f, tau_ach = alloc_out["f"], alloc_out["tau_ach"]
        alpha, z_alloc_next = alloc_out["alpha"], alloc_out["state_next"]
    else:
        lay = Layout(params, 3, None)
        fs = ca.SX.sym("f", nf)
        clamp = ca.Function(f"{prefix}_mpc_clamp", [fs], [clamp_limits(lay, fs)], ["f"], ["f_ok"])
        f_mpc = clamp(ca.if_else(use, r["f"], 0.0))
        alpha_mpc = ca.if_else(use, r["alpha"], 0.0)
        tau_mpc = ca.DM(lay.B) @ f_mpc
        tau_cmd = ca.if_else(use, tau_mpc, tau_mux)
        alloc_out = blk.allocate(tau_cmd)
        za = alloc_out["state_next"]
        f = ca.if_else(use, f_mpc, alloc_out["f"])
        alpha = ca.if_else(use, alpha_mpc, alloc_out["alpha"])
        tau_ach = ca.if_else(use, tau_mpc, alloc_out["tau_ach"])
        # the allocator carries the applied forces and servo angles (its next start, u_prev)
        z_alloc_next = ca.if_else(use, ca.vertcat(f_mpc, za[nf : ns - n_az], alpha_mpc), za)
    m_mux_next = ca.if_else(use, held_memory(blk.sel, tau_cmd), m_mux_mux)
    w_next = ca.if_else(_sane(r["w_next"]), r["w_next"], 0.0)
    outs = blk.outputs(
        m_mux_next=m_mux_next,
        z_alloc_next=z_alloc_next,
        tau_cmd=tau_cmd,
        f=f,
        tau_ach=tau_ach,
        states={"w_mpc_next": ca.if_else(mpc_on, w_next, w_mpc), **dist_next},
        extra={
            "alpha": alpha,
            "alloc_fault": alloc_out["fault"],
            "mpc_status": ca.if_else(w_ok, r["status"], 2.0),
            "mpc_fallback": ca.logic_and(mpc_on, ca.logic_not(ok)),
            "mpc_cost": r["cost"],
            "mpc_iters": r["iters"],
            "mpc_d": d_hat,
        },
    )
    name = f"{prefix}_tick_{observer}_mpc"
    core = _named_function(f"{name}_core", blk.inputs(states), outs)
    return _guard_states(core, name, observer)
