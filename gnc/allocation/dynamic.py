"""Maneuvering-based dynamic thrust allocation with hard rate limits and an exact discrete CBF.

After Gezer, Skjetne et al. (2024) (skadipy's ``MinimumMagnitude`` reference filter is the
public implementation). The forces ``xi`` track the manifold ``{xi : B xi = tau}``
parametrised by a null-space variable ``zeta`` (here in force coordinates, which stays valid
when a failure mask changes the null space)::

    xi_d  = K tau + P D_m zeta,          K = B_W^+ (masked),  P = I - K B,  D_m = diag(mask)
    e     = xi - xi_d
    ups   = -gamma D_m P^T H_J xi_d                           (gradient of 1/2 xi^T H_J xi)
    zeta+ = zeta + dt (ups + mu D_m P^T W e)
    u_nom = K tau_dot + P D_m ups - U_i e_i / (|e_i| + zeta_reg)   (CLF law per actuator)
    xi+   = argmin 1/2 |v - (xi + dt u_nom)|_W^2 + c/2 |B v - tau|_Q^2      (CLF-CBF QP)
            s.t. |v_k - xi_k| <= U_i dt                   (hard rate limit, every component)
                 h(v) >= (1 - dt/rho) h(xi)               (discrete CBF, every limit)
                 v_i = 0 for failed thrusters

Barriers: fixed / vectored ``h = f_max - f`` and ``f - f_min`` (an interval for ``v``);
azimuth ``h = R - |F|``, for which the discrete condition is the disc
``|v| <= (dt/rho) R + (1 - dt/rho) |F|``. Both are exact for the update ``xi+ = v`` (no
Euler/O(dt^2) error), and ``h(xi+) >= 0`` follows from ``h(xi) >= 0`` for ``dt <= rho``.
The feasible set is a product of per-actuator sets (interval; disc ∩ rate box) with exact
closed-form projections, so the QP is solved through its dual in the ``nt`` tracking
multipliers: ``v(lambda) = Proj_C(v_nom - W^-1 B^T lambda)``, damped semismooth Newton with a
monotone line search, warm-started from the multiplier kept in the state. Every iterate is a
projection onto ``C``: the limits and rates hold exactly at every sample whatever the
iteration count. The tracking term is a soft CLF for the manifold; its weights ``Q`` set the
priority (e.g. yaw over surge) under saturation, where skadipy's per-actuator barrier
correction loses yaw moment. At an equilibrium ``u_nom = 0``: ``xi = xi_d`` on the manifold at
the minimum of ``1/2 xi^T H_J xi`` (the minimum-norm solution for ``H_J = W``).
``H_J = W + k_az sum n_ref n_ref^T`` optionally penalises an azimuth's force normal to its
reference direction (deviation from the reference angle).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gnc.allocation._core import Layout, clip, dual_newton, masked_pinv, project_box_disc
from gnc.allocation.config import DynamicConfig
from gnc.errors import ArgumentError, check_finite, check_shape

__all__ = ["DynamicAllocator", "dynamic_function", "dynamic_state_size"]


def dynamic_state_size(nf: int, nt: int) -> int:
    """Length of the state ``[xi (nf); zeta (nf); tau_prev (nt); tau_dot (nt); started (1);
    lambda (nt)]`` (``lambda``: the tracking multiplier, warm start of the next step)."""
    return 2 * nf + 3 * nt + 1


def _rates(lay: Layout, cfg: DynamicConfig) -> np.ndarray:
    U = []
    for t in lay.thrusters:
        r = t.rate_limit_N_s if t.rate_limit_N_s is not None else cfg.default_rate_limit_N_s
        U.append(float(r))
    U = np.asarray(U)
    bad = U * cfg.dt >= 2.0 * cfg.zeta
    if np.any(bad):
        names = [t.name for t, b in zip(lay.thrusters, bad, strict=True) if b]
        raise ArgumentError(
            f"need rate * dt < 2 zeta for a stable CLF step; violated by {names} "
            f"(rates {U[bad].tolist()} N/s, dt={cfg.dt}, zeta={cfg.zeta})"
        )
    return U


def dynamic_function(params: Any, config: DynamicConfig | None = None) -> ca.Function:
    """Build ``<prefix>_alloc_dynamic``.

    Ports: ``(state[ns], tau_cmd[nt], tau_dot[nt], use_tau_dot[1], mask[n_thr]) ->
    (state_next[ns], f[nf], tau_ach[nt], tau_err[nt], xi_d[nf])`` with
    ``ns = 2 nf + 3 nt + 1`` (`dynamic_state_size`). ``use_tau_dot = 1`` uses the given ``tau_dot``
    [N/s, N m/s]; 0 uses the internal smoothed difference (zero on the first sample, no spike).
    A zero state is the clean start (tau = 0, zeta = 0).
    """
    cfg = config or DynamicConfig()
    lay = Layout(params, cfg.dof, cfg.thrust_weight)
    nf, nt, h = lay.nf, lay.nt, cfg.dt
    lam_h = cfg.dt / cfg.rho
    U = _rates(lay, cfg)
    prio = np.ones(nt) if cfg.tau_priority is None else np.asarray(cfg.tau_priority, float)
    az_idx = [i for i, t in enumerate(lay.thrusters) if t.kind == "azimuth"]
    refs = np.zeros(len(az_idx)) if cfg.azimuth_ref_rad is None else np.asarray(cfg.azimuth_ref_rad)
    if refs.shape != (len(az_idx),):
        raise ArgumentError(f"azimuth_ref_rad must have {len(az_idx)} entries, got {refs.shape}")
    H_J = np.diag(lay.w_f)
    for k, i in enumerate(az_idx):
        sl = lay.slices[i]
        n_ref = np.array([-np.sin(refs[k]), np.cos(refs[k])])
        H_J[sl, sl] += cfg.azimuth_weight * np.outer(n_ref, n_ref)
    ns = dynamic_state_size(nf, nt)

    state = ca.SX.sym("state", ns)
    tau = ca.SX.sym("tau_cmd", nt)
    tau_dot_in = ca.SX.sym("tau_dot", nt)
    use = ca.SX.sym("use_tau_dot", 1)
    mask = ca.SX.sym("mask", lay.n_thr)
    xi = state[:nf]
    zeta = state[nf : 2 * nf]
    tau_prev = state[2 * nf : 2 * nf + nt]
    tdot_prev = state[2 * nf + nt : 2 * nf + 2 * nt]
    started = state[2 * nf + 2 * nt]
    lam_prev = state[2 * nf + 2 * nt + 1 :]

    m_t = clip(mask, 0.0, 1.0)
    m_f = lay.expand(m_t)
    B = ca.DM(lay.B)
    W = ca.DM(np.diag(lay.w_f))

    # tau derivative: given, or smoothed difference (zero on the first sample)
    est = ca.if_else(
        started > 0.5,
        (1.0 - cfg.smoothing) * tdot_prev + cfg.smoothing * (tau - tau_prev) / h,
        ca.DM.zeros(nt),
    )
    tau_dot = ca.if_else(use > 0.5, tau_dot_in, est)

    K = masked_pinv(lay, m_f, 1e-8, 4)
    P = ca.DM.eye(nf) - K @ B
    PT_D = ca.diag(m_f) @ P.T
    xi_d = K @ tau + P @ (m_f * zeta)
    e = xi - xi_d
    ups = -cfg.gamma * PT_D @ (ca.DM(H_J) @ xi_d)
    zeta_next = zeta + h * (ups + cfg.mu * PT_D @ (W @ e))
    ff = K @ tau_dot + P @ (m_f * ups)

    # nominal CLF update, per actuator
    u_nom = []
    for i, sl in enumerate(lay.slices):
        ei = e[sl.start : sl.stop]
        u_nom.append(ff[sl.start : sl.stop] - U[i] * ei / (ca.sqrt(ca.sumsqr(ei)) + cfg.zeta))
    v_nom = xi + h * ca.vertcat(*u_nom)

    # per-actuator feasible sets of v = xi_next: hard rate box and exact discrete CBF
    def project(p):
        """Projection of p onto C and the (generalised) Jacobian blocks."""
        vs, Js = [], []
        for i, (t, sl) in enumerate(zip(lay.thrusters, lay.slices, strict=True)):
            step = U[i] * h
            F = xi[sl.start : sl.stop]
            pi = p[sl.start : sl.stop]
            if t.kind == "azimuth":
                R_k = lam_h * t.force_max_N + (1.0 - lam_h) * ca.sqrt(ca.sumsqr(F))
                vi, Ji = project_box_disc(pi, F, step, R_k)
            else:
                f_lo = t.force_min_N if t.kind == "fixed" else -t.force_max_N
                f_hi = t.force_max_N
                lo = ca.fmax(F - step, F - lam_h * (F - f_lo))
                hi = ca.fmin(F + step, F + lam_h * (f_hi - F))
                vi = clip(pi, lo, hi)
                Ji = ca.diag(ca.logic_and(pi > lo, pi < hi))
            vs.append(vi * m_t[i])
            Js.append(Ji * m_t[i])
        return ca.vertcat(*vs), ca.diagcat(*Js)

    # dual Newton on the tracking multiplier (nt unknowns); every iterate is feasible
    Winv = 1.0 / lay.w_f
    Qinv_c = np.diag(1.0 / (cfg.tracking_weight * prio))

    def primal(lmb):
        v, J = project(v_nom - ca.DM(Winv) * (B.T @ lmb))
        dv = v - v_nom
        val = (
            0.5 * ca.dot(dv, W @ dv)
            + ca.dot(lmb, B @ v - tau)
            - 0.5 * ca.dot(lmb, ca.DM(Qinv_c) @ lmb)
        )
        grad = B @ v - tau - ca.DM(Qinv_c) @ lmb
        curv = B @ (J + 1e-2 * ca.DM.eye(nf)) @ ca.diag(ca.DM(Winv)) @ B.T + ca.DM(Qinv_c)
        return v, val, grad, curv

    lmb0 = ca.if_else(started > 0.5, lam_prev, ca.DM.zeros(nt))
    lmb, v = dual_newton(primal, lmb0, cfg.newton_iterations)
    xi_next = v
    tau_ach = B @ xi_next
    state_next = ca.vertcat(xi_next, zeta_next, tau, est, 1.0, lmb)
    return ca.Function(
        f"{lay.prefix}_alloc_dynamic",
        [state, tau, tau_dot_in, use, mask],
        [state_next, xi_next, tau_ach, tau - tau_ach, xi_d],
        ["state", "tau_cmd", "tau_dot", "use_tau_dot", "mask"],
        ["state_next", "f", "tau_ach", "tau_err", "xi_d"],
    )


class DynamicAllocator:
    """Python wrapper of `dynamic_function`; holds the filter state.

    Parameters
    ----------
    params : VesselParams
        Vessel layout.
    config : DynamicConfig, optional
        Gains and sample time.

    Examples
    --------
    >>> from gnc.models import fleet
    >>> alloc = DynamicAllocator(fleet.load("voyager"))
    >>> out = alloc([0.0, 0.0, 0.0])
    >>> float(abs(out["f"]).max())
    0.0
    """

    def __init__(self, params: Any, config: DynamicConfig | None = None) -> None:
        self.config = config or DynamicConfig()
        self.function = dynamic_function(params, self.config)
        self.ns = self.function.size1_in(0)
        self.nt = self.function.size1_in(1)
        self.n_thr = self.function.size1_in(4)
        self.nf = self.function.size1_out(1)
        self.state = np.zeros(self.ns)

    def reset(self) -> None:
        """Clean start: tau = 0, zeta = 0, forces 0."""
        self.state = np.zeros(self.ns)

    @property
    def f(self) -> np.ndarray:
        """Current forces [N]."""
        return self.state[: self.nf].copy()

    def __call__(self, tau_cmd, tau_dot=None, mask=None) -> dict[str, np.ndarray]:
        """One filter step; returns ``f``, ``tau_ach``, ``tau_err``, ``xi_d``."""
        tau = check_finite("tau_cmd", check_shape("tau_cmd", tau_cmd, (self.nt,)))
        use = 0.0 if tau_dot is None else 1.0
        td = np.zeros(self.nt) if tau_dot is None else check_shape("tau_dot", tau_dot, (self.nt,))
        m = np.ones(self.n_thr) if mask is None else check_shape("mask", mask, (self.n_thr,))
        out = self.function(state=self.state, tau_cmd=tau, tau_dot=td, use_tau_dot=use, mask=m)
        res = {k: np.asarray(v, dtype=float).ravel() for k, v in out.items()}
        self.state = res.pop("state_next")
        return res
