"""Run-time control laws: pure, named casadi Functions (state in, state out), 3 DOF.

Every Function is called ``<vessel>_3dof_<role>``:

- ``ref_filter(x_d, eta_r) -> x_d_next, eta_d, eta_d_dot, eta_d_ddot``
- ``dp_pid(z, eta, nu, eta_d, eta_d_dot, eta_d_ddot, tau_ach) -> z_next, tau_cmd``
- ``pi_rff(z, nu, nu_d, nu_d_dot, tau_ach) -> z_next, tau_cmd``
- ``los(y_int, eta, wp_from, wp_to, U_d) -> y_int_next, psi_d, nu_d, e_y, s``
- ``mux(m, mode, tau_dp, tau_vel, tau_manual) -> m_next, tau``

The wrappers (`RefFilter`, `DpPid`, `PiRff`, `Los`, `Mux`) hold the state arrays and accept a
casadi Function or a compiled runtime entry with the same ports.
"""

from __future__ import annotations

import casadi as ca

from gnc.control._common import ssa, wrap_angle
from gnc.control.dp_pid import AntiWindup, DpPid, dp_pid_function
from gnc.control.los import Los, los_function
from gnc.control.mux import Mux, mux_function
from gnc.control.pi_rff import PiRff, pi_rff_function
from gnc.control.ref_filter import RefFilter, ref_filter_function, ref_filter_matrices
from gnc.design.capacity import load_capacity
from gnc.design.gains import ControllerGains, default_gains
from gnc.errors import ArgumentError, check_positive
from gnc.models.params import VesselParams

__all__ = [
    "DpPid",
    "Los",
    "Mux",
    "PiRff",
    "RefFilter",
    "bundle_functions",
    "dp_pid_function",
    "los_function",
    "mux_function",
    "pi_rff_function",
    "ref_filter_function",
    "ref_filter_matrices",
    "ssa",
    "wrap_angle",
]


def bundle_functions(
    params: VesselParams,
    *,
    gains: ControllerGains | None = None,
    dt: float = 0.02,
    feedforward: bool = True,
    anti_windup: AntiWindup = "back_calculation",
) -> list[ca.Function]:
    """The control Functions of one vessel (3 DOF) for its bundle.

    Parameters
    ----------
    params : VesselParams
    gains : ControllerGains, optional
        Default: `gnc.design.default_gains` at ``1 / dt``. Its vessel must be ``params.name``.
    dt : float
        Controller sample time [s]; must match ``gains.dt`` if gains are given.
    feedforward : bool
        DP PID adds the reference feed-forward ``M nu_d_dot + D nu_d``.
    anti_windup : {"back_calculation", "conditional", "none"}
        Anti-windup of the DP PID and PI-RFF integrators.

    Returns
    -------
    list of casadi.Function
        ``<vessel>_3dof_ref_filter``, ``_dp_pid``, ``_pi_rff``, ``_los``, ``_mux``.
    """
    dt = check_positive("dt", dt)
    if gains is None:
        gains = default_gains(params, controller_rate_hz=1.0 / dt)
    if gains.vessel != params.name:
        raise ArgumentError(f"gains are for {gains.vessel!r}, not {params.name!r}")
    if abs(gains.dt - dt) > 1e-12:
        raise ArgumentError(f"dt = {dt} s does not match the gains' rate ({gains.dt} s)")
    prefix = f"{params.name}_3dof"
    M, D = params.matrices_3dof()
    return [
        ref_filter_function(prefix, gains.ref_filter, dt),
        dp_pid_function(
            prefix, gains.dp, dt, M=M, D=D, feedforward=feedforward, anti_windup=anti_windup
        ),
        pi_rff_function(prefix, gains.velocity, M, D, dt, anti_windup=anti_windup),
        # r_d rate limited at the yaw acceleration half the yaw capacity gives (gnc.control.los)
        los_function(prefix, gains.los, dt, r_dot_max=0.5 * load_capacity(params)[2] / M[2, 2]),
        mux_function(prefix, dt),
    ]
