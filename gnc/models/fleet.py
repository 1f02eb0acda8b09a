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

import tomllib
from importlib import resources
from pathlib import Path

from gnc.errors import ParameterError
from gnc.models.params import Thruster, VesselParams
from gnc.models.shoebox import shoebox

__all__ = ["load", "load_file", "names"]

_SHOEBOX_KEYS = {
    "added_mass_fractions",
    "damping_rates",
    "r_g",
    "KG",
    "Z_z",
    "GM_T",
    "GM_L",
    "D_quad",
    "rho",
    "g",
}
_THRUSTER_KEYS = set(Thruster.__dataclass_fields__)


def _fleet_dir() -> Path:
    return Path(str(resources.files("gnc.models") / "fleet"))


def names() -> list[str]:
    """Names of the vessels shipped with the package, sorted."""
    return sorted(p.stem for p in _fleet_dir().glob("*.toml"))


def _thruster(vessel: str, spec: dict) -> Thruster:
    unknown = set(spec) - _THRUSTER_KEYS
    if unknown:
        raise ParameterError(
            f"{vessel}: unknown thruster keys {sorted(unknown)}; allowed: {sorted(_THRUSTER_KEYS)}"
        )
    spec = dict(spec)
    if "forbidden_sectors_rad" in spec:
        spec["forbidden_sectors_rad"] = tuple(tuple(s) for s in spec["forbidden_sectors_rad"])
    return Thruster(**spec)


def load_file(path: str | Path) -> VesselParams:
    """Read one vessel file.

    Parameters
    ----------
    path : str or Path
        A TOML file in the format of the module docstring.

    Returns
    -------
    VesselParams
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise ParameterError(f"cannot read vessel file {path}: {exc}") from exc
    try:
        name = data["name"]
        hull = data["hull"]
        L, B, T = hull["L"], hull["B"], hull["T"]
    except KeyError as exc:
        raise ParameterError(f"vessel file {path} lacks the key {exc.args[0]!r}") from exc
    overrides = data.get("shoebox", {})
    unknown = set(overrides) - _SHOEBOX_KEYS
    if unknown:
        raise ParameterError(
            f"{path}: unknown [shoebox] keys {sorted(unknown)}; allowed: {sorted(_SHOEBOX_KEYS)}"
        )
    thrusters = tuple(_thruster(name, t) for t in data.get("thrusters", []))
    return shoebox(
        name,
        L,
        B,
        T,
        mass=hull.get("mass"),
        display_name=data.get("display_name", name),
        thrusters=thrusters,
        source=data.get("source", ""),
        **overrides,
    )


def load(name: str) -> VesselParams:
    """Load a vessel of the fleet by name, or from a TOML file path.

    Examples
    --------
    >>> p = load("voyager")
    >>> p.display_name, p.m
    ('C/S Voyager', 13.7)
    """
    candidate = Path(name)
    if candidate.suffix == ".toml" and candidate.exists():
        return load_file(candidate)
    path = _fleet_dir() / f"{name}.toml"
    if not path.exists():
        known = ", ".join(names())
        raise ParameterError(f"unknown vessel {name!r}; the fleet has: {known}")
    return load_file(path)
