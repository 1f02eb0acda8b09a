"""Waypoint line-of-sight guidance with integral action (ILOS; Borhaug et al. 2008, Fossen 2021).

For the straight segment from ``p_k`` to ``p_{k+1}`` with path angle ``pi_p``::

    s   =  (x - x_k) cos pi_p + (y - y_k) sin pi_p        (along-track)
    e_y = -(x - x_k) sin pi_p + (y - y_k) cos pi_p        (cross-track)
    psi_d = pi_p - atan((e_y + sigma y_int) / Delta)
    y_int_dot = Delta e_y / (Delta^2 + (e_y + sigma y_int)^2)

``sigma = 0`` gives plain LOS (a steady cross-track offset under a cross current); the integral
state makes the vessel crab into the current. A heading loop turns ``psi_d`` into a yaw-rate
reference ``r_d = sat(-k_psi ssa(psi - psi_d), r_max)``; the velocity reference for PI-RFF is
``nu_d = [U_d, 0, r_d]``. ``y_int`` advances by forward Euler. Waypoint switching (segment
bookkeeping) is done by the `Los` wrapper.

At a waypoint switch ``pi_p`` and so ``psi_d`` jump, and with them ``r_d`` (up to ``r_max`` in
one tick): a step the PI-RFF answers with a yaw moment ``M_33 K_p,r r_max``, several times what
the thrusters give (C/S Voyager: 1.6 N m against 0.94 N m). With ``r_dot_max`` the reference
is rate limited by design instead, ``|r_d,k - r_d,k-1| <= r_dot_max dt``, at the yaw
acceleration the thrusters can give (`gnc.control.bundle_functions`: half the yaw capacity
over ``M_33``); the state is then ``y_int = [integral (m s); r_d of the last tick (rad/s)]``
(2), starting at 0 (at rest), and the output ``nu_d`` carries the limited ``r_d``.
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca
import numpy as np

from gnc.control._common import Rz, ssa
from gnc.design.gains import LosGains
from gnc.errors import ArgumentError, check_positive, check_shape
from gnc.rt.stateful import Stateful

__all__ = ["Los", "los_function"]


def los_function(
    prefix: str, gains: LosGains, dt: float, *, r_dot_max: float | None = None
) -> ca.Function:
    """``<prefix>_los(y_int, eta, wp_from, wp_to, U_d) -> y_int_next, psi_d, nu_d, e_y, s``.

    Parameters
    ----------
    prefix : str
    gains : LosGains
    dt : float
        Sample time [s].
    r_dot_max : float, optional
        Rate limit of the yaw-rate reference [rad/s^2] (module docstring); ``None``: none
        (``y_int`` is then the integral alone, (1)).

    Returns
    -------
    casadi.Function
        Inputs ``y_int`` (1, integral state [m s]; with ``r_dot_max``: (2), the integral and the
        last ``r_d`` [rad/s]), ``eta`` (3, NED pose), ``wp_from``,
        ``wp_to`` (2 each, NED [m]), ``U_d`` (1, surge speed reference [m/s]). Outputs
        ``y_int_next`` (1), ``psi_d`` (1, [rad] in [-pi, pi]), ``nu_d`` (3: ``[U_d, 0, r_d]``),
        ``e_y`` (1, cross-track [m], positive to starboard of the path), ``s`` (1, along-track
        distance from ``wp_from`` [m]).
    """
    dt = check_positive("dt", dt)
    limited = r_dot_max is not None
    y_int = ca.SX.sym("y_int", 2 if limited else 1)
    U_d = ca.SX.sym("U_d", 1)
    eta = ca.SX.sym("eta", 3)
    wp0, wp1 = ca.SX.sym("wp_from", 2), ca.SX.sym("wp_to", 2)
    d = wp1 - wp0
    pi_p = ca.atan2(d[1], d[0])
    # along- and cross-track distance: the offset from wp_from in the path frame
    track = Rz(pi_p).T @ ca.vertcat(eta[0:2] - wp0, 0)
    s, e_y = track[0], track[1]
    lk, sig = gains.lookahead, gains.sigma
    arg = e_y + sig * y_int[0]
    psi_d = ssa(pi_p - ca.atan(arg / lk))
    y_int_next = y_int[0] + dt * lk * e_y / (lk**2 + arg**2)
    r_d = -gains.k_psi * ssa(eta[2] - psi_d)
    r_d = ca.fmin(ca.fmax(r_d, -gains.r_max), gains.r_max)
    if limited:
        step = check_positive("r_dot_max", r_dot_max) * dt
        r_d = y_int[1] + ca.fmin(ca.fmax(r_d - y_int[1], -step), step)
        y_int_next = ca.vertcat(y_int_next, r_d)
    nu_d = ca.vertcat(U_d, 0, r_d)
    return ca.Function(
        f"{prefix}_los",
        [y_int, eta, wp0, wp1, U_d],
        [y_int_next, psi_d, nu_d, e_y, s],
        ["y_int", "eta", "wp_from", "wp_to", "U_d"],
        ["y_int_next", "psi_d", "nu_d", "e_y", "s"],
    )


class Los(Stateful):
    """Waypoint follower: holds ``y_int`` and the active segment, switches waypoints.

    Parameters
    ----------
    function : casadi.Function or runtime entry
        `los_function`.
    waypoints : array_like (n, 2)
        NED waypoints [m], ``n >= 2``.
    acceptance_radius : float
        Switch to the next segment when within this distance of its end, or past it [m].
    """

    def __init__(
        self,
        function: ca.Function,
        waypoints: Sequence[Sequence[float]],
        *,
        acceptance_radius: float,
    ) -> None:
        n = (
            function.size1_in("y_int")
            if isinstance(function, ca.Function)
            else int(np.size(function.inputs["y_int"]))
        )
        super().__init__(function, "y_int", np.zeros(n))
        wp = check_shape("waypoints", waypoints, (None, 2))
        if wp.shape[0] < 2:
            raise ArgumentError(f"waypoints must hold at least 2 points, got {wp.shape[0]}")
        self.waypoints = wp.copy()
        self.acceptance_radius = check_positive("acceptance_radius", acceptance_radius)
        self.segment = 0

    def step(self, eta: object, U_d: float) -> dict[str, np.ndarray]:
        """One tick; returns ``psi_d``, ``nu_d`` (3), ``e_y``, ``s`` and ``segment``."""
        eta = np.asarray(eta, dtype=float)
        k = self.segment
        if k < len(self.waypoints) - 2:
            end = self.waypoints[k + 1]
            seg = end - self.waypoints[k]
            length = np.linalg.norm(seg)
            along = np.dot(eta[:2] - self.waypoints[k], seg) / max(length, 1e-12)
            if np.linalg.norm(eta[:2] - end) < self.acceptance_radius or along > length:
                self.segment = k = k + 1
        out = self.call(
            eta=eta, wp_from=self.waypoints[k], wp_to=self.waypoints[k + 1], U_d=np.array([U_d])
        )
        out["segment"] = np.array([k])
        return out
