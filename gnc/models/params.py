"""Frozen parameter dataclasses of a vessel: rigid body, hydrodynamics, restoring, thrusters.

All quantities are SI and expressed in the body frame (x forward, y starboard, z down) about
the body-fixed origin CO, following Fossen (2021). Matrices keep the handbook's names.
Every dataclass validates itself once, in ``__post_init__``; a bad value raises
`gnc.errors.ParameterError` naming the field and the value.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from gnc.errors import ParameterError, check_choice
from gnc.models.actuators import ActuatorDynamics

__all__ = [
    "DOF3_INDEX",
    "STATE3_INDEX",
    "Restoring",
    "RigidBody",
    "Thruster",
    "ThrusterKind",
    "VesselParams",
    "dof_index",
    "skew",
]

#: Indices of surge, sway and yaw in the 6 DOF ordering ``[u, v, w, p, q, r]``.
DOF3_INDEX = (0, 1, 5)

#: Indices of the 3 DOF state ``[x, y, psi, u, v, r]`` inside the 6 DOF state
#: ``[x, y, z, phi, theta, psi, u, v, w, p, q, r]``: ``(0, 1, 5, 6, 7, 11)``.
STATE3_INDEX = DOF3_INDEX + tuple(6 + i for i in DOF3_INDEX)


def dof_index(dof: int) -> list[int]:
    """Indices of a DOF set in the 6 DOF ordering ``[u, v, w, p, q, r]``.

    Parameters
    ----------
    dof : {3, 6}

    Returns
    -------
    list of int
        ``[0, ..., 5]`` for 6 DOF, `DOF3_INDEX` (surge, sway, yaw) for 3 DOF.

    Raises
    ------
    ArgumentError
        ``dof`` is not 3 or 6.
    """
    check_choice("dof", dof, (3, 6))
    return list(range(6)) if dof == 6 else list(DOF3_INDEX)


ThrusterKind = Literal["fixed", "azimuth", "vectored"]
THRUSTER_KINDS: tuple[str, ...] = ("fixed", "azimuth", "vectored")


def skew(a: np.ndarray) -> np.ndarray:
    """Numeric skew-symmetric matrix ``S(a)`` with ``S(a) b = a x b``."""
    a = np.asarray(a, dtype=float)
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


def _frozen_array(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ParameterError(f"{name} must be numeric, got {value!r}") from exc
    if arr.shape != shape:
        raise ParameterError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(f"{name} must be finite, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _require_spd(name: str, A: np.ndarray) -> None:
    if not np.allclose(A, A.T, rtol=0.0, atol=1e-9 * max(1.0, np.abs(A).max())):
        raise ParameterError(f"{name} must be symmetric, got asymmetry {np.abs(A - A.T).max():.3g}")
    eig = np.linalg.eigvalsh(0.5 * (A + A.T))
    if eig.min() <= 0.0:
        raise ParameterError(
            f"{name} must be positive definite, got smallest eigenvalue {eig.min():.6g}"
        )


def _require_psd(name: str, A: np.ndarray) -> None:
    sym = 0.5 * (A + A.T)
    eig = np.linalg.eigvalsh(sym)
    if eig.min() < -1e-12 * max(1.0, np.abs(A).max()):
        raise ParameterError(
            f"{name} must be positive semidefinite (its symmetric part), got smallest eigenvalue "
            f"{eig.min():.6g}"
        )


@dataclass(frozen=True)
class RigidBody:
    """Rigid-body mass properties.

    Parameters
    ----------
    m : float
        Mass [kg].
    r_g : array_like, shape (3,)
        Centre of gravity in the body frame, relative to CO [m].
    I_g : array_like, shape (3, 3)
        Inertia dyadic about the CG, body axes [kg m^2]; symmetric positive definite.
    """

    m: float
    r_g: np.ndarray
    I_g: np.ndarray

    def __post_init__(self) -> None:
        if not np.isfinite(self.m) or self.m <= 0.0:
            raise ParameterError(f"rigid_body.m must be a positive mass in kg, got {self.m!r}")
        object.__setattr__(self, "m", float(self.m))
        object.__setattr__(self, "r_g", _frozen_array("rigid_body.r_g", self.r_g, (3,)))
        I_g = _frozen_array("rigid_body.I_g", self.I_g, (3, 3))
        _require_spd("rigid_body.I_g", I_g)
        object.__setattr__(self, "I_g", I_g)

    @property
    def M_RB(self) -> np.ndarray:
        """Rigid-body mass matrix about CO, shape (6, 6) (Fossen 2021, eq. 3.44)."""
        S = skew(self.r_g)
        I_b = self.I_g - self.m * S @ S
        return np.block([[self.m * np.eye(3), -self.m * S], [self.m * S, I_b]])


@dataclass(frozen=True)
class Restoring:
    """Linear hydrostatic restoring coefficients (small-angle theory, Fossen 2021, sec. 4.2).

    Parameters
    ----------
    Z_z : float
        Heave stiffness ``rho g A_wp`` [N/m].
    GM_T : float
        Transverse metacentric height [m]; roll stiffness ``K_phi = m g GM_T`` [N m/rad].
    GM_L : float
        Longitudinal metacentric height [m]; pitch stiffness ``M_theta = m g GM_L``.
    """

    Z_z: float = 0.0
    GM_T: float = 0.0
    GM_L: float = 0.0

    def __post_init__(self) -> None:
        for name in ("Z_z", "GM_T", "GM_L"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0.0:
                raise ParameterError(f"restoring.{name} must be a non-negative number, got {v!r}")
            object.__setattr__(self, name, float(v))


@dataclass(frozen=True)
class Thruster:
    """One actuator of the vessel, as laid out in the body frame.

    Limits are normalised commands in ``[-1, 1]`` (the lab's convention) times
    ``max_force_N``, the force [N] at command 1.

    Parameters
    ----------
    name : str
        Unique name within the vessel (ASCII identifier), e.g. ``"tunnel"``.
    kind : {'fixed', 'azimuth', 'vectored'}
        ``fixed``: one force along ``direction`` (tunnel or fixed propeller), limits
        ``[command_min, command_max] * max_force_N``. ``azimuth``: a planar force (Fx, Fy)
        of magnitude at most ``command_max * max_force_N`` (the extended thrust formulation).
        ``vectored``: a planar force with box limits ``|Fx|, |Fy| <= command_max * max_force_N``
        (Voith-Schneider propeller).
    position : array_like, shape (3,)
        Point of attack in the body frame [m].
    direction : array_like, shape (3,)
        Unit force direction of a fixed thruster in the body frame (ignored otherwise).
    max_force_N : float
        Force at normalised command 1 [N] (1.0 until bollard-pull data exist).
    command_min, command_max : float
        Normalised command limits; ``command_min`` applies to fixed thrusters only
        (``0`` makes a forward-only propeller).
    rate_limit_N_s : float or None
        Maximum rate of change of the force (each component) [N/s]; ``None``: unlimited.
    slew_rate_rad_s : float or None
        Maximum azimuth angle rate [rad/s]; azimuths only.
    forbidden_sectors_rad : tuple of (float, float)
        Azimuth angle sectors ``(start, end)`` [rad] in which the thruster must not point.
    assumption : str
        Free text; non-empty where the layout is an assumption rather than a measurement.
    actuator : ActuatorDynamics or mapping
        The actuator chain's dynamics as the plant of a verification run integrates them
        (`gnc.models.actuators`; ideal by default). The azimuth servo's slew rate is
        ``slew_rate_rad_s`` above, the one value both the allocators and the plant use.
    """

    name: str
    kind: ThrusterKind
    position: np.ndarray
    direction: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    max_force_N: float = 1.0
    command_min: float = -1.0
    command_max: float = 1.0
    rate_limit_N_s: float | None = None
    slew_rate_rad_s: float | None = None
    forbidden_sectors_rad: tuple[tuple[float, float], ...] = ()
    assumption: str = ""
    actuator: ActuatorDynamics = field(default_factory=ActuatorDynamics)

    def __post_init__(self) -> None:
        if (
            not isinstance(self.name, str)
            or not self.name.isidentifier()
            or not self.name.isascii()
        ):
            raise ParameterError(f"thruster.name must be an ASCII identifier, got {self.name!r}")
        if self.kind not in THRUSTER_KINDS:
            raise ParameterError(
                f"thruster {self.name}: kind must be one of "
                f"{', '.join(map(repr, THRUSTER_KINDS))}, "
                f"got {self.kind!r}"
            )
        object.__setattr__(
            self, "position", _frozen_array(f"thruster {self.name}: position", self.position, (3,))
        )
        d = _frozen_array(f"thruster {self.name}: direction", self.direction, (3,))
        if abs(np.linalg.norm(d) - 1.0) > 1e-9:
            raise ParameterError(
                f"thruster {self.name}: direction must be a unit vector, got {d.tolist()}"
            )
        object.__setattr__(self, "direction", d)
        if not np.isfinite(self.max_force_N) or self.max_force_N <= 0.0:
            raise ParameterError(
                f"thruster {self.name}: max_force_N must be positive, got {self.max_force_N!r}"
            )
        if not (-1.0 <= self.command_min < self.command_max <= 1.0):
            raise ParameterError(
                f"thruster {self.name}: need -1 <= command_min < command_max <= 1, got "
                f"command_min={self.command_min!r}, command_max={self.command_max!r}"
            )
        if self.kind != "fixed" and self.command_min != -1.0:
            raise ParameterError(
                f"thruster {self.name}: command_min applies to fixed thrusters only"
            )
        for attr in ("rate_limit_N_s", "slew_rate_rad_s"):
            v = getattr(self, attr)
            if v is not None and (not np.isfinite(v) or v <= 0.0):
                raise ParameterError(
                    f"thruster {self.name}: {attr} must be positive or None, got {v!r}"
                )
        if self.slew_rate_rad_s is not None and self.kind != "azimuth":
            raise ParameterError(f"thruster {self.name}: slew_rate_rad_s applies to azimuths only")
        sectors = tuple((float(a), float(b)) for a, b in self.forbidden_sectors_rad)
        if sectors and self.kind != "azimuth":
            raise ParameterError(f"thruster {self.name}: forbidden sectors apply to azimuths only")
        object.__setattr__(self, "forbidden_sectors_rad", sectors)
        act = ActuatorDynamics.from_dict(self.actuator, owner=f"thruster {self.name}: actuator")
        if act.servo_range_rad is not None and self.kind != "azimuth":
            raise ParameterError(f"thruster {self.name}: servo_range_rad applies to azimuths only")
        object.__setattr__(self, "actuator", act)

    @property
    def n_forces(self) -> int:
        """Number of force components this actuator contributes (1 fixed, 2 planar)."""
        return 1 if self.kind == "fixed" else 2

    @property
    def force_min_N(self) -> float:
        """Lower force limit [N] of a fixed thruster (or of each vectored component)."""
        return (self.command_min if self.kind == "fixed" else -self.command_max) * self.max_force_N

    @property
    def force_max_N(self) -> float:
        """Upper force limit [N]: fixed force, azimuth magnitude or vectored component."""
        return self.command_max * self.max_force_N


@dataclass(frozen=True)
class VesselParams:
    """Everything numeric about one vessel: the input of `gnc.models.VesselModel`.

    Parameters
    ----------
    name : str
        Short ASCII identifier used to name generated functions (``voyager``).
    display_name : str
        Human name (``C/S Voyager``).
    L, B, T : float
        Length, beam and draught [m].
    rigid_body : RigidBody
        Mass, CG and inertia.
    M_A : array_like, shape (6, 6)
        Added-mass matrix [kg, kg m, kg m^2]; symmetric positive semidefinite.
    D : array_like, shape (6, 6)
        Linear damping matrix [N s/m, N m s/rad]; positive semidefinite (symmetric part).
    D_quad : array_like, shape (6,)
        Quadratic damping coefficients: ``D_n(nu_r) = diag(D_quad * |nu_r|)`` [N s^2/m^2].
    restoring : Restoring
        Hydrostatic restoring coefficients.
    thrusters : tuple of Thruster
        Actuator layout.
    rho : float
        Water density [kg/m^3].
    g : float
        Gravitational acceleration [m/s^2].
    source : str
        Where the numbers come from (free text).
    """

    name: str
    display_name: str
    L: float
    B: float
    T: float
    rigid_body: RigidBody
    M_A: np.ndarray
    D: np.ndarray
    D_quad: np.ndarray = field(default_factory=lambda: np.zeros(6))
    restoring: Restoring = field(default_factory=Restoring)
    thrusters: tuple[Thruster, ...] = ()
    rho: float = 1000.0
    g: float = 9.81
    source: str = ""

    def __post_init__(self) -> None:
        if (
            not isinstance(self.name, str)
            or not self.name.isidentifier()
            or not self.name.isascii()
        ):
            raise ParameterError(f"name must be an ASCII identifier, got {self.name!r}")
        for attr in ("L", "B", "T", "rho", "g"):
            v = getattr(self, attr)
            if not isinstance(v, (int, float)) or not np.isfinite(v) or v <= 0.0:
                raise ParameterError(f"{self.name}: {attr} must be positive, got {v!r}")
            object.__setattr__(self, attr, float(v))
        M_A = _frozen_array(f"{self.name}: M_A", self.M_A, (6, 6))
        D = _frozen_array(f"{self.name}: D", self.D, (6, 6))
        D_quad = _frozen_array(f"{self.name}: D_quad", self.D_quad, (6,))
        if np.any(D_quad < 0.0):
            raise ParameterError(f"{self.name}: D_quad must be non-negative, got {D_quad.tolist()}")
        _require_psd(f"{self.name}: M_A", 0.5 * (M_A + M_A.T))
        if not np.allclose(M_A, M_A.T, atol=1e-9 * max(1.0, np.abs(M_A).max())):
            raise ParameterError(f"{self.name}: M_A must be symmetric")
        _require_psd(f"{self.name}: D", D)
        object.__setattr__(self, "M_A", M_A)
        object.__setattr__(self, "D", D)
        object.__setattr__(self, "D_quad", D_quad)
        _require_spd(f"{self.name}: M = M_RB + M_A", self.rigid_body.M_RB + M_A)
        thrusters = tuple(self.thrusters)
        names = [t.name for t in thrusters]
        if len(set(names)) != len(names):
            raise ParameterError(f"{self.name}: thruster names must be unique, got {names}")
        object.__setattr__(self, "thrusters", thrusters)

    @property
    def m(self) -> float:
        """Mass [kg]."""
        return self.rigid_body.m

    @property
    def M_RB(self) -> np.ndarray:
        """Rigid-body mass matrix, shape (6, 6)."""
        return self.rigid_body.M_RB

    @property
    def M(self) -> np.ndarray:
        """System inertia matrix ``M = M_RB + M_A``, shape (6, 6)."""
        return self.rigid_body.M_RB + self.M_A

    @property
    def G(self) -> np.ndarray:
        """Linear restoring matrix ``G = diag(0, 0, Z_z, m g GM_T, m g GM_L, 0)``, shape (6, 6)."""
        r = self.restoring
        mg = self.m * self.g
        return np.diag([0.0, 0.0, r.Z_z, mg * r.GM_T, mg * r.GM_L, 0.0])

    def matrices_3dof(self) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(M, D)`` restricted to surge, sway and yaw, each shape (3, 3)."""
        ix = np.ix_(DOF3_INDEX, DOF3_INDEX)
        return self.M[ix].copy(), self.D[ix].copy()

    def thruster(self, name: str) -> Thruster:
        """Return the thruster called ``name`` (error lists the known names)."""
        for t in self.thrusters:
            if t.name == name:
                return t
        known = ", ".join(t.name for t in self.thrusters)
        raise ParameterError(f"{self.name} has no thruster {name!r}; known: {known}")

    def fingerprint(self) -> dict:
        """A JSON-serialisable dict of every number, for content hashes and manifests."""

        def conv(v: object) -> object:
            if isinstance(v, np.ndarray):
                return v.tolist()
            if isinstance(v, tuple):
                return [conv(x) for x in v]
            if hasattr(v, "__dataclass_fields__"):
                return {k: conv(getattr(v, k)) for k in v.__dataclass_fields__}
            return v

        return conv(self)  # type: ignore[return-value]
