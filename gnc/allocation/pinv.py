"""Weighted pseudo-inverse allocation with null-space projection toward preferred forces.

::

    f_u = B_W^+ tau + (I - B_W^+ B) f_pref = f_pref + B_W^+ (tau - B f_pref)
    B_W^+ = W^-1 B^T (B W^-1 B^T)^-1                    (min ||f - f_pref||_W s.t. B f = tau)
    f = sat(f_u),   tau_ach = B f,   tau_err = tau - tau_ach

``sat`` clips fixed and vectored forces to their limits and scales an azimuth force radially
onto its disc. Failed thrusters (``mask = 0``) get zero inverse weight (zero force).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gnc.allocation._core import Layout, masked_pinv, project_limits
from gnc.allocation.config import PinvConfig
from gnc.errors import check_finite, check_shape

__all__ = ["PinvAllocator", "pinv_function"]


def pinv_function(params: Any, config: PinvConfig | None = None) -> ca.Function:
    """Build ``<prefix>_alloc_pinv``.

    Ports: ``(state[nf], tau_cmd[nt], f_pref[nf], mask[n_thr]) -> (state_next[nf], f[nf],
    tau_ach[nt], tau_err[nt], f_unsat[nf])``; ``state`` is the previous ``f`` (the pinv is
    memoryless; the port keeps the allocators interchangeable), ``mask`` 1 = healthy.
    """
    cfg = config or PinvConfig()
    lay = Layout(params, cfg.dof, cfg.thrust_weight)
    state = ca.SX.sym("state", lay.nf)
    tau = ca.SX.sym("tau_cmd", lay.nt)
    f_pref = ca.SX.sym("f_pref", lay.nf)
    mask = ca.SX.sym("mask", lay.n_thr)
    m_f = lay.expand(ca.fmin(ca.fmax(mask, 0.0), 1.0))
    K = masked_pinv(lay, m_f, cfg.regularisation, cfg.refinements)
    B = ca.DM(lay.B)
    fp = f_pref * m_f
    f_u = fp + K @ (tau - B @ fp)
    f = project_limits(lay, f_u, m_f)
    tau_ach = B @ f
    return ca.Function(
        f"{lay.prefix}_alloc_pinv",
        [state, tau, f_pref, mask],
        [f, f, tau_ach, tau - tau_ach, f_u],
        ["state", "tau_cmd", "f_pref", "mask"],
        ["state_next", "f", "tau_ach", "tau_err", "f_unsat"],
    )


class PinvAllocator:
    """Python wrapper of `pinv_function` (holds the state and the preferred forces).

    Parameters
    ----------
    params : VesselParams
        Vessel layout.
    config : PinvConfig, optional
        Options.
    f_pref : array_like, shape (nf,), optional
        Preferred forces [N] (default zero: minimum weighted norm).
    """

    def __init__(self, params: Any, config: PinvConfig | None = None, f_pref=None) -> None:
        self.config = config or PinvConfig()
        self.function = pinv_function(params, self.config)
        self.nf = self.function.size1_in(0)
        self.nt = self.function.size1_in(1)
        self.n_thr = self.function.size1_in(3)
        self.f_pref = (
            np.zeros(self.nf) if f_pref is None else check_shape("f_pref", f_pref, (self.nf,))
        )
        self.state = np.zeros(self.nf)

    def __call__(self, tau_cmd, mask=None) -> dict[str, np.ndarray]:
        """Allocate ``tau_cmd`` [N, N m]; returns ``f``, ``tau_ach``, ``tau_err``, ``f_unsat``."""
        tau = check_finite("tau_cmd", check_shape("tau_cmd", tau_cmd, (self.nt,)))
        m = np.ones(self.n_thr) if mask is None else check_shape("mask", mask, (self.n_thr,))
        out = self.function(state=self.state, tau_cmd=tau, f_pref=self.f_pref, mask=m)
        res = {k: np.asarray(v, dtype=float).ravel() for k, v in out.items()}
        self.state = res.pop("state_next")
        return res
