"""Extended Kalman filter derived from the vessel model: pure, named CasADi Functions.

State ``x_a = [x; b]``: the model state ``x`` (``[eta; nu]``, 6 or 12) and, optionally, a
slowly varying load bias ``b`` (3 or 6; force components in NED, moments in body axes)
entering the model as ``tau_eff = tau + T_b(eta)^T b``, ``T_b = blockdiag(R(Theta), I)``
(3 DOF: ``R(psi)`` with ``b = [b_N, b_E, b_N_moment]``).

Prediction (one step ``dt`` of the model's RK4 integrator, `gnc.models.rk4`)::

    x_next = rk4(x, tau_eff, nu_c),  b_next = b
    F_a = [[F + G dtau_eff/dx, G dtau_eff/db], [0, I]],   P_next = F_a P F_a^T + Q

with ``F, G`` from `gnc.models.step_jacobian` (CasADi algorithmic differentiation, no finite
differences). Update (Joseph form, wrapped angle innovations, NIS gate)::

    y = z - h(x_a) (angles wrapped to (-pi, pi]),  S = H P H^T + R,  K = P H^T S^-1
    nis = y^T S^-1 y;  accept iff nis <= gate
    x_a+ = x_a + K y,  P+ = (I - K H) P (I - K H)^T + K R K^T   (rejected: unchanged)

Measurement models: motion-capture pose (3 DOF ``[x, y, psi]``, 6 DOF ``eta``); IMU at the body
origin, ``[omega; f]`` with specific force ``f = nu_dot_lin + omega x v - R^T [0, 0, g]``
(3 DOF ``[r, f_x, f_y]``); body velocity ``nu``.

Generated Functions (``v = "ekf"``, or ``"ekf_bias"`` with the bias state)::

    <prefix>_<v>_predict(x, P, tau, nu_c, Q) -> x_next, P_next
    <prefix>_<v>_update_pose(x, P, z, R, gate) -> x_next, P_next, nis, accepted
    <prefix>_<v>_update_imu(x, P, z, tau, nu_c, R, gate) -> x_next, P_next, nis, accepted
    <prefix>_<v>_update_velocity(x, P, z, R, gate) -> x_next, P_next, nis, accepted
    <prefix>_<v>_update_pose_recover(x, P, c, z, R, gate)
        -> x_next, P_next, c_next, nis, accepted, reinit

``x`` here is ``x_a`` (n = nx + nb), ``P`` and ``Q`` are full (n, n) matrices, ``accepted`` is
1.0 or 0.0. A gate of ``inf`` disables gating.

A recovering gate (``update_pose_recover``, the one the fused control tick uses): a plain NIS
gate locks itself out once the estimate has drifted a few sigma from the truth faster than the
prediction widens ``P`` (mocap noisier than assumed, dropouts, unmodelled loads: every later
pose is rejected and the controller holds a phantom vessel). ``c`` counts the consecutive
rejected poses (the callers call it only with a pose: a missing one leaves ``c`` as it is, an
accepted one clears it)::

    rejected, c + 1 <  n_inflate:                 P+ = P,            c+ = c + 1
    rejected, n_inflate <= c + 1 < n_inflate + m:  P+ = lambda P,     c+ = c + 1  (inflation)
    rejected, c + 1 >= n_reinit:  pose+ = z, P+ = blockdiag(R, P_rest + s_v^2 I), c+ = 0
    accepted:                     the Kalman update above,            c+ = 0

(``m = max_inflations``). Inflation widens the gate smoothly for the common marginal lock-out
(innovations a few times the gate); the bounded inflation (``lambda^m``) keeps a gross outlier
out of the Kalman update, where the cross-covariance would turn a metres-sized innovation into
a velocity spike; the re-initialisation takes the pose from the measurement (heading kept
continuous), keeps the velocity with its variance widened by ``s_v^2`` (``P_rest``: the
velocity and bias block, ``I`` on the velocity entries) and drops the pose correlations. A
re-initialised sample counts as accepted (``reinit`` = 1). The defaults are the module
constants `RECOVERY`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from gnc.errors import ArgumentError, check_positive
from gnc.models.integrators import rk4, step_jacobian
from gnc.models.vessel import R_zyx, VesselModel
from gnc.symbolic import Rz, ssa

__all__ = [
    "RECOVERY",
    "EkfFunctions",
    "GateRecovery",
    "ekf_functions",
    "nis_gate",
]


@dataclass(frozen=True)
class GateRecovery:
    """Tuning of the recovering pose gate (``update_pose_recover``; module docstring).

    Counts are poses that reached the filter (valid samples), not ticks: at 50 Hz motion
    capture one sample is 20 ms.

    Attributes
    ----------
    n_inflate : int
        Consecutive rejections before the covariance is inflated (>= 1).
    inflation : float
        Factor ``lambda`` applied to ``P`` at each further rejection (> 1).
    max_inflations : int
        Inflations at most per run of rejections (total factor ``lambda^max_inflations``).
    n_reinit : int
        Consecutive rejections that re-initialise the pose from the measurement
        (> ``n_inflate + max_inflations``).
    velocity_std : tuple of float
        Standard deviation added to the velocity at a re-initialisation [m/s, m/s, rad/s]
        (the ``s_v`` of the module docstring; one entry per DOF of ``nu``, or one for all).
    """

    n_inflate: int
    inflation: float
    max_inflations: int
    n_reinit: int
    velocity_std: tuple[float, ...]

    def __post_init__(self) -> None:
        if int(self.n_inflate) != self.n_inflate or self.n_inflate < 1:
            raise ArgumentError(f"n_inflate must be an integer >= 1, got {self.n_inflate!r}")
        if not (np.isfinite(self.inflation) and self.inflation > 1.0):
            raise ArgumentError(f"inflation must be a finite number > 1, got {self.inflation!r}")
        if int(self.max_inflations) != self.max_inflations or self.max_inflations < 0:
            raise ArgumentError(
                f"max_inflations must be an integer >= 0, got {self.max_inflations!r}"
            )
        if int(self.n_reinit) != self.n_reinit or not (
            self.n_reinit > self.n_inflate + self.max_inflations
        ):
            raise ArgumentError(
                f"n_reinit must be an integer > n_inflate + max_inflations = "
                f"{self.n_inflate + self.max_inflations}, got {self.n_reinit!r}"
            )
        sv = tuple(float(v) for v in np.atleast_1d(self.velocity_std))
        if not sv or not all(np.isfinite(v) and v >= 0.0 for v in sv):
            raise ArgumentError(f"velocity_std must be non-negative numbers, got {sv!r}")
        object.__setattr__(self, "velocity_std", sv)


#: Default recovery of the pose gate, chosen on 30-minute DP runs (tests/test_ekf_lockout.py;
#: 20 seeds, mocap noise 1, 1.5, 2x the filter's R, dropouts): inflate after 3 consecutive
#: rejections (a consistent filter rejects 3 in a row with probability 1e-12 at the 0.9999
#: gate, a 2x noise mismatch about once in 300 samples, each time a single doubling),
#: doubling ``P`` at most 6 times (64x variance: drifts up to 8x the gate's radius get a
#: Kalman update, a metre-sized jump cannot), and re-initialise the pose after 100 in a row
#: (2 s at 50 Hz: a glitch burst shorter than that is rejected whole, and a genuine mocap
#: jump trips the hardware watchdog's ``max_rejected_poses`` = 10 to SAFE long before the
#: estimate follows it). Inflation alone removed every lock-out of those runs; re-initialisation
#: alone left 7 of 60 (rejection runs up to 6.5 s, estimate errors up to 0.78 m), so it is
#: only the bound for gross errors. At a re-initialisation the velocity variance grows by
#: (0.1 m/s)^2, (0.1 rad/s)^2 (the start covariance of the vessel bundle).
RECOVERY = GateRecovery(
    n_inflate=3, inflation=2.0, max_inflations=6, n_reinit=100, velocity_std=(0.1,)
)


@dataclass(frozen=True)
class EkfFunctions:
    """The EKF Functions of one model and step, and their dimensions.

    Attributes
    ----------
    predict, update_pose, update_pose_recover, update_imu, update_velocity : casadi.Function
        See the module docstring for the ports.
    transition_jacobian : casadi.Function
        ``<prefix>_<variant>_transition_jac(x, tau, nu_c) -> F`` (n, n), the ``F_a`` of predict.
    measurements : dict of casadi.Function
        ``"pose"``, ``"imu"``, ``"velocity"``: ``<prefix>_<variant>_h_<kind>(x, tau, nu_c)
        -> h, H`` (the prediction of the measurement and its Jacobian; for checks and tools).
    n : int
        Filter state dimension ``nx + nb``.
    nx, nb : int
        Model state and bias dimensions.
    dt : float
        Prediction step [s].
    prefix, variant : str
        Names are ``<prefix>_<variant>_<role>``.
    """

    predict: ca.Function
    update_pose: ca.Function
    update_pose_recover: ca.Function
    update_imu: ca.Function
    update_velocity: ca.Function
    transition_jacobian: ca.Function
    measurements: dict
    n: int
    nx: int
    nb: int
    dt: float
    prefix: str
    variant: str

    @property
    def functions(self) -> list[ca.Function]:
        """The predict and update Functions, for a bundle."""
        return [
            self.predict,
            self.update_pose,
            self.update_pose_recover,
            self.update_imu,
            self.update_velocity,
        ]


def _bias_map(model: VesselModel, eta: ca.SX) -> ca.SX:
    """``T_b(eta)^T``: NED bias -> body load."""
    if model.dof == 3:
        return Rz(eta[2]).T
    R = R_zyx(eta[3], eta[4], eta[5])
    return ca.diagcat(R.T, ca.SX.eye(3))


def _update_function(
    name: str,
    xa: ca.SX,
    P: ca.SX,
    z: ca.SX,
    h: ca.SX,
    wrap: tuple[int, ...],
    extra: list[tuple[str, ca.SX]],
) -> ca.Function:
    m = z.shape[0]
    n = xa.shape[0]
    R = ca.SX.sym("R", m, m)
    gate = ca.SX.sym("gate")
    Ps = 0.5 * (P + P.T)
    H = ca.jacobian(h, xa)
    y = z - h
    for i in wrap:
        y[i] = ssa(y[i])
    S = H @ Ps @ H.T + R
    S = 0.5 * (S + S.T)
    K = ca.solve(S, H @ Ps).T
    nis = ca.dot(y, ca.solve(S, y))
    ok = nis <= gate
    IKH = ca.SX.eye(n) - K @ H
    P_j = IKH @ Ps @ IKH.T + K @ R @ K.T
    P_j = 0.5 * (P_j + P_j.T)
    x_next = xa + ca.if_else(ok, K @ y, ca.SX.zeros(n))
    P_next = ca.if_else(ok, P_j, Ps)
    ins = [("x", xa), ("P", P), ("z", z), *extra, ("R", R), ("gate", gate)]
    return ca.Function(
        name,
        [s for _, s in ins],
        [x_next, P_next, nis, ca.if_else(ok, 1.0, 0.0)],
        [k for k, _ in ins],
        ["x_next", "P_next", "nis", "accepted"],
    )


def _recovering_pose_update(
    name: str, update: ca.Function, n: int, dof: int, wrap: tuple[int, ...], rec: GateRecovery
) -> ca.Function:
    """``update_pose_recover``: the gated pose update with the counter ``c`` (module doc)."""
    xa = ca.SX.sym("x", n)
    P = ca.SX.sym("P", n, n)
    c = ca.SX.sym("c")
    z = ca.SX.sym("z", dof)
    R = ca.SX.sym("R", dof, dof)
    gate = ca.SX.sym("gate")
    xu, Pu, nis, acc = update(xa, P, z, R, gate)
    Ps = 0.5 * (P + P.T)
    # A corrupted counter (negative, NaN) restarts at 0; it never needs to exceed n_reinit.
    c0 = ca.if_else(c >= 0.0, ca.fmin(ca.floor(c + 0.5), rec.n_reinit), 0.0)
    c1 = c0 + 1.0
    ok = acc > 0.5
    reinit = ca.logic_and(ca.logic_not(ok), c1 >= rec.n_reinit)
    inflate = ca.logic_and(c1 >= rec.n_inflate, c1 < rec.n_inflate + rec.max_inflations)
    # re-initialisation: the pose from z (heading continuous), velocity kept, variance widened
    pose = ca.vertcat(*[xa[i] + ssa(z[i] - xa[i]) if i in wrap else z[i] for i in range(dof)])
    x_re = ca.vertcat(pose, xa[dof:n])
    if len(rec.velocity_std) not in (1, dof):
        raise ArgumentError(
            f"velocity_std must have 1 or {dof} entries, got {len(rec.velocity_std)}"
        )
    sv = np.broadcast_to(np.asarray(rec.velocity_std, dtype=float), (dof,))
    add = np.zeros(n - dof)
    add[0:dof] = sv**2
    P_re = ca.diagcat(0.5 * (R + R.T), Ps[dof:n, dof:n] + ca.diag(ca.DM(add)))
    P_rej = ca.if_else(inflate, rec.inflation * Ps, Ps)
    x_next = ca.if_else(reinit, x_re, ca.if_else(ok, xu, xa))
    P_next = ca.if_else(reinit, P_re, ca.if_else(ok, Pu, P_rej))
    c_next = ca.if_else(ca.logic_or(ok, reinit), 0.0, c1)
    used = ca.logic_or(ok, reinit)
    return ca.Function(
        name,
        [xa, P, c, z, R, gate],
        [x_next, P_next, c_next, nis, ca.if_else(used, 1.0, 0.0), ca.if_else(reinit, 1.0, 0.0)],
        ["x", "P", "c", "z", "R", "gate"],
        ["x_next", "P_next", "c_next", "nis", "accepted", "reinit"],
    )


def ekf_functions(
    model: VesselModel,
    *,
    dt: float = 0.02,
    bias: bool = False,
    substeps: int = 1,
    recovery: GateRecovery = RECOVERY,
) -> EkfFunctions:
    """Derive the EKF Functions from a vessel model.

    Parameters
    ----------
    model : VesselModel
        3 or 6 DOF model.
    dt : float
        Prediction step [s] (the filter rate); the RK4 step uses ``substeps`` sub-steps.
    bias : bool
        Augment the state with the slowly varying load bias ``b`` (random walk).
    substeps : int
        RK4 sub-steps per prediction.
    recovery : GateRecovery
        Tuning of ``update_pose_recover`` (default `RECOVERY`, its rationale there).

    Returns
    -------
    EkfFunctions

    Examples
    --------
    >>> from gnc.models import fleet, VesselModel
    >>> f = ekf_functions(VesselModel(fleet.load("voyager"), dof=3), dt=0.02)
    >>> f.predict.name(), f.update_pose.name_in()
    ('voyager_3dof_ekf_predict', ['x', 'P', 'z', 'R', 'gate'])
    """
    dt = check_positive("dt", dt)
    nx, dof = model.nx, model.dof
    nb = dof if bias else 0
    n = nx + nb
    variant = "ekf_bias" if bias else "ekf"
    base = f"{model.prefix}_{variant}"
    step = rk4(model, dt, substeps=substeps)
    jac = step_jacobian(step)

    xa = ca.SX.sym("x", n)
    P = ca.SX.sym("P", n, n)
    tau = ca.SX.sym("tau", dof)
    nu_c = ca.SX.sym("nu_c", model.ncurrent)
    Q = ca.SX.sym("Q", n, n)
    x = xa[0:nx]
    eta, nu = x[0:dof], x[dof:nx]
    if bias:
        b = xa[nx:n]
        tau_eff = tau + _bias_map(model, eta) @ b
    else:
        tau_eff = tau
    x_next = step(x, tau_eff, nu_c)
    F, G = jac(x, tau_eff, nu_c)
    if bias:
        Fa = ca.vertcat(
            ca.horzcat(F + G @ ca.jacobian(tau_eff, x), G @ ca.jacobian(tau_eff, b)),
            ca.horzcat(ca.SX.zeros(nb, nx), ca.SX.eye(nb)),
        )
        xa_next = ca.vertcat(x_next, b)
    else:
        Fa, xa_next = F, x_next
    Ps = 0.5 * (P + P.T)
    P_next = Fa @ Ps @ Fa.T + 0.5 * (Q + Q.T)
    predict = ca.Function(
        f"{base}_predict",
        [xa, P, tau, nu_c, Q],
        [xa_next, 0.5 * (P_next + P_next.T)],
        ["x", "P", "tau", "nu_c", "Q"],
        ["x_next", "P_next"],
    )

    # Motion-capture pose.
    z_pose = ca.SX.sym("z", dof)
    wrap_pose = (2,) if dof == 3 else (3, 5)
    update_pose = _update_function(f"{base}_update_pose", xa, P, z_pose, eta, wrap_pose, [])
    update_pose_recover = _recovering_pose_update(
        f"{base}_update_pose_recover", update_pose, n, dof, wrap_pose, recovery
    )

    # IMU at the body origin: angular rate and specific force.
    nu_dot = model.dynamics(x, tau_eff, nu_c)[dof:nx]
    if dof == 3:
        u, v, r = nu[0], nu[1], nu[2]
        h_imu = ca.vertcat(r, nu_dot[0] - r * v, nu_dot[1] + r * u)
    else:
        v_lin, omega = nu[0:3], nu[3:6]
        R = R_zyx(eta[3], eta[4], eta[5])
        g_n = ca.DM([0.0, 0.0, model.params.g])
        f = nu_dot[0:3] + ca.cross(omega, v_lin) - R.T @ g_n
        h_imu = ca.vertcat(omega, f)
    z_imu = ca.SX.sym("z", h_imu.shape[0])
    update_imu = _update_function(
        f"{base}_update_imu", xa, P, z_imu, h_imu, (), [("tau", tau), ("nu_c", nu_c)]
    )

    z_vel = ca.SX.sym("z", dof)
    update_velocity = _update_function(f"{base}_update_velocity", xa, P, z_vel, nu, (), [])
    transition_jacobian = ca.Function(
        f"{base}_transition_jac", [xa, tau, nu_c], [Fa], ["x", "tau", "nu_c"], ["F"]
    )
    measurements = {
        k: ca.Function(
            f"{base}_h_{k}",
            [xa, tau, nu_c],
            [h, ca.jacobian(h, xa)],
            ["x", "tau", "nu_c"],
            ["h", "H"],
        )
        for k, h in (("pose", eta), ("imu", h_imu), ("velocity", nu))
    }
    return EkfFunctions(
        predict=predict,
        update_pose=update_pose,
        update_pose_recover=update_pose_recover,
        update_imu=update_imu,
        update_velocity=update_velocity,
        transition_jacobian=transition_jacobian,
        measurements=measurements,
        n=n,
        nx=nx,
        nb=nb,
        dt=dt,
        prefix=model.prefix,
        variant=variant,
    )


def nis_gate(probability: float, m: int) -> float:
    """NIS gate threshold ``chi2.ppf(probability, m)`` for an m-dimensional measurement."""
    from scipy.stats import chi2

    return float(chi2.ppf(probability, m))
