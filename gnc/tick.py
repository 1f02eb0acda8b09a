"""Fused control ticks and simulation periods, composed from the bundle's own Functions.

Every function here is an MX graph of calls to the bundle's Functions (nothing re-typed), so
the generated C calls the same compiled sub-functions that the bundle exports (no code is
duplicated) and computes exactly what the separate calls compute, in one call.

Control tick (the vessel's hot path: `gnc.rt.stack.ControlStack`, hardware loop and harness),
``<prefix>_tick_<observer>`` for observer ``ekf``, ``passive`` or ``truth``: observer ->
controllers (DP: reference filter and PID; velocity: PI-RFF; manual load) -> multiplexer
(``mode`` 0 DP, 1 velocity, 2 manual, 3 path; bumpless; codes: `gnc.rt.modes.Mode`)
-> dynamic allocation::

    (obs, x_true, x_d, z_pid, z_pi, y_int, m_mux, z_alloc, tau_prev, pose, pose_valid,
     mode, eta_r, nu_d, nu_d_dot, tau_manual, wp_from, wp_to, U_d, mask)
      -> (obs_next, x_d_next, z_pid_next, z_pi_next, y_int_next, m_mux_next, z_alloc_next,
          x_hat, eta_d, eta_d_dot, eta_d_ddot, nu_ref, tau_cmd, f, tau_ach, accepted, nis,
          e_y, psi_d)

Path following (mode 3): the bundle's ILOS ``<prefix>_los`` runs on the estimate with the
straight segment ``wp_from -> wp_to`` (NED [m]), the surge speed ``U_d`` [m/s] and its
state ``y_int`` (the integral [m s] and the last rate-limited ``r_d`` [rad/s],
`gnc.control.los`), and its ``nu_d = [U_d, 0, r_d]`` (with ``nu_d_dot = 0``) is
the PI-RFF reference; the multiplexer passes the PI-RFF load as in mode 1. ``e_y`` [m]
(cross-track error, positive to starboard of the path) and ``psi_d`` [rad] (LOS heading) are
the LOS outputs in mode 3 and zero otherwise.

The output ``nu_ref`` is the active mode's body-velocity reference (DP: ``R(psi_d)^T
eta_d_dot``; velocity: the input ``nu_d``; path: the LOS ``nu_d``; manual: zero);
``tau_cmd`` the multiplexer's load.
``obs`` is the observer state: EKF ``[x_hat (6); vec(P) (36, column-major); c (1)]`` (``c``:
consecutive rejected poses), passive observer (15), truth: empty (``x_true`` (6) is used
instead). Order within a tick: pose update (if ``pose_valid``; the recovering NIS gate of
`gnc.observers.ekf`), estimate, controllers, multiplexer, dynamic allocation, EKF
prediction with the achieved load ``tau_ach`` (for the next tick).

Simulation period (the harness, `sim.loop`): ``<tick name>_period_<n>dof`` runs one control
tick and then the ``k`` plant RK4 steps of that period (6 or 3 DOF plant) under the thruster
load ``B f`` plus the scenario's external loads, so one call advances the closed loop by one
control period::

    (x, s, pose, pose_valid, ref, mask, env) -> (x_next, s_next, row, poses)

``s`` packs the tick's state ports (`tick_layout`), ``ref`` its reference ports, ``env`` holds
per plant step ``[F_N, F_E, N_z (NED load, N, N, N m), w_X, w_Y, w_N (body load), V_N, V_E
(current, m/s)]``; ``row`` is the true 3 DOF state at the tick followed by the tick's logged
outputs; ``poses`` the true pose ``[x, y, psi]`` after each plant step.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

import casadi as ca
import numpy as np

from gnc.errors import ArgumentError
from gnc.models.params import STATE3_INDEX
from gnc.plant import actuator_forces, external_load
from gnc.rt.modes import Mode, ObserverKind
from gnc.symbolic import Rz

__all__ = [
    "OBSERVER_STATE_SIZE",
    "ControllerBlock",
    "basin_period_function",
    "control_tick_function",
    "observe_function",
    "sim_period_function",
    "tick_layout",
]

#: Length of the ``obs`` port per observer. EKF: ``[x_hat (6); vec(P) (36, column-major);
#: c (1)]``, ``c`` the count of consecutive rejected poses of the recovering gate
#: (`gnc.observers.ekf`, ``update_pose_recover``).
OBSERVER_STATE_SIZE = {ObserverKind.EKF: 43, ObserverKind.PASSIVE: 15, ObserverKind.TRUTH: 0}

#: Tick inputs fed by the loop every period (not state, not reference).
_LOOP_INPUTS = ("x_true", "pose", "pose_valid", "mask")

#: Tick outputs logged by the harness, in row order (those the tick has).
_ROW_OUTPUTS = (
    "x_hat",
    "eta_d",
    "nu_ref",
    "tau_cmd",
    "tau_ach",
    "f",
    "accepted",
    "nis",
    "alpha",
    "e_y",
    "psi_d",
    "state_fault",
    # the MPC tick's (gnc.tick_mpc.MPC_OUTPUTS)
    "mpc_status",
    "mpc_fallback",
    "mpc_cost",
    "mpc_iters",
)

#: Outputs of the dynamic allocator passed on by the tick, and their names there.
_ALLOC_OUTPUTS = {"alpha": "alpha", "fault": "alloc_fault"}


class _Observer:
    """The observer part of a tick: pose update before the control law, prediction after."""

    def __init__(
        self,
        functions: Mapping[str, ca.Function],
        prefix: str,
        observer: str,
        Q: np.ndarray,
        R_pose: np.ndarray,
        gate: float,
    ) -> None:
        self.kind = ObserverKind.parse(observer)
        self.f, self.prefix = functions, prefix
        self.Q, self.R_pose, self.gate = Q, R_pose, gate
        self.obs = ca.MX.sym("obs", OBSERVER_STATE_SIZE[self.kind])
        self.x_true = ca.MX.sym("x_true", 6)
        self.pose = ca.MX.sym("pose", 3)
        self.pose_valid = ca.MX.sym("pose_valid", 1)
        self.tau_prev = ca.MX.sym("tau_prev", 3)
        #: Inputs of this observer only: the passive observer's sea peak frequency
        #: ``omega_wave`` [rad/s] (0: calm water, no wave model; `gnc.observers.passive`).
        self.inputs: dict[str, ca.MX] = {}
        if self.kind == "passive":
            self.inputs["omega_wave"] = ca.MX.sym("omega_wave", 1)

    def update(self) -> tuple[ca.MX, ca.MX, ca.MX]:
        """``(x_hat, accepted, nis)`` after this tick's pose update."""
        accepted, nis = ca.MX(0), ca.MX(0)
        #: The observer's load bias ``b`` [N, N, N m] (NED forces, yaw moment; passive
        #: observer only, else None).
        self.b_hat: ca.MX | None = None
        if self.kind == "ekf":
            x_e = self.obs[0:6]
            P_e = ca.reshape(self.obs[6:42], 6, 6)
            c_e = self.obs[42]
            upd = self.f[f"{self.prefix}_ekf_update_pose_recover"]
            xu, Pu, cu, nis_u, acc_u, _re = upd(
                x_e, P_e, c_e, self.pose, ca.DM(self.R_pose), ca.DM(self.gate)
            )
            # no sample: estimate, covariance and rejection count unchanged
            valid = self.pose_valid > 0.5
            x_hat = ca.if_else(valid, xu, x_e)
            self._P_hat = ca.if_else(valid, Pu, P_e)
            self._c_hat = ca.if_else(valid, cu, c_e)
            accepted = self.pose_valid * acc_u
            nis = ca.if_else(valid, nis_u, ca.MX(0))
        elif self.kind == "passive":
            po = self.f[f"{self.prefix}_passive_observer"]
            self._obs_next, eta_hat, nu_hat, self.b_hat, _w = po(
                self.obs, self.pose, self.tau_prev, self.pose_valid, self.inputs["omega_wave"]
            )
            x_hat = ca.vertcat(eta_hat, nu_hat)
            accepted = self.pose_valid
        else:
            x_hat = self.x_true
        self._x_hat = x_hat
        return x_hat, accepted, nis

    def next_state(self, tau_ach: ca.MX) -> ca.MX:
        """Observer state for the next tick (EKF: prediction with the achieved load)."""
        if self.kind == "ekf":
            pred = self.f[f"{self.prefix}_ekf_predict"]
            x_next, P_next = pred(self._x_hat, self._P_hat, tau_ach, ca.DM.zeros(2), ca.DM(self.Q))
            return ca.vertcat(x_next, ca.vec(P_next), self._c_hat)
        if self.kind == "passive":
            return self._obs_next
        return ca.MX(0, 1)


def _named_function(name: str, ins: dict, outs: dict) -> ca.Function:
    """A Function from ordered ``{port name: expression}`` dicts of inputs and outputs."""
    return ca.Function(name, list(ins.values()), list(outs.values()), list(ins), list(outs))


class ControllerBlock:
    """The controllers of a control tick and its output dict (one builder for every tick).

    Built on an observer part (`_Observer`, pose update already done here): the tick's state
    and reference symbols, DP (reference filter and PID, or the filter following the estimate
    while DP is off), ILOS path following and PI-RFF velocity tracking, with the mode flags.
    `control_tick_function` and `gnc.tick_mpc.mpc_tick_function` compose it with the
    multiplexer and the allocator (`inputs`, `outputs`: the ports both ticks share, in order).

    Parameters
    ----------
    functions, prefix, ob
        The bundle's Functions, ``<vessel>_3dof`` and the tick's observer part.
    dp_modes, path_modes : tuple of Mode
        Further mode codes in which DP (reference filter and PID) or path following (ILOS and
        PI-RFF on its reference) run as in modes 0 and 3 (the MPC tick: `Mode.MPC`,
        `Mode.MPC_PATH`).
    """

    def __init__(
        self,
        functions: Mapping[str, ca.Function],
        prefix: str,
        ob: _Observer,
        *,
        dp_modes: tuple[Mode, ...] = (),
        path_modes: tuple[Mode, ...] = (),
    ) -> None:
        ref = functions[f"{prefix}_ref_filter"]
        pid = functions[f"{prefix}_dp_pid"]
        pi = functions[f"{prefix}_pi_rff"]
        self.mux_fn = functions[f"{prefix}_mux"]
        los = functions[f"{prefix}_los"]
        self.alloc = functions[f"{prefix}_alloc_dynamic"]
        self.ob = ob
        sizes = {
            "x_d": 9,
            "z_pid": pid.size1_in("z"),
            "z_pi": pi.size1_in("z"),
            "y_int": los.size1_in("y_int"),
            "m_mux": self.mux_fn.size1_in("m"),
            "mode": 1,
            "eta_r": 3,
            "nu_d": 3,
            "nu_d_dot": 3,
            "tau_manual": 3,
            "wp_from": 2,
            "wp_to": 2,
            "U_d": 1,
        }
        v = self.v = {n: ca.MX.sym(n, k) for n, k in sizes.items()}
        self.z_alloc = ca.MX.sym("z_alloc", self.alloc.size1_in("state"))
        self.mask = ca.MX.sym("mask", self.alloc.size1_in("mask"))
        x_hat, self.accepted, self.nis = ob.update()
        self.x_hat = x_hat
        self.sel = ca.floor(v["mode"] + 0.5)  # the `Mode` code nearest the input
        dp_on = self.sel < Mode.DP + 0.5
        for m in dp_modes:
            dp_on = ca.logic_or(dp_on, self.is_mode(m))
        path_on = self.is_mode(Mode.PATH)
        for m in path_modes:
            path_on = ca.logic_or(path_on, self.is_mode(m))
        self.dp_on, self.path_on = dp_on, path_on
        self.pi_on = ca.logic_or(self.is_mode(Mode.VELOCITY), path_on)
        # DP: reference filter and PID
        self.x_d_dp, self.eta_d, self.eta_d_dot, self.eta_d_ddot = ref(v["x_d"], v["eta_r"])
        self.z_pid_dp, self.tau_dp = pid(
            v["z_pid"], x_hat[0:3], x_hat[3:6], self.eta_d, self.eta_d_dot, self.eta_d_ddot,
            ob.tau_prev,
        )  # fmt: skip
        self.follow = ca.vertcat(x_hat[0:3], Rz(x_hat[2]) @ x_hat[3:6], ca.DM.zeros(3))
        # path following: ILOS on the estimate -> the velocity reference of PI-RFF
        self.y_int_los, self.psi_los, nu_los, self.e_y_los, _s_los = los(
            v["y_int"], x_hat[0:3], v["wp_from"], v["wp_to"], v["U_d"]
        )
        self.nu_pi = ca.if_else(path_on, nu_los, v["nu_d"])
        nu_pi_dot = ca.if_else(path_on, ca.DM.zeros(3), v["nu_d_dot"])
        # velocity tracking: PI-RFF
        self.z_pi_vel, self.tau_vel = pi(v["z_pi"], x_hat[3:6], self.nu_pi, nu_pi_dot, ob.tau_prev)

    def is_mode(self, m: Mode) -> ca.MX:
        """1 where the selected mode code is ``m``."""
        return ca.logic_and(self.sel > m - 0.5, self.sel < m + 0.5)

    def mux(self, mode: ca.MX) -> tuple[ca.MX, ca.MX]:
        """The multiplexer on the controllers' loads in ``mode``: ``(m_mux_next, tau_cmd)``."""
        v = self.v
        return self.mux_fn(v["m_mux"], mode, self.tau_dp, self.tau_vel, v["tau_manual"])

    def allocate(self, tau_cmd: ca.MX) -> dict:
        """The dynamic allocator on ``tau_cmd`` with the tick's state and mask."""
        return self.alloc.call(
            {
                "state": self.z_alloc,
                "tau_cmd": tau_cmd,
                "tau_dot": ca.DM.zeros(3),
                "use_tau_dot": ca.DM.zeros(1),
                "mask": self.mask,
            }
        )

    def inputs(self, states: Mapping[str, ca.MX] | None = None) -> dict:
        """The tick's input ports in order; ``states``: further state ports after ``z_alloc``."""
        v, ob = self.v, self.ob
        return {
            "obs": ob.obs,
            "x_true": ob.x_true,
            **{n: v[n] for n in ("x_d", "z_pid", "z_pi", "y_int", "m_mux")},
            "z_alloc": self.z_alloc,
            **(states or {}),
            "tau_prev": ob.tau_prev,
            "pose": ob.pose,
            "pose_valid": ob.pose_valid,
            **{n: v[n] for n in ("mode", "eta_r", "nu_d", "nu_d_dot", "tau_manual")},
            **{n: v[n] for n in ("wp_from", "wp_to", "U_d")},
            "mask": self.mask,
            **ob.inputs,
        }

    def outputs(
        self,
        *,
        m_mux_next: ca.MX,
        z_alloc_next: ca.MX,
        tau_cmd: ca.MX,
        f: ca.MX,
        tau_ach: ca.MX,
        states: Mapping[str, ca.MX] | None = None,
        extra: Mapping[str, ca.MX] | None = None,
    ) -> dict:
        """The tick's output ports in order; ``states``: further ``*_next`` after
        ``z_alloc_next``, ``extra``: outputs after ``psi_d``."""
        v = self.v
        nu_dp = Rz(self.eta_d[2]).T @ self.eta_d_dot
        dp_on, pi_on, path_on = self.dp_on, self.pi_on, self.path_on
        return {
            "obs_next": self.ob.next_state(tau_ach),
            "x_d_next": ca.if_else(dp_on, self.x_d_dp, self.follow),
            "z_pid_next": ca.if_else(dp_on, self.z_pid_dp, v["z_pid"]),
            "z_pi_next": ca.if_else(pi_on, self.z_pi_vel, v["z_pi"]),
            "y_int_next": ca.if_else(path_on, self.y_int_los, v["y_int"]),
            "m_mux_next": m_mux_next,
            "z_alloc_next": z_alloc_next,
            **(states or {}),
            "x_hat": self.x_hat,
            "eta_d": self.eta_d,
            "eta_d_dot": self.eta_d_dot,
            "eta_d_ddot": self.eta_d_ddot,
            "nu_ref": ca.if_else(dp_on, nu_dp, ca.if_else(pi_on, self.nu_pi, ca.DM.zeros(3))),
            "tau_cmd": tau_cmd,
            "f": f,
            "tau_ach": tau_ach,
            "accepted": self.accepted,
            "nis": self.nis,
            "e_y": ca.if_else(path_on, self.e_y_los, ca.MX(0)),
            "psi_d": ca.if_else(path_on, self.psi_los, ca.MX(0)),
            **(extra or {}),
        }


def control_tick_function(
    functions: Mapping[str, ca.Function],
    prefix: str,
    *,
    observer: str,
    Q: np.ndarray,
    R_pose: np.ndarray,
    gate: float,
) -> ca.Function:
    """Build ``<prefix>_tick_<observer>`` from the bundle's Functions.

    Parameters
    ----------
    functions : mapping of name -> casadi.Function
        Must hold ``<prefix>_ref_filter``, ``_dp_pid``, ``_pi_rff``, ``_los``, ``_mux``,
        ``_alloc_dynamic`` and the observer's (``_ekf_predict`` and ``_ekf_update_pose``, or
        ``_passive_observer``).
    prefix : str
        ``<vessel>_3dof``.
    observer : {'ekf', 'passive', 'truth'}
    Q : (6, 6)
        EKF process noise per control step.
    R_pose : (3, 3)
        Motion-capture noise covariance [m^2, rad^2].
    gate : float
        NIS gate threshold (chi-square quantile); ``inf`` disables gating.

    Notes
    -----
    Every controller is evaluated each tick (`ControllerBlock`); the multiplexer passes the
    active one's load (bumpless: `gnc.control.mux`). An inactive controller holds its
    integrator (PI-RFF runs in modes 1 and 3, the LOS integral ``y_int`` in mode 3 only), and
    while DP is inactive its reference filter follows the estimate (pose, NED velocity, zero
    acceleration), so that DP takes over from where the vessel is. In mode 3 the PI-RFF
    reference is the LOS output ``nu_d = [U_d, 0, r_d]`` with ``nu_d_dot = 0`` (the inputs
    ``nu_d``, ``nu_d_dot`` are not used): ``U_d`` is a set-point the caller changes slowly, and
    ``r_d`` is the output of a saturated heading loop whose derivative the PI-RFF feedback
    absorbs.
    """
    ob = _Observer(functions, prefix, observer, Q, R_pose, gate)
    blk = ControllerBlock(functions, prefix, ob)
    m_mux_next, tau_cmd = blk.mux(blk.v["mode"])
    alloc_out = blk.allocate(tau_cmd)
    outs = blk.outputs(
        m_mux_next=m_mux_next,
        z_alloc_next=alloc_out["state_next"],
        tau_cmd=tau_cmd,
        f=alloc_out["f"],
        tau_ach=alloc_out["tau_ach"],
        # the allocator's servo-angle commands and fault flag, where it has them
        extra={_ALLOC_OUTPUTS[k]: v for k, v in alloc_out.items() if k in _ALLOC_OUTPUTS},
    )
    core = _named_function(f"{prefix}_tick_{observer}_core", blk.inputs(), outs)
    return _guard_states(core, f"{prefix}_tick_{observer}", observer)


def observe_function(
    functions: Mapping[str, ca.Function],
    prefix: str,
    *,
    observer: str,
    Q: np.ndarray,
    R_pose: np.ndarray,
    gate: float,
) -> ca.Function:
    """Build ``<prefix>_observe_<observer>``: the tick's observer alone for one period.

    The same `_Observer` sequence as the control tick (EKF: recovering pose gate, then the
    prediction over the coming period; passive: one observer step), without control or
    allocation, for the loop's idle and safe periods (`gnc.rt.stack.ControlStack.observe`).
    The state ports are checked as the tick's are (`_guard_states`).

    Ports
    -----
    in: ``obs`` (observer state, `OBSERVER_STATE_SIZE`), ``x_true`` (6; the 'truth'
    observer's estimate), ``pose`` (3) [m, m, rad] NED, ``pose_valid`` (1), ``tau_applied``
    (3) the body load applied over the coming period [N, N, N m].
    out: ``obs_next``, ``x_hat`` (6) after the pose update, ``accepted`` (1), ``nis`` (1),
    ``state_fault`` (1).
    """
    ob = _Observer(functions, prefix, observer, Q, R_pose, gate)
    x_hat, accepted, nis = ob.update()
    ins = {
        "obs": ob.obs,
        "x_true": ob.x_true,
        "pose": ob.pose,
        "pose_valid": ob.pose_valid,
        "tau_applied": ob.tau_prev,
        **ob.inputs,
    }
    outs = {"obs_next": ob.next_state(ob.tau_prev), "x_hat": x_hat, "accepted": accepted}
    outs["nis"] = nis
    core = _named_function(f"{prefix}_observe_{observer}_core", ins, outs)
    return _guard_states(core, f"{prefix}_observe_{observer}", observer)


#: Entries of a state port beyond this magnitude count as corrupted (no state of the stack
#: is legitimately this large: poses in m, rates, integrals under anti-windup, covariances).
STATE_BOUND = 1e9

#: The tick's own state ports that `_guard_states` checks (the allocator checks its own).
_GUARDED = ("obs", "x_d", "z_pid", "z_pi", "y_int", "m_mux", "tau_prev")


def _guard_states(core: ca.Function, name: str, observer: str) -> ca.Function:
    """The tick with every state port checked before use (issue 18: a corrupted state must not
    stay corrupted).

    A state port holding a NaN, an inf or an entry beyond `STATE_BOUND` is replaced by its
    safe state for this tick: the observer restarts at the measured pose (zero where that is
    not finite) at rest with a unit covariance (EKF: the next pose is then accepted and the
    gate counter restarts), the DP reference filter holds that pose, integrators, the
    multiplexer's blend memory and the previous load restart at zero. The output
    ``state_fault`` (1) reports the reset; the loop counts it. The allocator, the last stage,
    sanitises its own state and clamps the final forces to the thruster limits.
    """
    ins = {n: ca.MX.sym(n, core.size_in(n)) for n in core.name_in()}
    pose = ins["pose"]
    pose_ok = ca.logic_and(_sane(pose), ins["pose_valid"] > 0.5)
    pose_s = ca.if_else(pose_ok, pose, ca.DM.zeros(3))
    n_obs = int(core.numel_in("obs"))
    if observer == "ekf":
        safe_obs = ca.vertcat(pose_s, ca.DM.zeros(3), ca.vec(ca.DM.eye(6)), ca.DM.zeros(n_obs - 42))
    elif observer == "passive":
        safe_obs = ca.vertcat(ca.DM.zeros(6), pose_s, ca.DM.zeros(n_obs - 9))
    else:
        safe_obs = ca.DM.zeros(n_obs)
    safe = {"obs": safe_obs, "x_d": ca.vertcat(pose_s, ca.DM.zeros(6))}
    args, faults = dict(ins), []
    for port in _GUARDED:
        if port not in ins or ins[port].numel() == 0:
            continue
        v = ins[port]
        ok = _sane(v)
        args[port] = ca.if_else(ok, v, safe.get(port, ca.DM.zeros(v.numel())))
        faults.append(1 - ok)
    outs = core.call(args)
    outs["state_fault"] = ca.fmin(sum(faults[1:], faults[0]), 1) if faults else ca.MX(0)
    return _named_function(name, ins, outs)


def _sane(v: ca.MX) -> ca.MX:
    """1 if every entry of ``v`` is finite and within `STATE_BOUND`, else 0.

    Per entry ``|v_i| <= STATE_BOUND``: false for NaN (every comparison with NaN is) and inf.
    """
    return ca.sum1(ca.if_else(ca.fabs(v) <= STATE_BOUND, 0, 1)) < 0.5


def tick_layout(tick: ca.Function) -> dict:
    """Port layout of a control tick, as data for casadi-free consumers (bundle ``meta``).

    Returns
    -------
    dict
        ``state``: ``[[input, size, output], ...]`` (each state input and the output that
        feeds it next tick: ``<input>_next``, or ``tau_ach`` for ``tau_prev``), ``ref``:
        ``[[input, size], ...]`` (reference inputs), ``row``: ``[[output, size], ...]`` (the
        logged outputs of the period's ``row``, after the true state ``x`` (6)).
    """
    names_in = tick.name_in()
    names_out = set(tick.name_out())
    state, ref = [], []
    for i, name in enumerate(names_in):
        size = int(tick.numel_in(i))
        source = "tau_ach" if name == "tau_prev" else f"{name}_next"
        if source in names_out:
            state.append([name, size, source])
        elif name not in _LOOP_INPUTS:
            ref.append([name, size])
    row = [[n, int(tick.numel_out(n))] for n in _ROW_OUTPUTS if n in names_out]
    return {"state": state, "ref": ref, "row": [["x", 6], *row]}


def sim_period_function(
    tick: ca.Function,
    plant: ca.Function,
    B: np.ndarray,
    steps: int,
) -> ca.Function:
    """One control period of the closed loop: the tick, then ``steps`` plant steps.

    Parameters
    ----------
    tick : casadi.Function
        A control tick of this module (`control_tick_function`).
    plant : casadi.Function
        The plant RK4 step ``(x, tau, nu_c) -> x_next`` (6 DOF: 12 states, 3 DOF: 6).
    B : (n_tau, n_f)
        Thrust configuration matrix of the plant's DOF (6 x n_f or 3 x n_f).
    steps : int
        Plant steps per control period (>= 1).

    Returns
    -------
    casadi.Function
        ``<tick>_period_<n>dof(x, s, pose, pose_valid, ref, mask, env)
        -> (x_next, s_next, row, poses)``; see the module docstring and `tick_layout`.
    """
    if steps < 1:
        raise ArgumentError(f"steps must be >= 1, got {steps}")
    nx = int(plant.numel_in(0))
    if nx not in (6, 12):
        raise ArgumentError(f"the plant must be 3 or 6 DOF (6 or 12 states), got {nx}")
    six = nx == 12
    B = np.asarray(B, dtype=float)
    n_f = int(tick.numel_out("f"))
    if B.shape != (6 if six else 3, n_f):
        raise ArgumentError(f"B must be {(6 if six else 3, n_f)}, got {B.shape}")
    x = ca.MX.sym("x", nx)
    idx3 = list(STATE3_INDEX) if six else list(range(6))
    ports, r, s_next, row = _tick_in_period(tick, x[idx3])
    env = ca.MX.sym("env", 8 * steps)
    thrust = ca.DM(B) @ r["f"]
    dof = 6 if six else 3
    xk = x
    poses = []
    for k in range(steps):
        load, nu_c = external_load(env[8 * k : 8 * k + 8], xk[5 if six else 2], dof)
        xk = plant(xk, thrust + load, nu_c)
        poses.append(xk[[0, 1, 5] if six else [0, 1, 2]])
    return ca.Function(
        f"{tick.name()}_period_{dof}dof",
        [x, *ports.values(), env],
        [xk, s_next, row, ca.vertcat(*poses)],
        ["x", *ports, "env"],
        ["x_next", "s_next", "row", "poses"],
    )


def _tick_in_period(tick: ca.Function, x3: ca.MX):
    """The tick of a period on its packed ports: ``(ports, tick outputs, s_next, row)``.

    ``ports`` holds the period's symbols ``s``, ``pose``, ``pose_valid``, ``ref`` and ``mask``,
    in that order; ``x3`` is the true 3 DOF state the tick sees.
    """
    lay = tick_layout(tick)
    n_s = sum(e[1] for e in lay["state"])
    n_ref = sum(e[1] for e in lay["ref"])
    ports = {
        "s": ca.MX.sym("s", n_s),
        "pose": ca.MX.sym("pose", 3),
        "pose_valid": ca.MX.sym("pose_valid", 1),
        "ref": ca.MX.sym("ref", n_ref),
        "mask": ca.MX.sym("mask", int(tick.numel_in("mask"))),
    }
    args = {"x_true": x3, "pose": ports["pose"], "pose_valid": ports["pose_valid"]}
    args["mask"] = ports["mask"]
    off = 0
    for name, size, _src in lay["state"]:
        args[name] = ports["s"][off : off + size]
        off += size
    off = 0
    for name, size in lay["ref"]:
        args[name] = ports["ref"][off : off + size]
        off += size
    r = tick.call(args)
    s_next = ca.vertcat(*[r[src] for _n, _s, src in lay["state"]])
    row = ca.vertcat(x3, *[r[name] for name, _size in lay["row"][1:]])
    return ports, r, s_next, row


def basin_period_function(
    tick: ca.Function, step: ca.Function, params: Any, steps: int
) -> ca.Function:
    """One control period on the basin plant: the tick, then ``steps`` basin plant steps.

    Parameters
    ----------
    tick : casadi.Function
        A control tick of this module.
    step : casadi.Function
        ``<vessel>_plant_basin_step`` (`gnc.plant.basin_step_function`).
    params : VesselParams
        The vessel (its thruster layout orders the actuator state).
    steps : int
        Plant steps per control period (>= 1).

    Returns
    -------
    casadi.Function
        ``<tick>_period_basin(x, a, s, pose, pose_valid, ref, mask, env, p_plant)
        -> (x_next, a_next, s_next, row, poses, act)``: as `sim_period_function` (6 DOF plant),
        plus the actuator state ``a`` and the plant parameters ``p_plant`` (`gnc.plant`), and
        ``act = [f_act (n_f); alpha_act (n_az); alpha_cmd (n_az)]``: the forces the hull had and
        the servo angles at the tick instant, and the direction this period commanded (the
        allocator's ``alpha`` output where the tick has one, else the commanded force's angle,
        held at zero force).
    """
    if steps < 1:
        raise ArgumentError(f"steps must be >= 1, got {steps}")
    x = ca.MX.sym("x", 12)
    a = ca.MX.sym("a", int(step.numel_in("a")))
    p_plant = ca.MX.sym("p_plant", int(step.numel_in("p_plant")))
    ports, r, s_next, row = _tick_in_period(tick, x[list(STATE3_INDEX)])
    env = ca.MX.sym("env", 8 * steps)
    xk, ak, poses, act = _actuated_steps(tick, step, params, r, x, a, env, p_plant, steps)
    return ca.Function(
        f"{tick.name()}_period_basin",
        [x, a, *ports.values(), env, p_plant],
        [xk, ak, s_next, row, poses, act],
        ["x", "a", *ports, "env", "p_plant"],
        ["x_next", "a_next", "s_next", "row", "poses", "act"],
    )


def _actuated_steps(
    tick: ca.Function,
    step: ca.Function,
    params: Any,
    r: Mapping[str, ca.MX],
    x: ca.MX,
    a: ca.MX,
    env: ca.MX,
    p_plant: ca.MX,
    steps: int,
    extra: Callable[[int], Mapping[str, ca.MX]] = lambda k: {},
) -> tuple[ca.MX, ca.MX, ca.MX, ca.MX]:
    """``steps`` plant steps with actuator states on the tick's commands ``r``.

    Shared by the basin and the hifi periods. ``extra(k)`` gives step ``k``'s further inputs
    (the hifi step's time and waves). Returns ``(x_next, a_next, poses, act)`` as
    `basin_period_function` documents them.
    """
    n_az = int(step.numel_in("alpha_cmd"))
    has_alpha = "alpha" in tick.name_out()
    alpha_cmd = r["alpha"] if has_alpha else ca.MX.zeros(n_az)
    given = ca.MX(1.0 if has_alpha else 0.0)
    f_act0, alpha_act0 = actuator_forces(params, a)
    xk, ak = x, a
    poses, used = [], None
    for k in range(steps):
        out = step(
            x=xk,
            a=ak,
            f_cmd=r["f"],
            alpha_cmd=alpha_cmd,
            alpha_given=given,
            env=env[8 * k : 8 * k + 8],
            p_plant=p_plant,
            **extra(k),
        )
        xk, ak = out["x_next"], out["a_next"]
        used = out["alpha_used"] if used is None else used
        poses.append(xk[[0, 1, 5]])
    return xk, ak, ca.vertcat(*poses), ca.vertcat(f_act0, alpha_act0, used)
