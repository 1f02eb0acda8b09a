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
from gnc.tick import _guard_states, _named_function, _Observer, _sane

__all__ = [
    "MPC_OUTPUTS",
    "horizon_reference",
    "mpc_tick_function",
    "mpc_variant",
    "path_horizon_reference",
]

#: Outputs of the MPC tick beyond the PID tick's (logged by the harness in this order).
MPC_OUTPUTS = ("mpc_status", "mpc_fallback", "mpc_cost", "mpc_iters")

_MPC_IN = ("x0", "eta_ref", "nu_ref", "u_prev", "w", "mask")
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
        The vessel (thruster limits for the clamp of the thruster variant's forces).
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

    Returns
    -------
    casadi.Function
        The PID tick's ports plus ``w_mpc`` -> ``w_mpc_next`` and `MPC_OUTPUTS` (1 each).
    """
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
    ref = functions[f"{prefix}_ref_filter"]
    pid = functions[f"{prefix}_dp_pid"]
    pi = functions[f"{prefix}_pi_rff"]
    mux = functions[f"{prefix}_mux"]
    los = functions[f"{prefix}_los"]
    s = {
        "x_d": 9,
        "z_pid": pid.size1_in("z"),
        "z_pi": pi.size1_in("z"),
        "y_int": los.size1_in("y_int"),
        "m_mux": mux.size1_in("m"),
        "w_mpc": mpc.size1_in("w"),
        "mode": 1,
        "eta_r": 3,
        "nu_d": 3,
        "nu_d_dot": 3,
        "tau_manual": 3,
        "wp_from": 2,
        "wp_to": 2,
        "U_d": 1,
    }
    v = {n: ca.MX.sym(n, k) for n, k in s.items()}
    x_hat, accepted, nis = ob.update()
    sel = ca.floor(v["mode"] + 0.5)

    def is_mode(m: Mode) -> ca.MX:
        return ca.logic_and(sel > m - 0.5, sel < m + 0.5)

    mpc_dp = is_mode(Mode.MPC)
    mpc_path = is_mode(Mode.MPC_PATH)
    mpc_on = ca.logic_or(mpc_dp, mpc_path)
    dp_on = ca.logic_or(sel < Mode.DP + 0.5, mpc_dp)
    # ILOS and PI-RFF also run under the path MPC: its fallback's load, bumpless
    path_on = ca.logic_or(is_mode(Mode.PATH), mpc_path)
    pi_on = ca.logic_or(is_mode(Mode.VELOCITY), path_on)
    # DP: reference filter and PID (also in mode 4: the MPC's reference and its fallback)
    x_d_dp, eta_d, eta_d_dot, eta_d_ddot = ref(v["x_d"], v["eta_r"])
    z_pid_dp, tau_pid = pid(
        v["z_pid"], x_hat[0:3], x_hat[3:6], eta_d, eta_d_dot, eta_d_ddot, ob.tau_prev
    )
    follow = ca.vertcat(x_hat[0:3], Rz(x_hat[2]) @ x_hat[3:6], ca.DM.zeros(3))
    # path following and velocity tracking, as in the PID tick
    y_int_los, psi_los, nu_los, e_y_los, _s = los(
        v["y_int"], x_hat[0:3], v["wp_from"], v["wp_to"], v["U_d"]
    )
    nu_pi = ca.if_else(path_on, nu_los, v["nu_d"])
    nu_pi_dot = ca.if_else(path_on, ca.DM.zeros(3), v["nu_d_dot"])
    z_pi_vel, tau_vel = pi(v["z_pi"], x_hat[3:6], nu_pi, nu_pi_dot, ob.tau_prev)
    # the MPC, evaluated in mode 4 only
    alloc = functions[f"{prefix}_alloc_dynamic"]
    ns = int(alloc.size1_in("state"))
    nf, n_az = int(alloc.numel_out("f")), int(alloc.numel_out("alpha"))
    z_alloc = ca.MX.sym("z_alloc", ns)
    mask = ca.MX.sym("mask", alloc.size1_in("mask"))
    if variant == "tau":
        u_prev = v["m_mux"][4:7]  # the load applied last tick
    else:
        u_prev = ca.vertcat(z_alloc[0:nf], z_alloc[ns - n_az : ns])
    eta_dp, nu_dp_h = horizon_reference(ref, x_d_dp, v["eta_r"], horizon, x_hat[2])
    eta_pa, nu_pa = path_horizon_reference(
        x_hat[0:2], v["wp_from"], v["wp_to"], v["U_d"], dt, horizon, x_hat[2]
    )
    eta_h = ca.if_else(mpc_path, eta_pa, eta_dp)
    nu_h = ca.if_else(mpc_path, nu_pa, nu_dp_h)
    w_ok = _sane(v["w_mpc"])
    solve = ca.Function.if_else(f"{mpc.name()}_switch", mpc, _idle_mpc(mpc))
    m_out = solve(
        mpc_on, x_hat, eta_h, nu_h, u_prev, ca.if_else(w_ok, v["w_mpc"], 0.0), mask
    )
    r = dict(zip(_MPC_OUT, m_out, strict=True))
    finite = _sane(ca.vertcat(r["tau"], r["f"], r["alpha"], r["cost"]))
    healthy = r["status"] < (0.5 if fallback_on_cap else 1.5)
    ok = ca.logic_and(ca.logic_and(healthy, finite), w_ok)
    use = ca.logic_and(mpc_on, ok)
    # the multiplexer: mode 4 counts as DP (the PID's load, the fallback), mode 5 as path
    # (ILOS + PI-RFF's load, the fallback)
    mode_mux = ca.if_else(
        mpc_dp, float(Mode.DP), ca.if_else(mpc_path, float(Mode.PATH), v["mode"])
    )
    m_mux_mux, tau_mux = mux(v["m_mux"], mode_mux, tau_pid, tau_vel, v["tau_manual"])
    if variant == "tau":
        tau_mpc = ca.if_else(use, r["tau"], 0.0)
        tau_cmd = ca.if_else(use, tau_mpc, tau_mux)
        alloc_out = _allocate_on(alloc, tau_cmd, z_alloc, mask)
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
        alloc_out = _allocate_on(alloc, tau_cmd, z_alloc, mask)
        za = alloc_out["state_next"]
        f = ca.if_else(use, f_mpc, alloc_out["f"])
        alpha = ca.if_else(use, alpha_mpc, alloc_out["alpha"])
        tau_ach = ca.if_else(use, tau_mpc, alloc_out["tau_ach"])
        # the allocator carries the applied forces and servo angles (its next start, u_prev)
        z_alloc_next = ca.if_else(use, ca.vertcat(f_mpc, za[nf : ns - n_az], alpha_mpc), za)
    m_mux_next = ca.if_else(use, held_memory(sel, tau_cmd), m_mux_mux)
    w_next = ca.if_else(_sane(r["w_next"]), r["w_next"], 0.0)
    nu_dp = Rz(eta_d[2]).T @ eta_d_dot
    ins = {
        "obs": ob.obs,
        "x_true": ob.x_true,
        **{n: v[n] for n in ("x_d", "z_pid", "z_pi", "y_int", "m_mux")},
        "z_alloc": z_alloc,
        "w_mpc": v["w_mpc"],
        "tau_prev": ob.tau_prev,
        "pose": ob.pose,
        "pose_valid": ob.pose_valid,
        **{n: v[n] for n in ("mode", "eta_r", "nu_d", "nu_d_dot", "tau_manual")},
        **{n: v[n] for n in ("wp_from", "wp_to", "U_d")},
        "mask": mask,
        **ob.inputs,
    }
    outs = {
        "obs_next": ob.next_state(tau_ach),
        "x_d_next": ca.if_else(dp_on, x_d_dp, follow),
        "z_pid_next": ca.if_else(dp_on, z_pid_dp, v["z_pid"]),
        "z_pi_next": ca.if_else(pi_on, z_pi_vel, v["z_pi"]),
        "y_int_next": ca.if_else(path_on, y_int_los, v["y_int"]),
        "m_mux_next": m_mux_next,
        "z_alloc_next": z_alloc_next,
        "w_mpc_next": ca.if_else(mpc_on, w_next, v["w_mpc"]),
        "x_hat": x_hat,
        "eta_d": eta_d,
        "eta_d_dot": eta_d_dot,
        "eta_d_ddot": eta_d_ddot,
        "nu_ref": ca.if_else(dp_on, nu_dp, ca.if_else(pi_on, nu_pi, ca.DM.zeros(3))),
        "tau_cmd": tau_cmd,
        "f": f,
        "tau_ach": tau_ach,
        "accepted": accepted,
        "nis": nis,
        "e_y": ca.if_else(path_on, e_y_los, ca.MX(0)),
        "psi_d": ca.if_else(path_on, psi_los, ca.MX(0)),
        "alpha": alpha,
        "alloc_fault": alloc_out["fault"],
        "mpc_status": ca.if_else(w_ok, r["status"], 2.0),
        "mpc_fallback": ca.logic_and(mpc_on, ca.logic_not(ok)),
        "mpc_cost": r["cost"],
        "mpc_iters": r["iters"],
    }
    name = f"{prefix}_tick_{observer}_mpc"
    core = _named_function(f"{name}_core", ins, outs)
    return _guard_states(core, name, observer)


def _allocate_on(alloc: ca.Function, tau_cmd: ca.MX, z_alloc: ca.MX, mask: ca.MX) -> dict:
    """The dynamic allocator on ``tau_cmd`` with the tick's state and mask (as `gnc.tick`)."""
    return alloc.call(
        {
            "state": z_alloc,
            "tau_cmd": tau_cmd,
            "tau_dot": ca.DM.zeros(3),
            "use_tau_dot": ca.DM.zeros(1),
            "mask": mask,
        }
    )
