"""The plant of a verification run: which tier, how its hull differs, what its actuators do.

Two tiers (DESIGN: "The plant is a tier behind one interface"):

- ``ideal``: the controllers' own model with instantaneous actuators (the bundle's
  ``<tick>_period_<n>dof``); today's behaviour, for equivalence tests.
- ``basin``: the 6 DOF plant with actuator states (servo slew and range, thrust lag and rate
  limits, deadband, PWM quantisation: `gnc.models.actuators`) and a hull that may differ from
  the controllers' (`HullMismatch`), through the bundle's ``<tick>_period_basin`` and its
  ``p_plant`` input (`gnc.plant`): no recompilation per scenario.
- ``hifi``: the basin plant plus waves and fluid memory (`gnc.plant_hifi`, the bundle's
  ``<tick>_period_hifi``, built with a hydrodynamic database): the hull's added mass is the
  database's ``A_inf``, the sea the scenario's ``sea`` (`gnc.sim.hifi_inputs`).

`plant_vector` packs ``p_plant`` from the nominal `VesselParams` and a `PlantConfig`
(NumPy only). The controllers, the EKF and the feed-forward keep the nominal model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from typing import Literal

import numpy as np

from gnc.allocation.layout import configuration_matrix
from gnc.errors import ArgumentError
from gnc.models.actuators import actuator_parameter_vector
from gnc.models.hull_params import hull_parameter_vector
from gnc.models.params import RigidBody, Thruster, VesselParams

__all__ = [
    "PLANT_KINDS",
    "ActuatorOverride",
    "HullMismatch",
    "PlantConfig",
    "plant_params",
    "plant_vector",
]

PlantKind = Literal["ideal", "basin", "hifi"]
PLANT_KINDS: tuple[str, ...] = ("ideal", "basin", "hifi")


def _finite(owner: str, name: str, value: object, n: int | None = None) -> object:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ArgumentError(f"{owner}.{name} must be numeric, got {value!r}") from None
    if (n is None and arr.ndim != 0) or (n is not None and arr.shape != (n,)):
        want = "a number" if n is None else f"{n} numbers"
        raise ArgumentError(f"{owner}.{name} must be {want}, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ArgumentError(f"{owner}.{name} must be finite, got {value!r}")
    return float(arr) if n is None else tuple(float(v) for v in arr)


@dataclass(frozen=True)
class HullMismatch:
    """How the plant's hull differs from the controllers' nominal model.

    Parameters
    ----------
    mass_scale : float
        Factor on the mass and the inertia dyadic (a heavier or lighter vessel).
    inertia_scale : (float, float, float)
        Further factors on ``I_x, I_y, I_z`` (the shoebox's uniform-box inertia is the largest
        error of a box model; a real hull concentrates its mass).
    added_mass_scale : 6 floats
        Factors on the diagonal of ``M_A`` (surge, sway, heave, roll, pitch, yaw).
    damping_scale : 6 floats
        Factors on the rows of the linear damping ``D``.
    D_quad : 6 floats or None
        The plant's quadratic damping coefficients [N s^2/m^2, N m s^2/rad^2]; ``None``: the
        nominal ones.
    r_g_offset_m : (float, float, float)
        Shift of the centre of gravity in the body frame [m].
    thruster_z_m : float or None
        Depth of every thruster below CO [m, body z down], so thrust excites roll and pitch
        (6 DOF); ``None``: the fleet positions.
    """

    mass_scale: float = 1.0
    inertia_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    added_mass_scale: tuple[float, ...] = (1.0,) * 6
    damping_scale: tuple[float, ...] = (1.0,) * 6
    D_quad: tuple[float, ...] | None = None
    r_g_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    thruster_z_m: float | None = None

    def __post_init__(self) -> None:
        sets, o = object.__setattr__, "plant.hull"
        sets(self, "mass_scale", _finite(o, "mass_scale", self.mass_scale))
        if self.mass_scale <= 0:
            raise ArgumentError(f"{o}.mass_scale must be positive, got {self.mass_scale}")
        for name, n in (
            ("inertia_scale", 3),
            ("added_mass_scale", 6),
            ("damping_scale", 6),
            ("r_g_offset_m", 3),
        ):
            sets(self, name, _finite(o, name, getattr(self, name), n))
        for name in ("inertia_scale", "added_mass_scale", "damping_scale"):
            if min(getattr(self, name)) < 0 or (
                name == "inertia_scale" and min(self.inertia_scale) <= 0
            ):
                raise ArgumentError(f"{o}.{name} must be non-negative (inertia: positive)")
        if self.D_quad is not None:
            sets(self, "D_quad", _finite(o, "D_quad", self.D_quad, 6))
            if min(self.D_quad) < 0:
                raise ArgumentError(f"{o}.D_quad must be non-negative, got {self.D_quad}")
        if self.thruster_z_m is not None:
            sets(self, "thruster_z_m", _finite(o, "thruster_z_m", self.thruster_z_m))


@dataclass(frozen=True)
class ActuatorOverride:
    """Actuator values applied to every thruster of the plant (``None``: the fleet's value).

    ``time_constant_s`` sets both the up and down time constants [s]; ``slew_rate_rad_s`` the
    azimuth servo slew [rad/s] (the plant's only: the allocators keep the fleet's value).
    """

    time_constant_s: float | None = None
    slew_rate_rad_s: float | None = None
    deadband_N: float | None = None
    quantise: bool | None = None

    def __post_init__(self) -> None:
        for name in ("time_constant_s", "slew_rate_rad_s", "deadband_N"):
            v = getattr(self, name)
            if v is not None:
                v = _finite("plant.actuators", name, v)
                if v < 0 or (name == "slew_rate_rad_s" and v == 0):
                    raise ArgumentError(f"plant.actuators.{name} must be positive, got {v}")
                object.__setattr__(self, name, v)
        if self.quantise is not None and not isinstance(self.quantise, bool):
            raise ArgumentError(
                f"plant.actuators.quantise must be true or false, got {self.quantise!r}"
            )

    def apply(self, t: Thruster) -> Thruster:
        """The thruster with these values in place of the fleet's."""
        a = t.actuator
        changes: dict[str, object] = {}
        if self.time_constant_s is not None:
            changes["time_constant_up_s"] = changes["time_constant_down_s"] = self.time_constant_s
        if self.deadband_N is not None:
            changes["deadband_N"] = self.deadband_N
        if self.quantise is False:
            changes["pulse_us"] = None
        act = replace(a, **changes) if changes else a
        slew = t.slew_rate_rad_s
        if self.slew_rate_rad_s is not None and t.kind == "azimuth":
            slew = self.slew_rate_rad_s
        return replace(t, actuator=act, slew_rate_rad_s=slew)


@dataclass(frozen=True)
class PlantConfig:
    """The plant of a scenario.

    Parameters
    ----------
    kind : {'ideal', 'basin', 'hifi'}
    hull : HullMismatch
        Basin and hifi plants only (the ideal plant is the nominal model).
    actuators : ActuatorOverride
        Basin and hifi plants only; defaults keep the fleet file's actuator data.
    hydro : str
        Hifi plant only: the hydrodynamic database, ``"csad"`` (the lab's CSAD data from the
        installed MCSimPython) or a netCDF file (`gnc.hydro.database`); ``""``: the vessel's
        default (`gnc.sim.hifi_inputs.DEFAULT_DATABASES`).
    """

    kind: PlantKind = "ideal"
    hull: HullMismatch = field(default_factory=HullMismatch)
    actuators: ActuatorOverride = field(default_factory=ActuatorOverride)
    hydro: str = ""

    def __post_init__(self) -> None:
        if self.kind not in PLANT_KINDS:
            raise ArgumentError(f"plant.kind must be one of {PLANT_KINDS}, got {self.kind!r}")
        if not isinstance(self.hull, HullMismatch) or not isinstance(
            self.actuators, ActuatorOverride
        ):
            raise ArgumentError("plant.hull and plant.actuators must be their dataclasses")
        if not isinstance(self.hydro, str) or (self.hydro and self.kind != "hifi"):
            raise ArgumentError(
                f"plant.hydro names the database of a 'hifi' plant, got {self.hydro!r} for "
                f"kind {self.kind!r}"
            )
        if self.kind == "ideal" and (
            self.hull != HullMismatch() or self.actuators != ActuatorOverride()
        ):
            raise ArgumentError(
                "an 'ideal' plant is the nominal model: hull and actuator changes need "
                "plant.kind = 'basin'"
            )

    @classmethod
    def from_dict(cls, data: dict) -> PlantConfig:
        """From a scenario's ``[plant]`` table (``kind``, ``[plant.hull]``,
        ``[plant.actuators]``); unknown keys are errors with the nearest valid key."""
        if not isinstance(data, dict):
            raise ArgumentError(f"plant must be a table, got {data!r}")
        data = dict(data)
        _check_keys(cls, data, "plant")
        if "hull" in data:
            data["hull"] = _from_dict(HullMismatch, data["hull"], "plant.hull")
        if "actuators" in data:
            data["actuators"] = _from_dict(ActuatorOverride, data["actuators"], "plant.actuators")
        return cls(**data)


def _check_keys(cls: type, data: object, owner: str) -> None:
    if not isinstance(data, dict):
        raise ArgumentError(f"{owner} must be a table, got {data!r}")
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(data) - known)
    if unknown:
        import difflib

        hint = difflib.get_close_matches(unknown[0], sorted(known), n=1)
        more = f" (did you mean {hint[0]!r}?)" if hint else ""
        raise ArgumentError(f"{owner}: unknown key {unknown[0]!r}{more}; known: {sorted(known)}")


def _from_dict(cls: type, data: dict, owner: str) -> object:
    _check_keys(cls, data, owner)
    args = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    return cls(**args)


def plant_params(nominal: VesselParams, config: PlantConfig) -> VesselParams:
    """The plant's `VesselParams`: the nominal vessel with the configured differences."""
    h = config.hull
    rb = nominal.rigid_body
    I_g = np.asarray(rb.I_g) * h.mass_scale
    s = np.sqrt(np.asarray(h.inertia_scale))
    I_g = I_g * np.outer(s, s)  # diagonal scaled by the factors, products by their means
    rigid = RigidBody(
        m=rb.m * h.mass_scale, r_g=np.asarray(rb.r_g) + np.asarray(h.r_g_offset_m), I_g=I_g
    )
    a = np.sqrt(np.asarray(h.added_mass_scale))
    M_A = np.asarray(nominal.M_A) * np.outer(a, a)
    D = np.asarray(nominal.D) * np.asarray(h.damping_scale)[:, None]
    D_quad = nominal.D_quad if h.D_quad is None else np.asarray(h.D_quad)
    thrusters = []
    for t in nominal.thrusters:
        if h.thruster_z_m is not None:
            pos = np.asarray(t.position, dtype=float).copy()
            pos[2] = h.thruster_z_m
            t = replace(t, position=pos)
        thrusters.append(config.actuators.apply(t))
    return replace(
        nominal, rigid_body=rigid, M_A=M_A, D=D, D_quad=D_quad, thrusters=tuple(thrusters)
    )


def plant_vector(nominal: VesselParams, config: PlantConfig, plant_dt: float) -> np.ndarray:
    """``p_plant`` of the bundle's basin plant (`gnc.plant`) for this configuration.

    Parameters
    ----------
    nominal : VesselParams
        The vessel of the bundle.
    config : PlantConfig
    plant_dt : float
        The bundle's plant step [s].

    Returns
    -------
    numpy.ndarray
        ``[p_hull; vec(B6); p_act]`` of `plant_params` (its own thruster positions).
    """
    if not (math.isfinite(plant_dt) and plant_dt > 0):
        raise ArgumentError(f"plant_dt must be positive, got {plant_dt!r}")
    p = plant_params(nominal, config)
    return np.concatenate(
        [
            hull_parameter_vector(p, 6),
            configuration_matrix(p, 6).reshape(-1, order="F"),
            actuator_parameter_vector(p.thrusters, plant_dt),
        ]
    )
