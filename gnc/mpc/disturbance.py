"""The load-disturbance estimate of offset-free MPC for the ticks whose observer has no bias.

The MPC's disturbance ``d = [d_N, d_E, d_psi]`` [N, N, N m] (NED forces, yaw moment; the frame
of the passive observer's bias ``b``, `gnc.observers.passive`) is fed from the observer's own
bias estimate where there is one (the passive observer). The bundle's EKF (``obs`` of 43: no
bias state) and the truth observer have none; for them this estimator runs in the MPC tick.

Design (an input-disturbance observer on the MPC's own model, Maeder, Borrelli and Morari
2009, with a first-order filter instead of a Kalman gain). Each tick it predicts the estimate
of the previous tick ``x_prev`` over one period with the model's RK4 step under the load that
was applied, ``tau_prev + R(psi_prev)^T d_hat`` (the OCP's disturbance model), and reads the
velocity residual ``e_nu = nu_hat - nu_pred`` as the load the model missed,
``M e_nu / dt`` (body axes; ``M`` the model's 3 DOF inertia)::

    d_hat+ = clip(d_hat + (dt / T) R(psi_hat) M e_nu / dt,  +-d_max)

a first-order filter of time constant ``T`` [s] (`MpcConfig.disturbance_T`) of the missed
load, converging to a constant load ``d`` without bias (at ``d_hat = d`` the prediction is
exact on the model, ``e_nu = 0``). ``d_max`` per axis is the thrusters' reach
(`gnc.mpc.limits.tau_box`, outer; no larger load can be held). The first tick after a
start (``primed`` 0) only stores the estimate.

State ``z`` (10) = ``[d_hat (3); x_prev (6); primed (1)]``, all zero at start.

Generated Function::

    <prefix>_mpc_disturbance(z, x_hat, tau_prev) -> z_next, d
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from gnc.models import VesselModel, VesselParams, rk4
from gnc.mpc.limits import tau_box
from gnc.mpc.ocp import holding_load
from gnc.symbolic import Rz

__all__ = ["DISTURBANCE_STATE_SIZE", "disturbance_estimator"]

#: Length of the estimator state ``z`` (module docstring).
DISTURBANCE_STATE_SIZE = 10


def disturbance_estimator(
    params: VesselParams, *, dt: float, T: float, rate_limit_N_s: float = 2.0
) -> ca.Function:
    """Build ``<vessel>_3dof_mpc_disturbance`` (module docstring).

    Parameters
    ----------
    params : VesselParams
    dt : float
        Control period [s].
    T : float
        Filter time constant [s] (``>= dt``).
    rate_limit_N_s : float
        Force rate of thrusters without one in the fleet file (only for `tau_box`).

    Returns
    -------
    casadi.Function
        ``(z, x_hat, tau_prev) -> z_next, d``.
    """
    model = VesselModel(params, dof=3)
    step = rk4(model, dt)
    _, M = holding_load(model)
    reach = tau_box(params, rate_limit_N_s, inner=False)
    d_max = np.maximum(np.abs(reach.hi), np.abs(reach.lo))
    z = ca.SX.sym("z", DISTURBANCE_STATE_SIZE)
    x_hat = ca.SX.sym("x_hat", 6)
    tau_prev = ca.SX.sym("tau_prev", 3)
    d_hat, x_prev, primed = z[0:3], z[3:9], z[9]
    load = tau_prev + ca.mtimes(Rz(x_prev[2]).T, d_hat)
    nu_pred = step(x_prev, load, ca.DM.zeros(2))[3:6]
    missed = ca.mtimes(Rz(x_hat[2]), ca.mtimes(ca.DM(M), x_hat[3:6] - nu_pred))
    gain = min(1.0, dt / T) / dt
    d_new = ca.fmin(ca.fmax(d_hat + gain * missed, -ca.DM(d_max)), ca.DM(d_max))
    d_next = ca.if_else(primed > 0.5, d_new, d_hat)
    z_next = ca.vertcat(d_next, x_hat, ca.SX(1))
    return ca.Function(
        f"{params.name}_3dof_mpc_disturbance",
        [z, x_hat, tau_prev],
        [z_next, d_next],
        ["z", "x_hat", "tau_prev"],
        ["z_next", "d"],
    )
