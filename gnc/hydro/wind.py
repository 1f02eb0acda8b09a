"""Wind load on the hull above water, constant-coefficient model (NumPy or CasADi).

Fossen (2021), "Handbook of Marine Craft Hydrodynamics and Motion Control", sec. 10.1: with
the wind blowing towards the NED direction ``beta_w`` at speed ``V_w``, the wind velocity in
the body frame and the relative velocity of the air are::

    u_w = V_w cos(beta_w - psi),   v_w = V_w sin(beta_w - psi)
    u_rw = u - u_w,   v_rw = v - v_w,   V_rw^2 = u_rw^2 + v_rw^2,   gamma_rw = -atan2(v_rw, u_rw)

and the load in body FRD [N, N, N m] (``q = rho_a V_rw^2 / 2``)::

    X = -q c_x cos(gamma_rw) A_F,  Y = q c_y sin(gamma_rw) A_L,  N = q c_n sin(2 gamma_rw) A_L L_oa

``gamma_rw = 0`` is a head wind (X < 0, pushing aft), ``pi / 2`` a wind from port (Y > 0,
pushing to starboard). ``A_F``, ``A_L`` [m^2] are the frontal and lateral projected areas above
water, ``L_oa`` [m] the length overall, ``c_x, c_y, c_n`` the coefficients (Fossen gives
``c_x`` 0.5-0.9, ``c_y`` 0.7-0.95, ``c_n`` 0.05-0.2 for ships). The plant takes the wind as
``[V_w, beta_w, k_x, k_y, k_n]`` (`WindState.vector`), ``k_x = rho_a c_x A_F / 2``, ``k_y =
rho_a c_y A_L / 2``, ``k_n = rho_a c_n A_L L_oa / 2``, so one library serves every wind.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from gnc.errors import ArgumentError, check_positive

__all__ = ["WIND_SIZE", "WindState", "wind_load"]

#: Entries of the plant's wind vector ``[V_w, beta_w, k_x, k_y, k_n]``.
WIND_SIZE = 5


@dataclass(frozen=True)
class WindState:
    """A steady wind and the hull's constant wind coefficients (a scenario's ``[wind]`` table).

    Parameters
    ----------
    speed : float
        Wind speed ``V_w`` [m/s], >= 0.
    direction : float
        NED direction the wind blows towards ``beta_w`` [rad] (as the waves' direction).
    A_F, A_L : float
        Frontal and lateral projected areas above water [m^2].
    L_oa : float
        Length overall [m].
    c_x, c_y, c_n : float
        Wind coefficients (module docstring).
    rho_a : float
        Air density [kg/m^3].
    """

    speed: float
    direction: float
    A_F: float
    A_L: float
    L_oa: float
    c_x: float = 0.7
    c_y: float = 0.8
    c_n: float = 0.1
    rho_a: float = 1.225

    def __post_init__(self) -> None:
        sets = object.__setattr__
        for name in ("speed", "direction", "c_x", "c_y", "c_n"):
            v = float(getattr(self, name))
            if not math.isfinite(v):
                raise ArgumentError(f"wind.{name} must be finite, got {getattr(self, name)!r}")
            sets(self, name, v)
        check_positive("wind.speed", self.speed, strict=False)
        for name in ("A_F", "A_L", "L_oa", "rho_a"):
            sets(self, name, check_positive(f"wind.{name}", float(getattr(self, name))))

    def vector(self) -> np.ndarray:
        """``[V_w, beta_w, k_x, k_y, k_n]`` of the plant (module docstring)."""
        h = 0.5 * self.rho_a
        return np.array([self.speed, self.direction, h * self.c_x * self.A_F,
                         h * self.c_y * self.A_L, h * self.c_n * self.A_L * self.L_oa])  # fmt: skip


def wind_load(wind: Any, psi: Any, u: Any, v: Any) -> tuple[Any, Any, Any]:
    """``(X, Y, N)`` [N, N, N m], body FRD, of the wind vector ``[V_w, beta_w, k_x, k_y, k_n]``.

    ``psi`` [rad] the heading, ``u``, ``v`` [m/s] the body velocity; NumPy numbers or CasADi
    expressions alike (the compiled hifi plant calls it symbolically).
    """
    if isinstance(wind, np.ndarray) or isinstance(psi, (float, int, np.floating)):
        cos, sin, atan2 = np.cos, np.sin, np.arctan2
    else:
        import casadi as ca

        cos, sin, atan2 = ca.cos, ca.sin, ca.atan2
    V, beta, kx, ky, kn = (wind[i] for i in range(WIND_SIZE))
    u_rw = u - V * cos(beta - psi)
    v_rw = v - V * sin(beta - psi)
    q = u_rw**2 + v_rw**2
    gamma = -atan2(v_rw, u_rw)
    return -q * kx * cos(gamma), q * ky * sin(gamma), q * kn * sin(2.0 * gamma)
