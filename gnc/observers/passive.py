"""Nonlinear passive observer with wave filtering and bias estimation (3 DOF).

Fossen (2021), Handbook of Marine Craft Hydrodynamics and Motion Control, 2nd ed., ch. 13
(passive observer of Fossen and Strand 1999)::

    xi_dot    = A_w xi + K_1(omega_0) y~
    eta_dot   = R(psi_y) nu + K_2 y~
    b_dot     = -T^-1 b + K_3 y~
    M nu_dot + C(nu) nu + D(nu) nu = R(psi_y)^T b + tau + R(psi_y)^T K_4 y~
    y^ = eta + C_w xi,   y~ = y - y^ (yaw entry wrapped to (-pi, pi])

The velocity equation is the vessel model's own 3 DOF dynamics (`gnc.models.VesselModel`:
``M = M_RB + M_A``, Coriolis-centripetal ``C_RB(nu) + C_A(nu)`` and the model's damping,
linear and quadratic), driven by the same injection terms, where the handbook writes the
low-speed form ``M nu_dot = -D nu + ...``. The low-speed form leaves the Munk moment
``(Y_vdot - X_udot) u v`` of ``C_A`` to the bias estimate, which is too slow for it on a light
hull: C/S Saucer (``X_udot`` 0.76 kg, ``Y_vdot`` 3.8 kg, ``I_z + N_rdot`` 0.11 kg m^2) moving
diagonally at 45 deg yaw took a yaw estimate error of 0.46 rad, and its 4-corner test failed
on the ideal plant (0/8 runs; with the model's dynamics 8/8, yaw RMSE 11.7 -> 0.85 deg).
The handbook's passivity proof covers the low-speed form; with ``C(nu_hat) nu_hat`` the
observer is exact on its own model, and the difference ``C(nu) nu - C(nu_hat) nu_hat`` is
quadratic in the small model-ship speeds (< 0.3 m/s in the basin); no global proof is
claimed for it.

with the second-order wave model per DOF ``i``
``A_w = [[0, I], [-Omega^2, -2 Lambda Omega]]``, ``C_w = [0, I]``
(``Omega = diag(omega_0i)``, ``Lambda = diag(lambda_i)``), ``xi = [xi_1; xi_2]``,
``eta_w = xi_2``, and the handbook's gains (eq. 13.110-13.112)::

    K_1 = [diag(-2 (zeta_ni - lambda_i) omega_ci / omega_0i); diag(2 omega_0i (zeta_ni - lambda_i))]
    K_2 = diag(omega_ci)
    1 / T_i << K_3i / K_4i < omega_0i < omega_ci,   zeta_ni > lambda_i

``K_3`` and ``K_4`` are chosen here inside that rule as ``K_4i = M_ii omega_ci omega_vi``
(velocity-correction bandwidth ``omega_vi = velocity_ratio * omega_0i``) and
``K_3i = K_4i bias_ratio omega_0i``, with ``M`` the model's 3 DOF inertia (`PassiveGains.M`,
``D``: the linear matrices, used for the gains; the dynamics are the model's).

The sea state is a run-time input, as a lab sets the wave filter for the day's sea without
rebuilding: ``omega_wave`` [rad/s] is the peak frequency ``2 pi / T_p`` of the sea the
wave model is tuned to (`gnc.hydro.seastate.SeaState.omega_p`; the harness sets it from the
scenario's sea). The gains above are homogeneous in ``omega_0`` (``K_1``'s upper
block of degree 0, its lower block and ``K_2`` of degree 1, ``K_4`` of 2, ``K_3`` of 3), so
the tuning made for the data file's ``omega_0`` is rescaled in closed form to
``omega_0 = omega_wave`` (every DOF; the same ratios, so the same tuning rules hold).
``omega_wave <= 0`` is calm water: no wave model (``K_1 = 0``, ``xi`` held at zero,
``eta_w_hat = 0``) and the injection gains of the data file's ``omega_0``. A wave filter
in calm water only costs phase: its notch stores ``-A_w^-1 K_1`` of a steady innovation
(``2 (zeta_n - lambda) omega_c / omega_0 = 6.4`` times it with the default tuning) in
``xi_2``, so while the vessel moves the estimate is off by ~7 times the innovation; on the
basin preset this was ~5 mm at the corner approach speed of C/S Voyager, and the 4-corner
test, whose sequencer decides on the estimate and whose metric judges the true pose,
passed 4/8 runs (21/32 over the fleet), against 32/32 without the wave model.
``omega_wave`` is clipped to ``1 / (1.1 dt)`` (the RK4 step's limit).

Discretisation: classical RK4 over one step ``dt`` with ``y``, ``tau`` and ``R(psi_y)`` held
constant (zero-order hold). ``valid = 0`` sets ``y~ = 0`` and uses the estimated heading in
``R`` (dead reckoning on the model).

Generated Function::

    <prefix>_passive_observer(x, y, tau, valid, omega_wave)
        -> x_next, eta_hat, nu_hat, b_hat, eta_w_hat

``x`` (15,) = ``[xi (6); eta (3); nu (3); b (3)]``, ``b`` in NED (N, N, N m); outputs from
``x_next``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from gnc.errors import ArgumentError, ParameterError, check_positive
from gnc.models.integrators import rk4_stage
from gnc.models.params import VesselParams
from gnc.models.vessel import VesselModel
from gnc.observers.noise import load_config
from gnc.symbolic import Rz, ssa

__all__ = ["PassiveGains", "passive_gains", "passive_observer"]


@dataclass(frozen=True)
class PassiveGains:
    """Gains and wave model of the passive observer (all per DOF x, y, psi).

    Attributes
    ----------
    omega_0, lambda_ : numpy.ndarray
        Dominant wave frequency [rad/s] and relative damping of the wave model, (3,).
    K1 : numpy.ndarray
        (6, 3). ``K2``, ``K3``, ``K4``: (3, 3) diagonal. ``T``: bias time constants [s], (3,).
    M, D : numpy.ndarray
        3 DOF inertia and linear damping used by the observer, (3, 3).
    """

    omega_0: np.ndarray
    lambda_: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    K3: np.ndarray
    K4: np.ndarray
    T: np.ndarray
    M: np.ndarray
    D: np.ndarray


def _v3(name: str, v: object) -> np.ndarray:
    a = np.atleast_1d(np.asarray(v, dtype=float))
    if a.size == 1:
        a = np.full(3, float(a[0]))
    if a.shape != (3,) or np.any(~np.isfinite(a)) or np.any(a <= 0):
        raise ParameterError(f"{name} must be 3 positive numbers, got {a}")
    return a


def passive_gains(
    params: VesselParams,
    *,
    omega_0: object | None = None,
    lambda_: object | None = None,
    zeta_n: object | None = None,
    omega_c_ratio: float | None = None,
    velocity_ratio: float | None = None,
    bias_ratio: float | None = None,
    T_bias: float | None = None,
) -> PassiveGains:
    """Gains from the handbook's tuning rules; unset options come from the data files.

    Raises
    ------
    ParameterError
        The tuning violates ``zeta_n > lambda``, ``omega_c > omega_0`` or
        ``1/T < K3/K4 < omega_0``.
    """
    cfg = load_config(params.name)["passive"]
    w0 = _v3("omega_0", cfg["omega_0"] if omega_0 is None else omega_0)
    lam = _v3("lambda_", cfg["lambda"] if lambda_ is None else lambda_)
    zeta = _v3("zeta_n", cfg["zeta_n"] if zeta_n is None else zeta_n)
    rc = check_positive(
        "omega_c_ratio", cfg["omega_c_ratio"] if omega_c_ratio is None else omega_c_ratio
    )
    rv = check_positive(
        "velocity_ratio", cfg["velocity_ratio"] if velocity_ratio is None else velocity_ratio
    )
    rb = check_positive("bias_ratio", cfg["bias_ratio"] if bias_ratio is None else bias_ratio)
    T = check_positive("T_bias", cfg["T_bias"] if T_bias is None else T_bias)
    if np.any(zeta <= lam):
        raise ParameterError(f"passivity needs zeta_n > lambda, got zeta_n={zeta}, lambda={lam}")
    if rc <= 1.0:
        raise ParameterError(f"passivity needs omega_c > omega_0 (omega_c_ratio > 1), got {rc}")
    if rb >= 1.0 or 1.0 / T >= rb * float(np.min(w0)):
        raise ParameterError(
            f"tuning rule 1/T << K3/K4 < omega_0 violated: K3/K4 = {rb} omega_0, T = {T} s"
        )
    wc = rc * w0
    M, D = params.matrices_3dof()
    K1 = np.vstack([np.diag(-2.0 * (zeta - lam) * wc / w0), np.diag(2.0 * w0 * (zeta - lam))])
    K4 = np.diag(np.diag(M) * wc * rv * w0)
    K3 = K4 @ np.diag(rb * w0)
    return PassiveGains(
        omega_0=w0, lambda_=lam, K1=K1, K2=np.diag(wc), K3=K3, K4=K4, T=np.full(3, T), M=M, D=D
    )


def passive_observer(
    params: VesselParams, *, dt: float = 0.02, gains: PassiveGains | None = None
) -> ca.Function:
    """Build ``<name>_3dof_passive_observer`` (see the module docstring for the ports).

    Parameters
    ----------
    params : VesselParams
    dt : float
        Step [s] (RK4, zero-order hold on ``y``, ``tau``).
    gains : PassiveGains, optional
        Default `passive_gains(params)`: the tuning at its ``omega_0``, rescaled at run time
        to the input ``omega_wave`` (module docstring).

    Examples
    --------
    >>> from gnc.models import fleet
    >>> f = passive_observer(fleet.load("voyager"))
    >>> f.name_in(), f.name_out()[:2]
    (['x', 'y', 'tau', 'valid', 'omega_wave'], ['x_next', 'eta_hat'])
    """
    dt = check_positive("dt", dt)
    g = passive_gains(params) if gains is None else gains
    if not isinstance(g, PassiveGains):
        raise ArgumentError("gains must be a PassiveGains")
    w_max = 1.0 / (1.1 * dt)
    if np.max(g.omega_0) > w_max:
        raise ArgumentError(f"dt = {dt} s is too long for omega_0 = {np.max(g.omega_0)} rad/s")
    x = ca.SX.sym("x", 15)
    y = ca.SX.sym("y", 3)
    tau = ca.SX.sym("tau", 3)
    valid = ca.SX.sym("valid")
    omega_wave = ca.SX.sym("omega_wave")
    on = valid > 0.5
    waves = omega_wave > 0.0
    R = Rz(ca.if_else(on, y[2], x[8]))  # measured heading; estimate when dead reckoning
    # the tuning rescaled to the sea's peak frequency (degrees of homogeneity: module doc)
    w0_nom = ca.DM(g.omega_0)
    w0 = ca.if_else(waves, ca.fmin(omega_wave, w_max) * ca.DM.ones(3), w0_nom)
    sc = w0 / w0_nom
    lam = ca.DM(g.lambda_)
    K1 = ca.vertcat(ca.diag(ca.DM(np.diag(g.K1[0:3]))), ca.diag(ca.DM(np.diag(g.K1[3:6])) * sc))
    K1 = ca.if_else(waves, K1, ca.SX.zeros(6, 3))
    K2 = ca.diag(ca.DM(np.diag(g.K2)) * sc)
    K3 = ca.diag(ca.DM(np.diag(g.K3)) * sc**3)
    K4 = ca.diag(ca.DM(np.diag(g.K4)) * sc**2)
    Aw = ca.blockcat([[ca.SX.zeros(3, 3), ca.SX.eye(3)], [-ca.diag(w0**2), -ca.diag(2 * lam * w0)]])
    Tinv = ca.DM(1.0 / g.T)
    model = VesselModel(params, dof=3)
    no_current = ca.DM.zeros(model.ncurrent)

    def f(s: ca.SX) -> ca.SX:
        xi, eta, nu, b = s[0:6], s[6:9], s[9:12], s[12:15]
        y_hat = eta + xi[3:6]
        e = y - y_hat
        e[2] = ssa(e[2])
        e = ca.if_else(on, e, ca.SX.zeros(3))
        xi_dot = Aw @ xi + K1 @ e
        eta_dot = R @ nu + K2 @ e
        b_dot = -Tinv * b + K3 @ e
        load = tau + R.T @ b + R.T @ (K4 @ e)
        nu_dot = model.dynamics(ca.vertcat(eta, nu), load, no_current)[3:6]
        return ca.vertcat(xi_dot, eta_dot, nu_dot, b_dot)

    # calm water: the wave state is held at zero (a sea that ends leaves no ringing behind)
    x_in = ca.vertcat(ca.if_else(waves, x[0:6], ca.SX.zeros(6)), x[6:15])
    xn = rk4_stage(f, x_in, (), dt)
    return ca.Function(
        f"{params.name}_3dof_passive_observer",
        [x, y, tau, valid, omega_wave],
        [xn, xn[6:9], xn[9:12], xn[12:15], xn[3:6]],
        ["x", "y", "tau", "valid", "omega_wave"],
        ["x_next", "eta_hat", "nu_hat", "b_hat", "eta_w_hat"],
    )
