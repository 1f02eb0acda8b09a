"""The basin plant: actuator states and a parametric hull, as one generated step.

The ``ideal`` plant of a verification run is the controllers' own model with instantaneous
actuators (the bundle's ``<vessel>_rk4_step``). The ``basin`` plant (`basin_step_function`)
integrates what stands between the allocator and the water (`gnc.models.actuators`) and lets
the hull differ from the controllers' model (`gnc.models.parametric`), both through one
parameter vector, so a scenario changes the plant without recompiling::

    <vessel>_plant_basin_step(x, a, f_cmd, alpha_cmd, alpha_given, env, p_plant)
        -> (x_next, a_next, f_act, alpha_used)

- ``x`` (12): the 6 DOF hull state (`gnc.models.VesselModel`, NED / body frame, SI).
- ``a`` (2 per thruster, layout order): fixed ``[0, T]``, azimuth ``[alpha, T]`` (servo
  angle [rad] and signed produced thrust [N]), vectored ``[F_x, F_y]`` [N]. Zero: at rest,
  servos at 0.
- ``f_cmd`` (n_f): the allocated forces (`gnc.allocation.layout`); ``alpha_cmd`` (one per
  azimuth): commanded servo angles, used where ``alpha_given`` is 1, else each azimuth's
  direction is the angle of its commanded force (held where that force is below 1e-9 N).
- ``env`` (8): ``[F_N, F_E, N_z, w_X, w_Y, w_N, V_N, V_E]`` as in `gnc.tick`.
- ``p_plant``: ``[p_hull (HULL_LAYOUT); vec(B6) (6 n_f, column-major: the plant's own
  thruster positions); p_act (ACTUATOR_LAYOUT per thruster)]`` (`plant_parameter_layout`).
- ``f_act`` (n_f): the forces the hull gets during this step, from the produced thrusts and
  the actual servo angles (``T [cos alpha, sin alpha]``), never from the commanded ones.

Per step, in order: actuators (servo slew towards the commanded angle within the servo range,
reversing thrust where the range requires it; thrust: saturation, PWM quantisation of the ESC
pulse, deadband, first-order lag with separate up/down constants and rate limits), then one
RK4 step of the hull under ``B6 f_act`` plus the external loads (zero-order hold).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gnc.models.actuators import ACTUATOR_LAYOUT
from gnc.models.hull_params import HULL_LAYOUT, hull_parameter_size
from gnc.models.parametric import parametric_rk4
from gnc.symbolic import Rz, ssa

__all__ = [
    "actuator_forces",
    "actuator_state_size",
    "actuator_step",
    "basin_step_function",
    "external_load",
    "plant_parameter_layout",
]

#: Commanded force magnitude [N] below which an azimuth keeps its servo angle (no command).
_HOLD_N = 1e-9


def actuator_state_size(params: Any) -> int:
    """Length of ``a``: two entries per thruster."""
    return 2 * len(params.thrusters)


def plant_parameter_layout(params: Any) -> list[list]:
    """``[[name, size], ...]`` of ``p_plant`` (JSON-serialisable, for the bundle manifest)."""
    nf = sum(t.n_forces for t in params.thrusters)
    return [
        *[[n, s] for n, s in HULL_LAYOUT],
        ["B6", 6 * nf],
        ["p_act", len(ACTUATOR_LAYOUT) * len(params.thrusters)],
    ]


def _clip(x, lo, hi):
    return ca.fmin(ca.fmax(x, lo), hi)


def _thrust(T, T_d, q: dict):
    """One step of a signed thrust ``T`` towards the demand ``T_d`` (all [N])."""
    Tc = _clip(T_d, q["f_min_N"], q["f_max_N"])
    # PWM chain: ESC pulse of the command, rounded to whole counts, and back to force.
    c = Tc / q["max_force_N"]
    pulse = q["centre_us"] + c * ca.if_else(c >= 0, q["span_pos_us"], q["span_neg_us"])
    count = ca.if_else(q["count_us"] > 0, q["count_us"], 1.0)
    pq = ca.floor(pulse / count + 0.5) * count
    dq = pq - q["centre_us"]
    cq = dq / ca.if_else(dq >= 0, q["span_pos_us"], q["span_neg_us"])
    Tq = ca.if_else(q["count_us"] > 0, _clip(cq * q["max_force_N"], q["f_min_N"], q["f_max_N"]), Tc)
    Tq = ca.if_else(ca.fabs(Tq) < q["deadband_N"], 0.0, Tq)
    up = ca.logic_and(Tq * T >= 0, ca.fabs(Tq) > ca.fabs(T))
    dT = ca.if_else(up, q["lag_up"], q["lag_down"]) * (Tq - T)
    lim = ca.if_else(up, q["step_up_N"], q["step_down_N"])
    return T + _clip(dT, -lim, lim)


def actuator_step(
    params: Any, a: ca.SX, f_cmd: ca.SX, alpha_cmd: ca.SX, alpha_given: ca.SX, p_act: ca.SX
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """Symbolic actuator step: ``(a_next, f_act, alpha_used)`` (see the module docstring).

    ``alpha_used`` (one per azimuth) is the direction the step steered towards: ``alpha_cmd``
    where given, else the commanded force's angle (the servo angle where that force is zero).
    """
    n_p = len(ACTUATOR_LAYOUT)
    a_next, f_act, th_used = [], [], []
    i_f = i_az = 0
    for k, t in enumerate(params.thrusters):
        q = {name: p_act[n_p * k + j] for j, name in enumerate(ACTUATOR_LAYOUT)}
        s1, s2 = a[2 * k], a[2 * k + 1]
        if t.kind == "fixed":
            T = _thrust(s2, f_cmd[i_f], q)
            a_next += [ca.SX(0), T]
            f_act.append(T)
        elif t.kind == "vectored":
            Fx = _thrust(s1, f_cmd[i_f], q)
            Fy = _thrust(s2, f_cmd[i_f + 1], q)
            a_next += [Fx, Fy]
            f_act += [Fx, Fy]
        else:
            fx, fy = f_cmd[i_f], f_cmd[i_f + 1]
            th = s1
            mag = ca.sqrt(fx**2 + fy**2)
            th_f = ca.if_else(mag > _HOLD_N, ca.atan2(fy, fx), th)
            th_d = ca.if_else(alpha_given > 0.5, alpha_cmd[i_az], th_f)
            T_d = fx * ca.cos(th_d) + fy * ca.sin(th_d)
            # Servo range with thrust reversal (as the vessel's calibration maps commands).
            w = ssa(th_d)
            lo, hi = q["range_lo_rad"], q["range_hi_rad"]
            out = ca.logic_or(w > hi, w < lo)
            th_r = _clip(ca.if_else(out, ssa(w + np.pi), w), lo, hi)
            T_r = ca.if_else(out, -T_d, T_d)
            slew = q["slew_step_rad"]
            th_range = th + _clip(th_r - th, -slew, slew)
            th_free = ssa(th + _clip(ssa(th_d - th), -slew, slew))
            ranged = q["has_range"] > 0.5
            th_n = ca.if_else(ranged, th_range, th_free)
            T = _thrust(s2, ca.if_else(ranged, T_r, T_d), q)
            a_next += [th_n, T]
            f_act += [T * ca.cos(th_n), T * ca.sin(th_n)]
            th_used.append(th_d)
            i_az += 1
        i_f += t.n_forces
    return ca.vertcat(*a_next), ca.vertcat(*f_act), ca.vertcat(*th_used)


def actuator_forces(params: Any, a: ca.SX) -> tuple[ca.SX, ca.SX]:
    """``(f_act, alpha_act)`` of an actuator state: forces on the hull and servo angles."""
    f, th = [], []
    for k, t in enumerate(params.thrusters):
        s1, s2 = a[2 * k], a[2 * k + 1]
        if t.kind == "fixed":
            f.append(s2)
        elif t.kind == "vectored":
            f += [s1, s2]
        else:
            f += [s2 * ca.cos(s1), s2 * ca.sin(s1)]
            th.append(s1)
    return ca.vertcat(*f), ca.vertcat(*th)


def external_load(e, psi, dof: int):
    """The scenario's loads of one plant step in the body frame (``env`` row ``e``).

    ``[F_N, F_E, N_z]`` is rotated by the heading ``psi``, ``[w_X, w_Y, w_N]`` is body-fixed;
    returns the 6 DOF (or 3 DOF) load vector and the current ``nu_c`` of the plant's DOF.
    """
    load = Rz(psi).T @ e[0:3] + e[3:6]
    if dof == 6:
        z = ca.MX(0) if isinstance(e, ca.MX) else ca.SX(0)
        return ca.vertcat(load[0], load[1], z, z, z, load[2]), ca.vertcat(e[6], e[7], z)
    return load, ca.vertcat(e[6], e[7])


def basin_step_function(params: Any, plant_dt: float) -> ca.Function:
    """``<vessel>_plant_basin_step``: actuators, then one hull RK4 step (module docstring)."""
    nf = sum(t.n_forces for t in params.thrusters)
    n_az = sum(t.kind == "azimuth" for t in params.thrusters)
    na = actuator_state_size(params)
    n_p = hull_parameter_size() + 6 * nf + len(ACTUATOR_LAYOUT) * len(params.thrusters)
    x = ca.SX.sym("x", 12)
    a = ca.SX.sym("a", na)
    f_cmd = ca.SX.sym("f_cmd", nf)
    alpha_cmd = ca.SX.sym("alpha_cmd", n_az)
    alpha_given = ca.SX.sym("alpha_given", 1)
    env = ca.SX.sym("env", 8)
    p = ca.SX.sym("p_plant", n_p)
    nh = hull_parameter_size()
    B6 = ca.reshape(p[nh : nh + 6 * nf], 6, nf)
    p_act = p[nh + 6 * nf :]
    a_next, f_act, alpha_used = actuator_step(params, a, f_cmd, alpha_cmd, alpha_given, p_act)
    load, nu_c = external_load(env, x[5], 6)
    rk4 = parametric_rk4(params.name, plant_dt, 6)
    x_next = rk4(x, B6 @ f_act + load, nu_c, p[0:nh])
    return ca.Function(
        f"{params.name}_plant_basin_step",
        [x, a, f_cmd, alpha_cmd, alpha_given, env, p],
        [x_next, a_next, f_act, alpha_used],
        ["x", "a", "f_cmd", "alpha_cmd", "alpha_given", "env", "p_plant"],
        ["x_next", "a_next", "f_act", "alpha_used"],
    )
