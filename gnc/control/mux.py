"""Bumpless multiplexer between DP, velocity-control and manual force commands.

Mode ``0`` selects ``tau_dp``, ``1`` ``tau_vel``, ``2`` ``tau_manual``, ``3`` (path
following: LOS guidance feeding the velocity controller) ``tau_vel`` again (rounded to the
nearest; the codes are `gnc.rt.modes.Mode`). On a mode change the output keeps its
previous value: an offset ``tau_prev - tau_selected`` is captured and then decays as
``exp(-t / T_blend)``::

    tau = tau_selected + offset,   offset_{k+1} = exp(-dt / T_blend) offset_k

State ``m = [mode_prev, offset (3), tau_prev (3)]`` (7).

A block that sets the load itself for a tick (the MPC of `gnc.tick_mpc`, mode ``4``) leaves
the multiplexer the memory `held_memory` ``[mode, 0, tau]``: its next mode change (to the
DP PID on a fallback, or a switch) then blends from the load that block applied.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from gnc.errors import check_positive
from gnc.rt.modes import Mode
from gnc.rt.stateful import Stateful

__all__ = ["Mux", "held_memory", "mux_function"]

#: Length of the multiplexer state ``m``.
MEMORY_SIZE = 7


def held_memory(mode: object, tau: object) -> object:
    """The multiplexer state after a tick whose load ``tau`` another block set in ``mode``.

    Parameters
    ----------
    mode : casadi expression (1)
        Mode code of that tick (`gnc.rt.modes.Mode`).
    tau : casadi expression (3)
        The load applied that tick, body [N, N, N m].

    Returns
    -------
    casadi expression (7)
        ``[mode, 0, 0, 0, tau]``: no pending offset, ``tau`` the previous output that the
        next mode change blends from.
    """
    return ca.vertcat(mode, ca.DM.zeros(3), tau)

def mux_function(prefix: str, dt: float, *, blend_time: float = 2.0) -> ca.Function:
    """``<prefix>_mux(m, mode, tau_dp, tau_vel, tau_manual) -> m_next, tau``.

    Parameters
    ----------
    prefix : str
    dt : float
        Sample time [s].
    blend_time : float
        Time constant of the transfer [s].

    Returns
    -------
    casadi.Function
        Inputs ``m`` (7), ``mode`` (1: 0 DP, 1 velocity, 2 manual, 3 path: ``tau_vel``),
        ``tau_dp``, ``tau_vel``,
        ``tau_manual`` (3 each, body [N, N, N m]). Outputs ``m_next`` (7), ``tau`` (3).
    """
    dt = check_positive("dt", dt)
    decay = float(np.exp(-dt / check_positive("blend_time", blend_time)))
    m = ca.SX.sym("m", MEMORY_SIZE)
    mode = ca.SX.sym("mode", 1)
    tau_dp, tau_vel, tau_man = (ca.SX.sym(n, 3) for n in ("tau_dp", "tau_vel", "tau_manual"))
    sel = ca.floor(mode + 0.5)
    # codes from `Mode`: DP (and below) -> tau_dp, MANUAL -> tau_manual, every other
    # (VELOCITY, PATH: the velocity controller's load) -> tau_vel
    manual = ca.logic_and(sel > Mode.MANUAL - 0.5, sel <= Mode.MANUAL + 0.5)
    tau_sel = ca.if_else(sel <= Mode.DP + 0.5, tau_dp, ca.if_else(manual, tau_man, tau_vel))
    changed = ca.fabs(sel - m[0]) > 0.5
    offset = ca.if_else(changed, m[4:7] - tau_sel, m[1:4])
    tau = tau_sel + offset
    m_next = ca.vertcat(sel, decay * offset, tau)
    return ca.Function(
        f"{prefix}_mux",
        [m, mode, tau_dp, tau_vel, tau_man],
        [m_next, tau],
        ["m", "mode", "tau_dp", "tau_vel", "tau_manual"],
        ["m_next", "tau"],
    )


class Mux(Stateful):
    """Python holder of the multiplexer state; starts in ``mode`` with zero output history."""

    def __init__(self, function: ca.Function, mode: str | Mode = "dp") -> None:
        m0 = np.zeros(7)
        m0[0] = Mode.parse(mode)
        super().__init__(function, "m", m0)

    def step(
        self, mode: str | Mode, tau_dp: object, tau_vel: object, tau_manual: object
    ) -> np.ndarray:
        """One tick in ``mode`` (a `Mode` or its name); returns the blended ``tau`` (3)."""
        code = np.array([float(Mode.parse(mode))])
        out = self.call(mode=code, tau_dp=tau_dp, tau_vel=tau_vel, tau_manual=tau_manual)
        return out["tau"]
