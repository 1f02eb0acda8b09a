"""The bundle contract: the typed, versioned record a compiled library carries for its users.

`gnc.codegen.build` writes it into ``manifest.json`` (its ``meta`` table) and the run-time
side reads it back as a `Manifest` (``rt.manifest`` of `gnc.rt.runtime.load` and of
`gnc.codegen.casadi_runtime`); nothing on the run-time side walks a dict by string keys. The
record is checked twice with the project's one schema mechanism (`gnc.rt.configfile`): when
a `gnc.codegen.Bundle` is made (a bad bundle fails at build, not on the vessel) and when a
library is loaded (an edited or stale manifest is refused). Standard library and NumPy only.

Units: SI throughout; times [s], forces [N], positions [m] in the body frame (x forward,
y starboard, z down), angles [rad]. A vessel bundle (`gnc.bundles.vessel_bundle`) fills every
vessel field (`VESSEL_FIELDS`); a model export (``gnc codegen``) fills ``vessel``, ``dof``,
``dt`` and ``state_names``; an ad-hoc bundle may carry free data under ``extra`` only.

>>> m = Manifest.from_json({"schema_version": SCHEMA_VERSION, "dt": 0.01, "dof": 3})
>>> m.dt, m.dof, m.vessel
(0.01, 3, None)
>>> Manifest.from_json(m.to_json()) == m
True
"""

from __future__ import annotations

import json
import types
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from typing import Any, Literal, NamedTuple

import numpy as np

from gnc.errors import ArgumentError, CodegenError, ConfigError, DimensionError
from gnc.rt import configfile as cf

__all__ = [
    "SCHEMA_VERSION",
    "VESSEL_FIELDS",
    "EkfRecord",
    "HifiRecord",
    "Manifest",
    "MpcRecord",
    "PlantRecord",
    "Port",
    "StatePort",
    "ThrusterEntry",
    "ThrusterLayout",
    "TickLayout",
]

#: Version of the bundle contract written by the builder and required by the loader. Raise it
#: whenever a field is added, removed or changes meaning (2: the ``mpc`` and ``hifi`` records).
SCHEMA_VERSION = 2

#: Fields every vessel bundle carries (`Manifest.require_vessel`).
VESSEL_FIELDS: tuple[str, ...] = (
    "vessel",
    "display_name",
    "plant_dt",
    "control_dt",
    "layout",
    "B6",
    "ticks",
    "modes",
    "ekf",
    "gains_toml",
    "feedforward",
    "plant",
)

ThrusterKind = Literal["fixed", "azimuth", "vectored"]


def _frozen_array(value: object, name: str, ndim: int) -> np.ndarray:
    a = np.array(value, dtype=float)
    if a.ndim != ndim:
        raise DimensionError(f"{name} must have {ndim} dimensions, got shape {a.shape}")
    a.setflags(write=False)
    return a


def _square(value: object, name: str) -> np.ndarray:
    a = _frozen_array(value, name, 2)
    if a.shape[0] != a.shape[1]:
        raise DimensionError(f"{name} must be square, got {a.shape}")
    return a


class Port(NamedTuple):
    """A named block of a packed vector: ``name`` and ``size`` (entries)."""

    name: str
    size: int


class StatePort(NamedTuple):
    """A state input of a control tick, its ``size`` and the output that feeds it next tick."""

    name: str
    size: int
    source: str


@dataclass(frozen=True)
class ThrusterEntry:
    """One thruster of the layout (`gnc.allocation.layout_meta`).

    Attributes
    ----------
    name, kind : str
        Thruster name and kind (``fixed``: one force along ``direction``; ``azimuth`` /
        ``vectored``: two force entries ``F_x, F_y``).
    index, n_forces : int
        First entry of the thruster in the allocated force vector ``f`` and its entry count.
    position, direction : tuple of float
        Body-frame position [m] and unit force direction (3,) of a fixed thruster.
    max_force_N, force_min_N, force_max_N : float
        Largest force magnitude and the signed range of a fixed thruster [N].
    rate_limit_N_s, slew_rate_rad_s : float or None
        Force rate limit [N/s]; servo slew rate of an azimuth [rad/s].
    forbidden_sectors_rad : tuple of (float, float)
        Forbidden azimuth sectors ``(lo, hi)`` [rad].
    """

    name: str
    kind: ThrusterKind
    index: int
    n_forces: int
    position: tuple[float, ...]
    direction: tuple[float, ...]
    max_force_N: float
    force_min_N: float
    force_max_N: float
    rate_limit_N_s: float | None
    slew_rate_rad_s: float | None
    forbidden_sectors_rad: tuple[tuple[float, float], ...] = ()

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", tuple(float(v) for v in self.position))
        object.__setattr__(self, "direction", tuple(float(v) for v in self.direction))
        sectors = tuple((float(a), float(b)) for a, b in self.forbidden_sectors_rad)
        object.__setattr__(self, "forbidden_sectors_rad", sectors)
        want = 1 if self.kind == "fixed" else 2
        if self.n_forces != want:
            raise ArgumentError(
                f"thruster {self.name}: a {self.kind} thruster has {want} force entries, "
                f"got n_forces = {self.n_forces}"
            )


@dataclass(frozen=True, eq=False)
class ThrusterLayout:
    """The thruster layout of a bundle (`gnc.allocation.layout_meta`).

    Attributes
    ----------
    vessel : str
    dof : int
        Rows of ``B`` (3: ``[X, Y, N]``; 6: ``[X, Y, Z, K, M, N]``).
    n_forces : int
        Entries of the allocated force vector ``f`` [N].
    labels : tuple of str
        Name of each entry of ``f``.
    B : numpy.ndarray, shape (dof, n_forces)
        Thrust configuration matrix, ``tau = B f`` (read-only).
    thrusters : tuple of ThrusterEntry
    """

    vessel: str
    dof: int
    n_forces: int
    labels: tuple[str, ...]
    B: np.ndarray
    thrusters: tuple[ThrusterEntry, ...]

    def __post_init__(self) -> None:
        B = _frozen_array(self.B, "layout B", 2)
        object.__setattr__(self, "B", B)
        object.__setattr__(self, "labels", tuple(str(s) for s in self.labels))
        object.__setattr__(self, "thrusters", tuple(self.thrusters))
        if B.shape != (self.dof, self.n_forces) or len(self.labels) != self.n_forces:
            raise DimensionError(
                f"layout of {self.vessel}: B must be ({self.dof}, {self.n_forces}) with "
                f"{self.n_forces} labels, got {B.shape} and {len(self.labels)}"
            )
        if sum(t.n_forces for t in self.thrusters) != self.n_forces:
            raise DimensionError(
                f"layout of {self.vessel}: the thrusters have "
                f"{sum(t.n_forces for t in self.thrusters)} force entries, n_forces = "
                f"{self.n_forces}"
            )

    @property
    def names(self) -> tuple[str, ...]:
        """Thruster names, in layout order."""
        return tuple(t.name for t in self.thrusters)

    @property
    def azimuth_names(self) -> tuple[str, ...]:
        """Names of the azimuth thrusters, in layout order."""
        return tuple(t.name for t in self.thrusters if t.kind == "azimuth")

    @classmethod
    def from_json(cls, data: Mapping[str, Any], *, source: str = "layout") -> ThrusterLayout:
        """From the JSON form (``layout_meta``); one-line `ConfigError` on a bad table."""
        d = cf.validate(dict(data), _LAYOUT, source=source)
        return _layout(d)  # type: ignore[arg-type]

    def to_json(self) -> dict:
        """The JSON form (as `gnc.allocation.layout_meta` writes it)."""
        return {
            "vessel": self.vessel,
            "dof": self.dof,
            "n_forces": self.n_forces,
            "labels": list(self.labels),
            "B": self.B.tolist(),
            "thrusters": [_entry_json(t) for t in self.thrusters],
        }

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ThrusterLayout) and self.to_json() == other.to_json()

    __hash__ = None  # type: ignore[assignment]


@dataclass(frozen=True, eq=False)
class EkfRecord:
    """The EKF noise of the fused tick (3 DOF, no bias).

    Attributes
    ----------
    Q : numpy.ndarray, shape (n, n)
        Process noise covariance per control step.
    R_pose : numpy.ndarray, shape (3, 3)
        Pose measurement covariance [m^2, m^2, rad^2].
    P0 : numpy.ndarray, shape (n, n)
        Initial covariance of ``[eta; nu]``.
    gate_probability : float
        NIS gate probability (1: no gate).
    gate : float or None
        NIS threshold ``chi2.ppf(gate_probability, 3)``; None: no gate.
    """

    Q: np.ndarray
    R_pose: np.ndarray
    P0: np.ndarray
    gate_probability: float
    gate: float | None

    def __post_init__(self) -> None:
        for name in ("Q", "R_pose", "P0"):
            object.__setattr__(self, name, _square(getattr(self, name), f"ekf {name}"))
        if self.Q.shape != self.P0.shape:
            raise DimensionError(f"ekf Q is {self.Q.shape} but P0 is {self.P0.shape}")

    def to_json(self) -> dict:
        """The JSON form."""
        return {
            "Q": self.Q.tolist(),
            "R_pose": self.R_pose.tolist(),
            "P0": self.P0.tolist(),
            "gate_probability": self.gate_probability,
            "gate": self.gate,
        }


@dataclass(frozen=True)
class TickLayout:
    """Port layout of one fused control tick (`gnc.tick.tick_layout`).

    Attributes
    ----------
    state : tuple of StatePort
        State inputs in packing order, each with the output that feeds it next tick.
    ref : tuple of Port
        Reference inputs in packing order (the period's ``ref`` vector).
    row : tuple of Port
        Logged outputs of the period's ``row``, the true state ``x`` (6) first.
    period : Mapping[str, str]
        Simulation period function by plant: ``"6"`` / ``"3"`` (ideal plant of that DOF),
        ``"basin"``, ``"hifi"`` (`gnc.hifi_period`, a bundle built with a database).
    observe : str or None
        The tick's observer step alone (`gnc.tick.observe_function`), if the bundle has it.
    """

    state: tuple[StatePort, ...]
    ref: tuple[Port, ...]
    row: tuple[Port, ...]
    period: Mapping[str, str]
    observe: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "state", tuple(StatePort(*_port_tuple(e, 3)) for e in self.state))
        object.__setattr__(self, "ref", tuple(Port(*_port_tuple(e, 2)) for e in self.ref))
        object.__setattr__(self, "row", tuple(Port(*_port_tuple(e, 2)) for e in self.row))
        object.__setattr__(self, "period", types.MappingProxyType(dict(self.period)))

    @property
    def state_size(self) -> int:
        """Entries of the packed state."""
        return sum(p.size for p in self.state)

    def to_json(self) -> dict:
        """The JSON form."""
        return {
            "state": [list(p) for p in self.state],
            "ref": [list(p) for p in self.ref],
            "row": [list(p) for p in self.row],
            "period": dict(self.period),
            **({} if self.observe is None else {"observe": self.observe}),
        }


@dataclass(frozen=True)
class PlantRecord:
    """The compiled basin plant (`gnc.plant`).

    Attributes
    ----------
    basin_step : str
        Name of its step function.
    actuator_state_size : int
        Entries of the actuator state ``a``.
    p_layout : tuple of Port
        Blocks of the parameter vector ``p_plant``, in order.
    """

    basin_step: str
    actuator_state_size: int
    p_layout: tuple[Port, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "p_layout", tuple(Port(*_port_tuple(e, 2)) for e in self.p_layout))

    def to_json(self) -> dict:
        """The JSON form."""
        return {
            "basin_step": self.basin_step,
            "actuator_state_size": self.actuator_state_size,
            "p_layout": [list(p) for p in self.p_layout],
        }


@dataclass(frozen=True)
class MpcRecord:
    """The model-predictive controller of an MPC bundle (`gnc.bundles.vessel_bundle` with
    ``mpc``; its ticks are ``<vessel>_3dof_tick_<observer>_mpc``, `gnc.tick_mpc`).

    Attributes
    ----------
    function : str
        The compiled MPC, ``<vessel>_3dof_mpc_<variant>`` (`gnc.mpc`).
    variant : {"tau", "thruster"}
        Decision variables: generalised force (then the dynamic allocator) or per-thruster
        forces and servo angles.
    horizon : int
        Stages ``N``.
    dt : float
        Stage length [s] (the control period).
    n_w : int
        Entries of the warm start ``w`` (the tick's state ``w_mpc``).
    config : Mapping[str, object]
        The MPC configuration it was generated from (`gnc.mpc.MpcConfig`, as JSON data).
    """

    function: str
    variant: Literal["tau", "thruster"]
    horizon: int
    dt: float
    n_w: int
    config: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.variant not in ("tau", "thruster"):
            raise ArgumentError(f"mpc variant must be 'tau' or 'thruster', got {self.variant!r}")
        try:
            config = json.loads(json.dumps(_plain(dict(self.config)), allow_nan=False))
        except (TypeError, ValueError) as exc:
            raise ArgumentError(f"mpc config must be JSON data (finite numbers): {exc}") from None
        object.__setattr__(self, "config", _readonly(config))

    def to_json(self) -> dict:
        """The JSON form."""
        return {
            "function": self.function,
            "variant": self.variant,
            "horizon": self.horizon,
            "dt": self.dt,
            "n_w": self.n_w,
            "config": _plain(self.config),
        }


@dataclass(frozen=True, eq=False)
class HifiRecord:
    """The compiled high-fidelity plant (`gnc.plant_hifi`) and the database it was built for.

    Attributes
    ----------
    step : str
        Name of the plant step Function.
    n_r : int
        Fluid-memory states appended to the hull state.
    n_waves : int
        Wave components of the period's ``wave`` input (`gnc.sim.hifi_inputs.wave_vector`).
    heading : tuple of float
        Closed relative-heading grid [rad] of the wave tables.
    drift_dofs : tuple of int
        DOFs with drift coefficients (rows ``12 ..`` of the tables).
    interpolation : {"polar", "complex"}
        Heading interpolation of the force RAOs (`gnc.hydro.loads`).
    A_inf : numpy.ndarray, shape (6, 6)
        Infinite-frequency added mass of the fluid-memory fit [kg, kg m, kg m^2] (the plant's
        ``M_A``).
    C : numpy.ndarray, shape (6, 6)
        Hydrostatic stiffness (its diagonal goes into ``p_hull``, the rest is in the library).
    M_RB : numpy.ndarray or None, shape (6, 6)
        Rigid-body mass of the database's loading condition (None: the fleet vessel's).
    a_inf_source : {"estimated", "database"}
        Where ``A_inf`` came from (`gnc.hydro.fluid_memory`).
    database : str
        The database's vessel and provenance.
    database_sha256 : str
        SHA-256 of the database's arrays (`gnc.sim.hifi_inputs.database_digest`).
    qtf : {"newman", "geometric"}
        Off-diagonal QTF of the slowly varying drift (`gnc.hydro.loads`; written when not
        ``"newman"``).
    """

    step: str
    n_r: int
    n_waves: int
    heading: tuple[float, ...]
    drift_dofs: tuple[int, ...]
    interpolation: Literal["polar", "complex"]
    A_inf: np.ndarray
    C: np.ndarray
    M_RB: np.ndarray | None
    a_inf_source: Literal["estimated", "database"]
    database: str
    database_sha256: str
    qtf: Literal["newman", "geometric"] = "newman"

    def __post_init__(self) -> None:
        object.__setattr__(self, "heading", tuple(float(v) for v in self.heading))
        object.__setattr__(self, "drift_dofs", tuple(int(v) for v in self.drift_dofs))
        for name in ("A_inf", "C", "M_RB"):
            v = getattr(self, name)
            if v is None and name in ("A_inf", "C"):
                raise ArgumentError(f"hifi {name} must be a (6, 6) array")
            if v is not None:
                a = _square(v, f"hifi {name}")
                if a.shape != (6, 6):
                    raise DimensionError(f"hifi {name} must be (6, 6), got {a.shape}")
                object.__setattr__(self, name, a)

    @property
    def rows(self) -> int:
        """``m = 12 + nd``: table rows per component and heading node."""
        return 12 + len(self.drift_dofs)

    @property
    def wave_size(self) -> int:
        """Length of the ``wave`` input: components, tables, and the 5 entries of the wind
        (`gnc.hydro.wind.WIND_SIZE`)."""
        return 5 * self.n_waves + self.rows * self.n_waves * len(self.heading) + 5

    def to_json(self) -> dict:
        """The JSON form."""
        out: dict[str, object] = {
            "step": self.step,
            "n_r": self.n_r,
            "n_waves": self.n_waves,
            "heading": list(self.heading),
            "drift_dofs": list(self.drift_dofs),
            "interpolation": self.interpolation,
            "A_inf": self.A_inf.tolist(),
            "C": self.C.tolist(),
            "a_inf_source": self.a_inf_source,
            "database": self.database,
            "database_sha256": self.database_sha256,
        }
        if self.M_RB is not None:
            out["M_RB"] = self.M_RB.tolist()
        if self.qtf != "newman":
            out["qtf"] = self.qtf
        return out

    def __eq__(self, other: object) -> bool:
        return isinstance(other, HifiRecord) and self.to_json() == other.to_json()

    __hash__ = None  # type: ignore[assignment]


def _port_tuple(entry: object, n: int) -> tuple:
    """``(name, size[, source])`` of a port entry (a list from JSON or a tuple)."""
    e = tuple(entry)  # type: ignore[arg-type]
    if len(e) != n:
        raise ArgumentError(f"port entry {e!r} must have {n} items")
    return (str(e[0]), int(e[1]), *(str(v) for v in e[2:]))


@dataclass(frozen=True, eq=False)
class Manifest:
    """The typed record of a bundle (module docstring); build with `from_json`.

    Attributes
    ----------
    schema_version : int
        `SCHEMA_VERSION` of the gnc that built the bundle.
    vessel, display_name : str or None
        Fleet name (``voyager``) and display name (``C/S Voyager``).
    plant_dt, control_dt : float or None
        Plant RK4 step and control period [s] of a vessel bundle.
    layout : ThrusterLayout or None
        The 3 DOF thruster layout.
    B6 : numpy.ndarray or None, shape (6, n_forces)
        The 6 DOF thrust configuration matrix.
    ticks : Mapping[str, TickLayout]
        Fused control ticks by function name.
    modes : Mapping[str, int]
        Multiplexer mode codes by mode name (`gnc.rt.modes.Mode.codes`).
    ekf : EkfRecord or None
    gains_toml : str or None
        The controller gains, as a gains file (`gnc.design.gains.dumps_gains`).
    gains_file_sha256 : str or None
        SHA-256 of the gains file the gains came from (None: designed defaults).
    feedforward : bool or None
        DP PID with reference feed-forward.
    plant : PlantRecord or None
    hifi : HifiRecord or None
        The high-fidelity plant tier (a bundle built with a hydrodynamic database).
    mpc : MpcRecord or None
        The MPC of an MPC bundle (None: a bundle without MPC ticks).
    dof, dt, state_names
        A model export (``gnc codegen``): DOF, RK4 step [s], state names.
    extra : Mapping[str, object]
        Free data (read-only) of ad-hoc bundles (tests, tools).
    """

    schema_version: int = SCHEMA_VERSION
    vessel: str | None = None
    display_name: str | None = None
    plant_dt: float | None = None
    control_dt: float | None = None
    layout: ThrusterLayout | None = None
    B6: np.ndarray | None = None
    ticks: Mapping[str, TickLayout] = field(default_factory=dict)
    modes: Mapping[str, int] = field(default_factory=dict)
    ekf: EkfRecord | None = None
    gains_toml: str | None = None
    gains_file_sha256: str | None = None
    feedforward: bool | None = None
    plant: PlantRecord | None = None
    hifi: HifiRecord | None = None
    mpc: MpcRecord | None = None
    dof: int | None = None
    dt: float | None = None
    state_names: tuple[str, ...] | None = None
    extra: Mapping[str, object] = field(default_factory=dict)

    def __post_init__(self) -> None:
        _check_version(self.schema_version, "manifest")
        if self.B6 is not None:
            object.__setattr__(self, "B6", _frozen_array(self.B6, "B6", 2))
        object.__setattr__(self, "ticks", types.MappingProxyType(dict(self.ticks)))
        object.__setattr__(
            self, "modes", types.MappingProxyType({str(k): int(v) for k, v in self.modes.items()})
        )
        if self.state_names is not None:
            object.__setattr__(self, "state_names", tuple(self.state_names))
        try:  # a deep, read-only copy: the caller keeps no handle on it
            extra = json.loads(json.dumps(dict(self.extra), allow_nan=False))
        except (TypeError, ValueError) as exc:
            msg = f"manifest extra must be JSON data (finite numbers): {exc}"
            raise ArgumentError(msg) from None
        object.__setattr__(self, "extra", _readonly(extra))

    @classmethod
    def from_json(cls, data: object, *, source: str = "bundle manifest") -> Manifest:
        """Check the JSON form (the manifest's ``meta``) and build the record.

        Raises
        ------
        CodegenError
            No or another schema version (names both; rebuild the bundle).
        ConfigError
            An unknown key (names the nearest valid key), a wrong type, a missing field.
        """
        if not isinstance(data, Mapping):
            raise ConfigError(f"{source}: must be a table, got {type(data).__name__}")
        _check_version(data.get("schema_version"), source)
        d: dict = cf.validate(dict(data), _SCHEMA, source=source)  # type: ignore[assignment]
        try:
            return cls(
                schema_version=d["schema_version"],
                vessel=d.get("vessel"),
                display_name=d.get("display_name"),
                plant_dt=d.get("plant_dt"),
                control_dt=d.get("control_dt"),
                layout=None if d.get("layout") is None else _layout(d["layout"]),
                B6=d.get("B6"),
                ticks={k: TickLayout(**v) for k, v in (d.get("ticks") or {}).items()},
                modes=d.get("modes") or {},
                ekf=None if d.get("ekf") is None else EkfRecord(**d["ekf"]),
                gains_toml=d.get("gains_toml"),
                gains_file_sha256=d.get("gains_file_sha256"),
                feedforward=d.get("feedforward"),
                plant=None if d.get("plant") is None else PlantRecord(**d["plant"]),
                hifi=None if d.get("hifi") is None else _hifi(d["hifi"]),
                mpc=None if d.get("mpc") is None else MpcRecord(**d["mpc"]),
                dof=d.get("dof"),
                dt=d.get("dt"),
                state_names=d.get("state_names"),
                extra=d.get("extra") or {},
            )
        except ArgumentError as exc:
            raise ConfigError(f"{source}: {exc}") from None

    def to_json(self) -> dict:
        """The JSON form: every field that is set (None and empty fields left out)."""
        out: dict[str, object] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            if v is None or (isinstance(v, Mapping) and not v):
                continue
            if isinstance(v, np.ndarray):
                v = v.tolist()
            elif f.name == "ticks":
                v = {k: t.to_json() for k, t in v.items()}
            elif f.name in ("modes", "extra"):
                v = json.loads(json.dumps(_plain(v)))
            elif f.name == "state_names":
                v = list(v)
            elif hasattr(v, "to_json"):
                v = v.to_json()
            out[f.name] = v
        return out

    def require_vessel(self, what: str = "this use") -> Manifest:
        """``self`` if every vessel field (`VESSEL_FIELDS`) is set, else `ArgumentError`."""
        missing = [
            n
            for n in VESSEL_FIELDS
            if getattr(self, n) is None
            or (isinstance(getattr(self, n), Mapping) and not getattr(self, n))
        ]
        if missing:
            raise ArgumentError(
                f"{what} needs a vessel bundle (gnc.bundles.vessel_bundle); this bundle's "
                f"manifest lacks {', '.join(missing)}"
            )
        return self

    def __eq__(self, other: object) -> bool:
        return isinstance(other, Manifest) and self.to_json() == other.to_json()

    __hash__ = None  # type: ignore[assignment]


class _ReadOnlyDict(dict):
    """A read-only JSON table (a `dict`, so JSON and ``isinstance(x, dict)`` readers accept it;
    every mutator raises ``TypeError``; nested tables and arrays are read-only too)."""

    def __init__(self, data: Mapping[str, object]) -> None:
        super().__init__((k, _readonly(v)) for k, v in data.items())

    def _refuse(self, *args: object, **kwargs: object) -> None:
        raise TypeError("the manifest's extra data is read-only")

    __setitem__ = __delitem__ = _refuse  # type: ignore[assignment]
    clear = pop = popitem = setdefault = update = _refuse  # type: ignore[assignment]
    __ior__ = _refuse  # type: ignore[assignment]

    def __reduce__(self) -> tuple:  # copy and pickle rebuild it, never set items
        return (_ReadOnlyDict, (dict(self),))


def _readonly(v: object) -> object:
    if isinstance(v, dict):
        return _ReadOnlyDict(v)
    if isinstance(v, list):
        return tuple(_readonly(x) for x in v)
    return v


def _plain(v: object) -> object:
    if isinstance(v, Mapping):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    return v


def _check_version(version: object, source: str) -> None:
    if version != SCHEMA_VERSION:
        got = "no schema version" if version is None else f"schema version {version!r}"
        raise CodegenError(
            f"{source} has {got}, this gnc reads schema version {SCHEMA_VERSION}: rebuild the "
            "bundle with this gnc (gnc.codegen.build / gnc codegen)"
        )


def _entry_json(t: ThrusterEntry) -> dict:
    return {
        "name": t.name,
        "kind": t.kind,
        "index": t.index,
        "n_forces": t.n_forces,
        "position": list(t.position),
        "direction": list(t.direction),
        "max_force_N": t.max_force_N,
        "force_min_N": t.force_min_N,
        "force_max_N": t.force_max_N,
        "rate_limit_N_s": t.rate_limit_N_s,
        "slew_rate_rad_s": t.slew_rate_rad_s,
        "forbidden_sectors_rad": [list(s) for s in t.forbidden_sectors_rad],
    }


def _hifi(d: Mapping[str, Any]) -> HifiRecord:
    return HifiRecord(**{"M_RB": None, **d})


def _layout(d: Mapping[str, Any]) -> ThrusterLayout:
    return ThrusterLayout(
        vessel=d["vessel"],
        dof=d["dof"],
        n_forces=d["n_forces"],
        labels=d["labels"],
        B=d["B"],
        thrusters=tuple(ThrusterEntry(**t) for t in d["thrusters"]),
    )


# ----------------------------------------------------------------------------- JSON schema
_NAME = cf.Str(max_len=200)
_SIZE = cf.Int(min=0, max=1 << 24)


class _Entry(cf.Spec):
    """A port entry ``[name, size]`` or ``[name, size, source]``."""

    def __init__(self, n: int) -> None:
        self.n = n

    def describe(self) -> str:
        return "[name, size]" if self.n == 2 else "[name, size, source]"

    def check(self, value: object, path: tuple[str, ...]) -> list:
        if not isinstance(value, (list, tuple)) or len(value) != self.n:
            raise cf._fail(path, self.describe(), value)
        _NAME.check(value[0], path)
        _SIZE.check(value[1], path)
        for v in value[2:]:
            _NAME.check(v, path)
        return list(value)


_THRUSTER = cf.Table(
    {
        "name": _NAME,
        "kind": cf.Str(choices=("fixed", "azimuth", "vectored")),
        "index": _SIZE,
        "n_forces": cf.Int(min=1, max=2),
        "position": cf.FloatArray(shape=(3,)),
        "direction": cf.FloatArray(shape=(3,)),
        "max_force_N": cf.Float(min=0.0, exclusive_min=True),
        "force_min_N": cf.Float(),
        "force_max_N": cf.Float(),
        "rate_limit_N_s": cf.Optional(cf.Float(min=0.0, exclusive_min=True)),
        "slew_rate_rad_s": cf.Optional(cf.Float(min=0.0, exclusive_min=True)),
        "forbidden_sectors_rad": cf.FloatArray(shape=(None, 2)),
    },
    required=(
        "name", "kind", "index", "n_forces", "position", "direction", "max_force_N",
        "force_min_N", "force_max_N", "rate_limit_N_s", "slew_rate_rad_s",
    ),
)  # fmt: skip
_LAYOUT = cf.Table(
    {
        "vessel": _NAME,
        "dof": cf.Int(min=3, max=6),
        "n_forces": _SIZE,
        "labels": cf.ArrayOf(_NAME),
        "B": cf.FloatArray(shape=(None, None)),
        "thrusters": cf.ArrayOf(_THRUSTER, min_len=1, max_len=100),
    },
    required=("vessel", "dof", "n_forces", "labels", "B", "thrusters"),
)
_TICK = cf.Table(
    {
        "state": cf.ArrayOf(_Entry(3)),
        "ref": cf.ArrayOf(_Entry(2)),
        "row": cf.ArrayOf(_Entry(2)),
        "period": cf.Table({k: _NAME for k in ("6", "3", "basin", "hifi")}),
        "observe": _NAME,
    },
    required=("state", "ref", "row", "period"),
)


class _TableOf(cf.Spec):
    """A table whose keys are free names and whose values all match ``item``."""

    def __init__(self, item: cf.Spec) -> None:
        self.item = item

    def describe(self) -> str:
        return f"a table of {self.item.describe()}"

    def check(self, value: object, path: tuple[str, ...]) -> dict:
        if not isinstance(value, dict):
            raise cf._fail(path, self.describe(), value)
        return {str(_NAME.check(k, path)): self.item.check(v, (*path, k)) for k, v in value.items()}


_SQUARE = cf.FloatArray(shape=(None, None))
_M6 = cf.FloatArray(shape=(6, 6))
_HIFI = cf.Table(
    {
        "step": _NAME,
        "n_r": _SIZE,
        "n_waves": cf.Int(min=2, max=1 << 20),
        "heading": cf.FloatArray(shape=(None,)),
        "drift_dofs": cf.ArrayOf(cf.Int(min=0, max=5)),
        "interpolation": cf.Str(choices=("polar", "complex")),
        "A_inf": _M6,
        "C": _M6,
        "M_RB": _M6,
        "a_inf_source": cf.Str(choices=("estimated", "database")),
        "database": cf.Str(max_len=2000),
        "database_sha256": cf.Str(max_len=64),
        "qtf": cf.Str(choices=("newman", "geometric")),
    },
    required=(
        "step", "n_r", "n_waves", "heading", "drift_dofs", "interpolation", "A_inf", "C",
        "a_inf_source", "database", "database_sha256",
    ),
)  # fmt: skip
_SCHEMA = cf.Table(
    {
        "schema_version": cf.Int(),
        "vessel": _NAME,
        "display_name": _NAME,
        "plant_dt": cf.Float(min=0.0, exclusive_min=True),
        "control_dt": cf.Float(min=0.0, exclusive_min=True),
        "layout": _LAYOUT,
        "B6": cf.FloatArray(shape=(6, None)),
        "ticks": _TableOf(_TICK),
        "modes": _TableOf(cf.Int(min=0, max=255)),
        "ekf": cf.Table(
            {
                "Q": _SQUARE,
                "R_pose": cf.FloatArray(shape=(3, 3)),
                "P0": _SQUARE,
                "gate_probability": cf.Float(min=0.0, max=1.0, exclusive_min=True),
                "gate": cf.Optional(cf.Float(min=0.0, exclusive_min=True)),
            },
            required=("Q", "R_pose", "P0", "gate_probability", "gate"),
        ),
        "gains_toml": cf.Str(max_len=1 << 20),
        "gains_file_sha256": cf.Optional(cf.Str(max_len=64)),
        "feedforward": cf.Bool(),
        "plant": cf.Table(
            {"basin_step": _NAME, "actuator_state_size": _SIZE, "p_layout": cf.ArrayOf(_Entry(2))},
            required=("basin_step", "actuator_state_size", "p_layout"),
        ),
        "mpc": cf.Table(
            {
                "function": _NAME,
                "variant": cf.Str(choices=("tau", "thruster")),
                "horizon": cf.Int(min=1, max=10000),
                "dt": cf.Float(min=0.0, exclusive_min=True),
                "n_w": _SIZE,
                "config": cf.Table(extra=True),
            },
            required=("function", "variant", "horizon", "dt", "n_w"),
        ),
        "hifi": _HIFI,
        "dof": cf.Int(min=3, max=6),
        "dt": cf.Float(min=0.0, exclusive_min=True),
        "state_names": cf.ArrayOf(_NAME),
        "extra": cf.Table(extra=True),
    },
    required=("schema_version",),
)
