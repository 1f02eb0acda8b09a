"""The fleet catalogue: one TOML file per vessel in ``gnc/models/fleet/``, read by one loader.

A user adds a vessel by adding a file (or by passing the path of one to `load`). The file
holds the principal particulars, optional shoebox overrides and the thruster layout::

    name = "voyager"
    display_name = "C/S Voyager"
    [hull]
    L = 0.99
    B = 0.312
    T = 0.098
    mass = 13.7
    [[thrusters]]
    name = "tunnel"
    kind = "fixed"
    position = [0.3875, 0.0, 0.0]
    direction = [0.0, 1.0, 0.0]
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Mapping
from importlib import resources
from pathlib import Path

from gnc.errors import ConfigError, ParameterError
from gnc.models.params import Thruster, VesselParams
from gnc.models.shoebox import shoebox
from gnc.rt import configfile as cf

__all__ = ["SCHEMA", "actuator_hook", "load", "load_file", "names"]

_log = logging.getLogger(__name__)

_POS = cf.Float(min=0.0, exclusive_min=True)
_HULL = cf.Table({"L": _POS, "B": _POS, "T": _POS, "mass": _POS}, required=("L", "B", "T"))
_SHOEBOX = cf.Table(
    {
        "added_mass_fractions": cf.FloatArray((6,), min=0.0),
        "damping_rates": cf.FloatArray((6,), min=0.0),
        "r_g": cf.FloatArray((3,)),
        "KG": cf.Float(),
        "Z_z": cf.Float(min=0.0),
        "GM_T": cf.Float(min=0.0),
        "GM_L": cf.Float(min=0.0),
        "D_quad": cf.FloatArray((6,), min=0.0),
        "rho": _POS,
        "g": _POS,
    }
)
#: One ``[[thrusters]]`` entry: every field of `Thruster` (derived from the dataclass, so a
#: new field is accepted without touching this module); the ``[thrusters.actuator]`` sub-table
#: is typed from `gnc.models.actuators.ActuatorDynamics` (a nested dataclass) when that is the
#: field's type, and is then handed to `actuator_hook`.
_THRUSTER = cf.schema_from_dataclass(
    Thruster,
    overrides={
        **(
            {}
            if "actuator" in Thruster.__dataclass_fields__
            else {"actuator": cf.Table(extra=True)}
        ),
        "position": cf.FloatArray((3,)),
        "direction": cf.FloatArray((3,)),
        "forbidden_sectors_rad": cf.FloatArray((None, 2)),
    },
)
#: Schema of a vessel file (see the module docstring).
SCHEMA = cf.Table(
    {
        "name": cf.Str(),
        "display_name": cf.Str(),
        "source": cf.Str(),
        "hull": _HULL,
        "shoebox": _SHOEBOX,
        "thrusters": cf.ArrayOf(_THRUSTER, max_len=64),
    },
    required=("name", "hull"),
)


def _default_actuator_hook(vessel: str, thruster: str, table: dict) -> Mapping[str, object]:
    """Map ``[thrusters.actuator]`` to extra `Thruster` keyword arguments.

    Default: if `Thruster` has a field ``actuator``, the table is passed as that field;
    otherwise it is ignored (logged).
    """
    if "actuator" in Thruster.__dataclass_fields__:
        return {"actuator": table}
    _log.debug("%s: thruster %s: [actuator] table ignored (no Thruster.actuator)", vessel, thruster)
    return {}


#: The hook that turns a thruster's ``actuator`` sub-table (a plain dict, exactly as in the
#: file) into extra keyword arguments of `Thruster`: ``hook(vessel, thruster_name, table)
#: -> mapping``. Replace it (``fleet.actuator_hook = my_hook``) or edit
#: `_default_actuator_hook`; a `ParameterError` it raises is reported with the file's name.
actuator_hook: Callable[[str, str, dict], Mapping[str, object]] = _default_actuator_hook


def _fleet_dir() -> Path:
    return Path(str(resources.files("gnc.models") / "fleet"))


def names() -> list[str]:
    """Names of the vessels shipped with the package, sorted."""
    return sorted(p.stem for p in _fleet_dir().glob("*.toml"))


def _thruster(vessel: str, spec: dict) -> Thruster:
    spec = dict(spec)
    actuator = spec.pop("actuator", None)
    if "forbidden_sectors_rad" in spec:
        spec["forbidden_sectors_rad"] = tuple(tuple(s) for s in spec["forbidden_sectors_rad"])
    if actuator is not None:
        spec.update(actuator_hook(vessel, str(spec.get("name")), actuator))
    return Thruster(**spec)


#: Vessel files already read, by ``(resolved path, mtime [ns], size, actuator_hook)``: a
#: file is parsed once per change (a closed-loop run loads its vessel for the plant; parsing
#: it was ~8 ms of a 4-corner run's ~140 ms). `VesselParams` is frozen, arrays read-only.
_READ: dict[tuple, VesselParams] = {}


def load_file(path: str | Path) -> VesselParams:
    """Read one vessel file, strictly (`SCHEMA`: unknown keys and wrong types are errors).

    A file unchanged since it was last read (same path, modification time, size and
    `actuator_hook`) returns the same, immutable, `VesselParams` without parsing it again.

    Parameters
    ----------
    path : str or Path
        A TOML file in the format of the module docstring.

    Returns
    -------
    VesselParams

    Raises
    ------
    ConfigError
        Unreadable file, unknown key (with the nearest valid one), wrong type, NaN or inf.
    ParameterError
        Physically inadmissible values (from the dataclasses' own validation).
    """
    try:
        st = Path(path).stat()
        key = (str(Path(path).resolve()), st.st_mtime_ns, st.st_size, actuator_hook)
    except OSError:  # unreadable: cf.load reports it
        key = None
    if key in _READ:
        return _READ[key]
    params = _parse_file(path)
    if key is not None:
        _READ[key] = params
    return params


def _parse_file(path: str | Path) -> VesselParams:
    data = cf.load(path, SCHEMA, what="vessel file")
    name = data["name"]
    hull = data["hull"]
    try:
        thrusters = tuple(_thruster(name, t) for t in data.get("thrusters", []))
        return shoebox(
            name,
            hull["L"],
            hull["B"],
            hull["T"],
            mass=hull.get("mass"),
            display_name=data.get("display_name", name),
            thrusters=thrusters,
            source=data.get("source", ""),
            **data.get("shoebox", {}),
        )
    except ConfigError:
        raise
    except ParameterError as exc:
        raise ParameterError(f"vessel file {path}: {exc}") from None


def load(name: str) -> VesselParams:
    """Load a vessel of the fleet by name, or from a TOML file path.

    Examples
    --------
    >>> p = load("voyager")
    >>> p.display_name, p.m
    ('C/S Voyager', 13.7)
    """
    if not isinstance(name, (str, Path)):
        raise ParameterError(f"vessel must be a name or a path, got {name!r}")
    candidate = Path(name)
    if candidate.suffix == ".toml" or "/" in str(name):
        return load_file(candidate)
    path = _fleet_dir() / f"{name}.toml"
    if not path.exists():
        known = ", ".join(names())
        raise ParameterError(f"unknown vessel {name!r}; the fleet has: {known}")
    return load_file(path)
