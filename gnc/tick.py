"""The fused DP control tick: observer -> reference filter -> DP PID -> allocation, one Function.

Composed from the bundle's own Functions (nothing re-typed) as an MX graph of calls, so the
generated C calls the same compiled sub-functions that the bundle exports (no code is
duplicated) and computes exactly what the separate calls compute, in one call per period.
The vessel's hot path (the hardware loop) and the simulation harness both call it through
`gnc.stack.ControlStack`.

``<prefix>_dp_tick_<observer>`` for observer ``ekf``, ``passive`` or ``truth``::

    (obs, x_true, x_d, z_pid, z_alloc, tau_prev, pose, pose_valid, eta_r, mask)
      -> (obs_next, x_d_next, z_pid_next, z_alloc_next, x_hat, eta_d, eta_d_dot, eta_d_ddot,
          nu_d, tau_cmd, f, tau_ach, accepted, nis)

``obs`` is the observer state: EKF ``[x_hat (6); vec(P) (36, column-major)]``, passive
observer (15), truth: empty (``x_true`` (6) is used instead). Order within the tick: pose
update (if ``pose_valid``; gated), estimate, reference filter with target ``eta_r``, DP PID,
dynamic allocation, EKF prediction with the achieved load ``tau_ach`` (for the next tick).
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca
import numpy as np

from gnc.errors import check_choice

__all__ = ["OBSERVER_STATE_SIZE", "dp_tick_function"]

#: Length of the ``obs`` port per observer.
OBSERVER_STATE_SIZE = {"ekf": 42, "passive": 15, "truth": 0}


def dp_tick_function(
    functions: Mapping[str, ca.Function],
    prefix: str,
    *,
    observer: str,
    Q: np.ndarray,
    R_pose: np.ndarray,
    gate: float,
) -> ca.Function:
    """Build ``<prefix>_dp_tick_<observer>`` from the bundle's Functions.

    Parameters
    ----------
    functions : mapping of name -> casadi.Function
        Must hold ``<prefix>_ref_filter``, ``_dp_pid``, ``_alloc_dynamic`` and the observer's
        (``_ekf_predict`` and ``_ekf_update_pose``, or ``_passive_observer``).
    prefix : str
        ``<vessel>_3dof``.
    observer : {'ekf', 'passive', 'truth'}
    Q : (6, 6)
        EKF process noise per control step.
    R_pose : (3, 3)
        Motion-capture noise covariance [m^2, rad^2].
    gate : float
        NIS gate threshold (chi-square quantile); ``inf`` disables gating.
    """
    check_choice("observer", observer, tuple(OBSERVER_STATE_SIZE))
    ref = functions[f"{prefix}_ref_filter"]
    pid = functions[f"{prefix}_dp_pid"]
    alloc = functions[f"{prefix}_alloc_dynamic"]
    n_alloc = alloc.size1_in("state")
    n_thr = alloc.size1_in("mask")
    n_obs = OBSERVER_STATE_SIZE[observer]
    obs = ca.MX.sym("obs", n_obs)
    x_true = ca.MX.sym("x_true", 6)
    x_d = ca.MX.sym("x_d", 9)
    z_pid = ca.MX.sym("z_pid", 6)
    z_alloc = ca.MX.sym("z_alloc", n_alloc)
    tau_prev = ca.MX.sym("tau_prev", 3)
    pose = ca.MX.sym("pose", 3)
    pose_valid = ca.MX.sym("pose_valid", 1)
    eta_r = ca.MX.sym("eta_r", 3)
    mask = ca.MX.sym("mask", n_thr)
    nu_c0 = ca.DM.zeros(2)
    accepted = ca.MX(0)
    nis = ca.MX(0)
    if observer == "ekf":
        x_e = obs[0:6]
        P_e = ca.reshape(obs[6:42], 6, 6)
        upd = functions[f"{prefix}_ekf_update_pose"]
        xu, Pu, nis_u, acc_u = upd(x_e, P_e, pose, ca.DM(R_pose), ca.DM(gate))
        use = pose_valid * acc_u
        x_hat = ca.if_else(use > 0.5, xu, x_e)
        P_hat = ca.if_else(use > 0.5, Pu, P_e)
        accepted = use
        nis = ca.if_else(pose_valid > 0.5, nis_u, ca.MX(0))
    elif observer == "passive":
        po = functions[f"{prefix}_passive_observer"]
        obs_next_p, eta_hat, nu_hat, _b, _w = po(obs, pose, tau_prev, pose_valid)
        x_hat = ca.vertcat(eta_hat, nu_hat)
        accepted = pose_valid
    else:
        x_hat = x_true
    x_d_next, eta_d, eta_d_dot, eta_d_ddot = ref(x_d, eta_r)
    z_pid_next, tau_cmd = pid(z_pid, x_hat[0:3], x_hat[3:6], eta_d, eta_d_dot, eta_d_ddot, tau_prev)
    z_alloc_next, f, tau_ach, _err, _xi_d = alloc(
        z_alloc, tau_cmd, ca.DM.zeros(3), ca.DM.zeros(1), mask
    )
    if observer == "ekf":
        pred = functions[f"{prefix}_ekf_predict"]
        x_next, P_next = pred(x_hat, P_hat, tau_ach, nu_c0, ca.DM(Q))
        obs_next = ca.vertcat(x_next, ca.vec(P_next))
    elif observer == "passive":
        obs_next = obs_next_p
    else:
        obs_next = ca.MX(0, 1)
    c, s = ca.cos(eta_d[2]), ca.sin(eta_d[2])
    nu_d = ca.vertcat(
        c * eta_d_dot[0] + s * eta_d_dot[1], -s * eta_d_dot[0] + c * eta_d_dot[1], eta_d_dot[2]
    )
    names_in = [
        "obs",
        "x_true",
        "x_d",
        "z_pid",
        "z_alloc",
        "tau_prev",
        "pose",
        "pose_valid",
        "eta_r",
        "mask",
    ]
    names_out = [
        "obs_next",
        "x_d_next",
        "z_pid_next",
        "z_alloc_next",
        "x_hat",
        "eta_d",
        "eta_d_dot",
        "eta_d_ddot",
        "nu_d",
        "tau_cmd",
        "f",
        "tau_ach",
        "accepted",
        "nis",
    ]
    return ca.Function(
        f"{prefix}_dp_tick_{observer}",
        [obs, x_true, x_d, z_pid, z_alloc, tau_prev, pose, pose_valid, eta_r, mask],
        [
            obs_next,
            x_d_next,
            z_pid_next,
            z_alloc_next,
            x_hat,
            eta_d,
            eta_d_dot,
            eta_d_ddot,
            nu_d,
            tau_cmd,
            f,
            tau_ach,
            accepted,
            nis,
        ],
        names_in,
        names_out,
    )
