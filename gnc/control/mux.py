"""Bumpless multiplexer between DP, velocity-control and manual force commands.

Mode ``0`` selects ``tau_dp``, ``1`` ``tau_vel``, ``2`` ``tau_manual``, ``3`` (path
following: LOS guidance feeding the velocity controller) ``tau_vel`` again (rounded to the
nearest; `MODES` is the one home of the codes). On a mode change the output keeps its
previous value: an offset ``tau_prev - tau_selected`` is captured and then decays as
``exp(-t / T_blend)``::

    tau = tau_selected + offset,   offset_{k+1} = exp(-dt / T_blend) offset_k

State ``m = [mode_prev, offset (3), tau_prev (3)]`` (7).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from gnc.control._common import Stateful
from gnc.errors import ArgumentError, check_positive

__all__ = ["MODES", "Mux", "mux_function"]

#: Multiplexer mode codes (the bundle's ``meta["modes"]``). ``path`` passes the velocity
#: controller's load like ``velocity``; the fused tick (`gnc.tick`) feeds that controller the
#: LOS guidance's reference in it.
MODES = {"dp": 0, "velocity": 1, "manual": 2, "path": 3}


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
    m = ca.SX.sym("m", 7)
    mode = ca.SX.sym("mode", 1)
    tau_dp, tau_vel, tau_man = (ca.SX.sym(n, 3) for n in ("tau_dp", "tau_vel", "tau_manual"))
    sel = ca.floor(mode + 0.5)
    manual = ca.logic_and(sel > 1.5, sel <= 2.5)
    tau_sel = ca.if_else(sel <= 0.5, tau_dp, ca.if_else(manual, tau_man, tau_vel))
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

    def __init__(self, function: ca.Function, mode: str = "dp") -> None:
        if mode not in MODES:
            raise ArgumentError(f"mode must be one of {sorted(MODES)}, got {mode!r}")
        m0 = np.zeros(7)
        m0[0] = MODES[mode]
        super().__init__(function, "m", m0)

    def step(self, mode: str, tau_dp: object, tau_vel: object, tau_manual: object) -> np.ndarray:
        """One tick; returns the blended ``tau`` (3)."""
        if mode not in MODES:
            raise ArgumentError(f"mode must be one of {sorted(MODES)}, got {mode!r}")
        out = self.call(
            mode=np.array([MODES[mode]]), tau_dp=tau_dp, tau_vel=tau_vel, tau_manual=tau_manual
        )
        return out["tau"]
