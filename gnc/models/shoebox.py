"""The testbed's low-fidelity "shoebox" vessel: a uniform rectangular prism of L, B, T.

Rigid body: ``m = rho L B T`` unless the measured mass is given; ``I_x = m (B^2 + T^2)/12``,
``I_y = m (L^2 + T^2)/12``, ``I_z = m (L^2 + B^2)/12`` about the CG. Added mass and linear
damping are diagonal, per-DOF fractions of the rigid-body terms. Hydrostatics of a box:
``Z_z = rho g L B``, ``KB = T/2``, ``BM_T = B^2/(12 T)``, ``BM_L = L^2/(12 T)``,
``GM = KB + BM - KG`` with ``KG = KB`` unless given.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from gnc.errors import ParameterError
from gnc.models.params import Restoring, RigidBody, Thruster, VesselParams

__all__ = ["DEFAULT_ADDED_MASS_FRACTIONS", "DEFAULT_DAMPING_RATES", "shoebox"]

#: Added mass as a fraction of the rigid-body term, per DOF (surge, sway, heave, roll, pitch,
#: yaw): the testbed paper's typical 20 % surge, 100 % sway and roll; shoeboxpy's heave, pitch
#: and yaw (1.0, 0.1, 0.1).
DEFAULT_ADDED_MASS_FRACTIONS = (0.2, 1.0, 1.0, 1.0, 0.1, 0.1)
#: Linear damping as a rate [1/s] times the rigid-body term, per DOF.
DEFAULT_DAMPING_RATES = (0.25, 0.25, 0.25, 0.25, 0.25, 0.25)


def _six(name: str, values: Sequence[float]) -> np.ndarray:
    arr = np.asarray(values, dtype=float)
    if arr.shape != (6,) or not np.all(np.isfinite(arr)) or np.any(arr < 0.0):
        raise ParameterError(f"{name} must be 6 non-negative numbers, got {values!r}")
    return arr


def shoebox(
    name: str,
    L: float,
    B: float,
    T: float,
    *,
    mass: float | None = None,
    display_name: str | None = None,
    rho: float = 1000.0,
    g: float = 9.81,
    added_mass_fractions: Sequence[float] = DEFAULT_ADDED_MASS_FRACTIONS,
    damping_rates: Sequence[float] = DEFAULT_DAMPING_RATES,
    r_g: Sequence[float] = (0.0, 0.0, 0.0),
    KG: float | None = None,
    Z_z: float | None = None,
    GM_T: float | None = None,
    GM_L: float | None = None,
    M_A: np.ndarray | None = None,
    D: np.ndarray | None = None,
    D_quad: Sequence[float] = (0.0,) * 6,
    thrusters: Sequence[Thruster] = (),
    source: str = "",
) -> VesselParams:
    """Build the parameters of a shoebox vessel; every coefficient can be overridden.

    Parameters
    ----------
    name : str
        ASCII identifier (names the generated functions).
    L, B, T : float
        Length, beam, draught [m]; positive.
    mass : float, optional
        Measured mass [kg]; default ``rho L B T``.
    display_name : str, optional
        Human-readable name; default ``name``.
    rho, g : float
        Water density [kg/m^3], gravity [m/s^2].
    added_mass_fractions : sequence of 6 float
        ``M_A = diag(a_i * M_RB,ii)``.
    damping_rates : sequence of 6 float
        ``D = diag(b_i * M_RB,ii)``, ``b_i`` in [1/s].
    r_g : sequence of 3 float
        CG relative to CO, body frame [m].
    KG : float, optional
        Height of the CG above the keel [m]; default ``KB = T/2``.
    Z_z, GM_T, GM_L : float, optional
        Override the box hydrostatics [N/m, m, m].
    M_A, D : array_like (6, 6), optional
        Override the added-mass or damping matrix entirely.
    D_quad : sequence of 6 float
        Quadratic damping coefficients [N s^2/m^2, N m s^2/rad^2].
    thrusters : sequence of Thruster
        Actuator layout.
    source : str
        Provenance of the numbers.

    Returns
    -------
    VesselParams

    Examples
    --------
    >>> p = shoebox("box", 1.0, 0.3, 0.1)
    >>> round(p.m, 6), round(p.restoring.GM_T, 6)
    (30.0, 0.075)
    """
    for label, v in (("L", L), ("B", B), ("T", T), ("rho", rho)):
        if not np.isfinite(v) or v <= 0.0:
            raise ParameterError(f"{name}: {label} must be positive, got {v!r}")
    m = rho * L * B * T if mass is None else float(mass)
    if not np.isfinite(m) or m <= 0.0:
        raise ParameterError(f"{name}: mass must be positive, got {mass!r}")
    I_g = np.diag([m * (B**2 + T**2) / 12.0, m * (L**2 + T**2) / 12.0, m * (L**2 + B**2) / 12.0])
    rigid = RigidBody(m=m, r_g=np.asarray(r_g, dtype=float), I_g=I_g)
    rb_diag = np.array([m, m, m, I_g[0, 0], I_g[1, 1], I_g[2, 2]])
    if M_A is None:
        M_A = np.diag(_six("added_mass_fractions", added_mass_fractions) * rb_diag)
    if D is None:
        D = np.diag(_six("damping_rates", damping_rates) * rb_diag)
    KB = T / 2.0
    KG = KB if KG is None else float(KG)
    restoring = Restoring(
        Z_z=rho * g * L * B if Z_z is None else Z_z,
        GM_T=KB + B**2 / (12.0 * T) - KG if GM_T is None else GM_T,
        GM_L=KB + L**2 / (12.0 * T) - KG if GM_L is None else GM_L,
    )
    return VesselParams(
        name=name,
        display_name=display_name or name,
        L=L,
        B=B,
        T=T,
        rigid_body=rigid,
        M_A=M_A,
        D=D,
        D_quad=np.asarray(D_quad, dtype=float),
        restoring=restoring,
        thrusters=tuple(thrusters),
        rho=rho,
        g=g,
        source=source,
    )
