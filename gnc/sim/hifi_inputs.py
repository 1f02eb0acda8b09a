"""Run-time inputs of the high-fidelity plant tier (NumPy only): the wave vector and ``p_plant``.

The hifi plant (`gnc.plant_hifi`) is compiled once per vessel database, for every sea state of
up to ``n_waves`` components: the sea enters as the input vector ``wave`` of its period,
packed here from the tables of `gnc.hydro.loads.WaveLoadModel` (the database interpolated in
frequency onto the components)::

    wave = [a (n); omega (n); phi (n); chi (n); k (n); vec(V); wind (5)]

``n = n_waves`` (a smaller sea is padded with components of zero amplitude), ``V`` of shape
``(m, n, nh + 1)`` flattened column-major (``m`` fastest, then the component, then the
heading): ``m = 12 + nd`` rows ``[rao_a (6); rao_b (6); drift of the drift DOFs (nd)]`` per
component and closed heading node (`gnc.rt.manifest.HifiRecord.heading`, periodic: last =
first + 2 pi).

``p_plant`` has the basin plant's layout (`gnc.plant.plant_parameter_layout`); for this tier
the hull is the database's (`hifi_plant_vector`): added mass ``A_inf`` of the fluid-memory
fit, the restoring diagonal, and the rigid body of its loading condition when it has one;
viscous damping, thrusters and actuators as the scenario's basin plant
(`gnc.sim.plant.plant_vector`).
"""

from __future__ import annotations

import hashlib
from typing import Any

import numpy as np

from gnc.errors import ArgumentError
from gnc.hydro.wind import WIND_SIZE
from gnc.models.hull_params import HULL_LAYOUT
from gnc.models.params import VesselParams
from gnc.rt.manifest import HifiRecord
from gnc.sim.plant import PlantConfig, plant_vector

__all__ = [
    "DEFAULT_DATABASES",
    "HifiRecord",
    "database_digest",
    "hifi_plant_vector",
    "load_hydro",
    "sea_wave_vector",
    "wave_vector",
]

_FIELDS = ("amplitude", "omega", "phase", "direction", "k")


def database_digest(db: Any) -> str:
    """SHA-256 of a database's arrays and provenance: the library's ``HifiRecord`` names the
    database it was built on by it (a run on another database is refused)."""
    h = hashlib.sha256(f"{db.vessel}: {db.source}".encode())
    for name in ("omega", "heading", "A", "B", "A_inf", "C", "force_rao", "motion_rao", "drift",
                 "M_RB", "D_visc"):  # fmt: skip
        v = getattr(db, name, None)
        h.update(name.encode())
        if v is not None:
            h.update(np.ascontiguousarray(v, dtype=complex if np.iscomplexobj(v) else "<f8"))
    return h.hexdigest()


def wave_vector(model: Any, record: HifiRecord, wind: Any | None = None) -> np.ndarray:
    """The ``wave`` input of a hifi period for a sea (module docstring).

    Parameters
    ----------
    model : WaveLoadModel
        `gnc.hydro.loads.wave_load_model` of the library's database and the sea's components
        (``None``: calm water, every amplitude zero).
    record : HifiRecord
        The library's hifi record.
    wind : WindState, optional
        The wind (`gnc.hydro.wind`); ``None``: none.

    Returns
    -------
    numpy.ndarray, shape (``record.wave_size``,)
    """
    n, h, m = record.n_waves, np.asarray(record.heading), record.rows
    out = np.zeros(record.wave_size)
    if wind is not None:
        out[-WIND_SIZE:] = wind.vector()
    if model is None:
        out[n : 2 * n] = 1.0  # padding: unit frequency, zero amplitude
        return out
    nk = int(np.size(model.amplitude))
    if nk > n:
        raise ArgumentError(
            f"the sea has {nk} components, the library's hifi plant takes at most {n}: "
            "fewer components or a bundle built with more"
        )
    if model.interpolation != record.interpolation:
        raise ArgumentError(
            f"the wave tables use {model.interpolation!r} interpolation, the library "
            f"{record.interpolation!r}"
        )
    heading = np.asarray(model.heading, dtype=float)
    if heading.shape != h.shape or np.max(np.abs(heading - h)) > 1e-12:
        raise ArgumentError("the wave tables' heading grid is not the library's database grid")
    dd = list(record.drift_dofs)
    other = [i for i in range(6) if i not in dd]
    if other and np.any(np.asarray(model.drift)[:, :, other] != 0.0):
        raise ArgumentError(
            f"the sea's drift loads act on DOFs {other}, the library only on {dd}: rebuild it"
        )
    for j, name in enumerate(_FIELDS):
        out[j * n : j * n + nk] = np.asarray(getattr(model, name), dtype=float)
    out[n + nk : 2 * n] = 1.0
    V = np.zeros((m, n, h.size))
    V[0:6, :nk] = np.moveaxis(np.asarray(model.rao_a, dtype=float), 2, 0)
    V[6:12, :nk] = np.moveaxis(np.asarray(model.rao_b, dtype=float), 2, 0)
    V[12:, :nk] = np.moveaxis(np.asarray(model.drift, dtype=float)[:, :, dd], 2, 0)
    out[5 * n : -WIND_SIZE] = V.reshape(-1, order="F")
    return out


def hifi_plant_vector(
    nominal: VesselParams, config: PlantConfig, plant_dt: float, record: HifiRecord
) -> np.ndarray:
    """``p_plant`` of the hifi plant: the basin plant's, with the hull of the database.

    ``M_A = A_inf`` of the fluid-memory fit, the restoring diagonal of the database, and, where
    the database holds its loading condition, its rigid-body mass ``M_RB`` (`gnc.plant_hifi`,
    "Hull"); the rest (viscous damping, thrusters, actuators) as the scenario's basin plant
    (`gnc.sim.plant.plant_vector`).
    """
    from dataclasses import replace

    basin = replace(config, kind="basin", hydro="")  # the basin plant of the same settings
    p = plant_vector(nominal, basin, plant_dt).copy()
    off, parts = 0, {}
    for name, size in HULL_LAYOUT:
        parts[name] = slice(off, off + size)
        off += size
    p[parts["M_A"]] = record.A_inf.reshape(-1, order="F")
    p[parts["G_diag"]] = np.diag(record.C)
    if record.M_RB is not None:
        p[parts["M_RB"]] = record.M_RB.reshape(-1, order="F")
    M = p[parts["M_RB"]].reshape(6, 6, order="F") + record.A_inf
    try:
        M_inv = np.linalg.inv(M)
    except np.linalg.LinAlgError:
        raise ArgumentError("M_RB + A_inf of the hifi plant is singular") from None
    p[parts["M_inv"]] = M_inv.reshape(-1, order="F")
    return p


#: The database of a fleet vessel's hifi plant unless its scenario names one (``plant.hydro``):
#: the lab's CSAD data describes C/S Inocean Cat I (Arctic) Drillship, the fleet's
#: ``drillship`` (MCSimPython ``vessel_data/CSAD``, "C/S Arctic Drillship", Lpp 2.578 m).
DEFAULT_DATABASES = {"drillship": "csad"}


def load_hydro(vessel: str, hydro: str = "") -> Any:
    """The hydrodynamic database of a hifi plant.

    Parameters
    ----------
    vessel : str
        Fleet vessel.
    hydro : str
        ``"csad"`` (`gnc.hydro.csad.load_csad`, the installed MCSimPython data), a netCDF file
        (`gnc.hydro.database.HydroDatabase.load`), or ``""``: `DEFAULT_DATABASES`.

    Returns
    -------
    HydroDatabase
    """
    name = hydro or DEFAULT_DATABASES.get(vessel, "")
    if not name:
        raise ArgumentError(
            f"no hydrodynamic database for {vessel!r}: give one with plant.hydro (a netCDF file "
            f"of gnc hydro) or --hydro; built-in: {sorted(DEFAULT_DATABASES)} -> csad"
        )
    if name == "csad":
        from gnc.hydro.csad import load_csad

        return load_csad()
    from gnc.hydro.database import HydroDatabase

    return HydroDatabase.load(name)


def sea_wave_vector(
    sea: Any | None, db: Any, record: HifiRecord, wind: Any | None = None
) -> np.ndarray:
    """The ``wave`` input for a scenario's sea (`gnc.hydro.seastate.SeaState`; ``None``: calm
    water) and wind (`gnc.hydro.wind.WindState`; ``None``: none) on the library's database,
    checked against the library's record."""
    if database_digest(db) != record.database_sha256:
        raise ArgumentError(
            f"the library's hifi plant was built on {record.database!r}, not on "
            f"{db.vessel!r} ({db.source}) as it is now: rebuild it"
        )
    if sea is None:
        return wave_vector(None, record, wind)
    from gnc.hydro.loads import wave_load_model
    from gnc.hydro.seastate import realise_sea

    comps = realise_sea(sea, g=db.g)
    model = wave_load_model(db, comps, interpolation=record.interpolation)
    return wave_vector(model, record, wind)
