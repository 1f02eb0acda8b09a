"""Seeded Monte-Carlo consistency runs of the 3 DOF EKF (for tests and benchmarks).

Truth: the model's own RK4 step with additive process noise ``w ~ N(0, Q)`` and a smooth
known load; motion capture ``z = eta + v``, ``v ~ N(0, R_pose)`` every step. The EKF runs on
the same Functions (mapped over the runs with ``casadi.Function.map``).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from gnc.models.integrators import rk4
from gnc.models.params import VesselParams
from gnc.models.vessel import VesselModel
from gnc.observers.ekf import ekf_functions, nis_gate
from gnc.observers.noise import load_ekf_noise
from gnc.rt.angles import wrap_angle

__all__ = ["MonteCarlo", "monte_carlo_3dof"]


@dataclass(frozen=True)
class MonteCarlo:
    """Result of `monte_carlo_3dof`; arrays are (runs, steps, ...).

    Attributes
    ----------
    x_true, x_hat : numpy.ndarray
        (runs, steps, 6) truth and posterior estimate after each update.
    P : numpy.ndarray
        (runs, steps, 6, 6) posterior covariances.
    z : numpy.ndarray
        (runs, steps, 3) the motion-capture poses fed to the filter.
    nees : numpy.ndarray
        (runs, steps) ``e^T P^-1 e``, yaw error wrapped.
    dt : float
    R_pose, P0 : numpy.ndarray
    """

    x_true: np.ndarray
    x_hat: np.ndarray
    P: np.ndarray
    z: np.ndarray
    nees: np.ndarray
    dt: float
    R_pose: np.ndarray
    P0: np.ndarray


def load_profile(t: np.ndarray) -> np.ndarray:
    """The known load of the runs, (steps, 3) [N, N, N m]: slow sinusoids."""
    return np.stack(
        [
            0.6 * np.sin(2 * np.pi * t / 8.0),
            0.4 * np.cos(2 * np.pi * t / 6.0),
            0.05 * np.sin(2 * np.pi * t / 5.0),
        ],
        axis=1,
    )


def monte_carlo_3dof(
    params: VesselParams,
    *,
    runs: int = 50,
    steps: int = 500,
    dt: float = 0.02,
    seed: int = 0,
    q_scale: float = 1.0,
) -> MonteCarlo:
    """Run ``runs`` seeded EKF runs of ``steps`` pose updates at ``1/dt`` Hz.

    ``q_scale`` scales the process noise ``Q`` of the data files (truth and filter alike).
    """
    rng = np.random.default_rng(seed)
    model = VesselModel(params, dof=3)
    fs = ekf_functions(model, dt=dt)
    noise = load_ekf_noise(params, dof=3, dt=dt)
    Q, R = noise.Q * float(q_scale), noise.R_pose
    P0 = np.diag([0.02, 0.02, 0.02, 0.02, 0.02, 0.01]) ** 2
    t = np.arange(steps) * dt
    tau = load_profile(t)
    step = rk4(model, dt).map(runs)
    pred = fs.predict.map(runs)
    upd = fs.update_pose.map(runs)
    LQ, LR, L0 = (np.linalg.cholesky(a) for a in (Q, R, P0))
    x_true = np.zeros((runs, steps, 6))
    x_hat = np.zeros((runs, steps, 6))
    Ps = np.zeros((runs, steps, 6, 6))
    z = np.zeros((runs, steps, 3))
    xt = (L0 @ rng.standard_normal((6, runs))).T  # truth about the zero estimate
    xh = np.zeros((runs, 6))
    P = np.broadcast_to(P0, (runs, 6, 6)).copy()
    gate = nis_gate(noise.gate_probability, 3)
    nu_c = np.zeros((2, runs))

    def pack(Pr: np.ndarray) -> ca.DM:
        return ca.DM(np.hstack(list(Pr)))

    def unpack(Pm: ca.DM) -> np.ndarray:
        return np.array(Pm).reshape(6, runs, 6).transpose(1, 0, 2)

    for k in range(steps):
        # truth step k -> k+1 with process noise, then measure at k+1
        tk = np.repeat(tau[k][:, None], runs, axis=1)
        xt = np.array(step(xt.T, tk, nu_c)).T + (LQ @ rng.standard_normal((6, runs))).T
        zk = xt[:, 0:3] + (LR @ rng.standard_normal((3, runs))).T
        xp, Pp = pred(xh.T, pack(P), tk, nu_c, ca.repmat(ca.DM(Q), 1, runs))
        xu, Pu, _, _ = upd(xp, Pp, zk.T, ca.repmat(ca.DM(R), 1, runs), ca.DM.ones(1, runs) * gate)
        xh = np.array(xu).T
        P = unpack(Pu)
        x_true[:, k], x_hat[:, k], Ps[:, k], z[:, k] = xt, xh, P, zk
    e = x_true - x_hat
    e[..., 2] = wrap_angle(e[..., 2])
    nees = np.einsum("rki,rki->rk", e, np.linalg.solve(Ps, e[..., None])[..., 0])
    return MonteCarlo(x_true=x_true, x_hat=x_hat, P=Ps, z=z, nees=nees, dt=dt, R_pose=R, P0=P0)
