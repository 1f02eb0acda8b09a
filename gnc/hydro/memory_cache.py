"""The fluid-memory fit of a database, cached in the build cache by a content hash.

`cached_fluid_memory` returns `gnc.hydro.fluid_memory.fit_fluid_memory` of a database and
settings, fitted once: the result is kept as ``<cache>/hydro/fluid_memory_<digest>.npz``
(``<cache>`` is the bundles' cache, ``$GNC_CACHE_DIR`` or ``~/.cache/gnc``, a private folder,
`gnc.rt.cachetrust.check_private`). The digest covers what the fit depends on: the database's
``omega``, ``A``, ``B``, ``A_inf``, every setting, the source files of the fit
(`gnc.hydro.fluid_memory`, `gnc.hydro.kernel_fit`) and the NumPy and SciPy versions; a changed
fit is redone, never served stale. The file holds plain arrays (read without pickles) and
rebuilds the whole `FluidMemory`, the per-pair fits, errors and passivity report included.
"""

from __future__ import annotations

import hashlib
import importlib.util
import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from gnc.hydro.database import HydroDatabase
    from gnc.hydro.fluid_memory import FluidMemory

__all__ = ["cached_fluid_memory", "memory_cache_file"]

_FIT_SCALARS = ("i", "j", "order", "A_inf", "error_A", "error_B", "tolerance", "min_damping",
                "omega_min")  # fmt: skip
_REPORT_SCALARS = ("min_eig_fit", "omega_min", "min_eig_data", "tolerance")


def _settings(kwargs: dict[str, Any]) -> dict[str, Any]:
    out = dict(kwargs)
    if out.get("orders") is not None:
        out["orders"] = [int(n) for n in out["orders"]]
    if out.get("pairs") is not None:
        out["pairs"] = [[int(i), int(j)] for i, j in out["pairs"]]
    return out


def memory_cache_file(db: HydroDatabase, **settings: Any) -> Path:
    """The cache file of ``fit_fluid_memory(db, **settings)`` (module docstring)."""
    import scipy

    from gnc.rt.runtime import default_cache_dir

    h = hashlib.sha256()
    for arr in (db.omega, db.A, db.B, db.A_inf):
        h.update(np.ascontiguousarray(arr, dtype="<f8").tobytes())
    h.update(json.dumps(_settings(settings), sort_keys=True).encode())
    h.update(f"numpy {np.__version__} scipy {scipy.__version__}".encode())
    for mod in ("gnc.hydro.fluid_memory", "gnc.hydro.kernel_fit"):  # the fit's own code
        spec = importlib.util.find_spec(mod)
        if spec is not None and spec.origin:
            h.update(Path(spec.origin).read_bytes())
    return Path(default_cache_dir()) / "hydro" / f"fluid_memory_{h.hexdigest()[:24]}.npz"


def _to_arrays(fm: FluidMemory) -> dict[str, np.ndarray]:
    rep = fm.passivity
    data: dict[str, np.ndarray] = {
        "n_fits": np.array(len(fm.fits)),
        "A_inf": np.asarray(fm.A_inf),
        "omega": np.asarray(fm.omega),
        "a_inf_source": np.array(fm.a_inf_source),
        "violations": np.asarray(rep.violations, dtype=float).reshape(-1, 2),
        **{f"report_{k}": np.array(getattr(rep, k)) for k in _REPORT_SCALARS},
    }
    for k, f in enumerate(fm.fits):
        for name in ("a", "b", "c", "poles"):
            data[f"fit{k}_{name}"] = np.asarray(getattr(f, name))
        for name in _FIT_SCALARS:
            data[f"fit{k}_{name}"] = np.array(getattr(f, name))
    return data


def _from_arrays(z: Any) -> FluidMemory:
    from gnc.hydro.fluid_memory import PassivityReport, _assemble
    from gnc.hydro.kernel_fit import KernelFit

    fits = []
    for k in range(int(z["n_fits"])):
        scal = {n: z[f"fit{k}_{n}"].item() for n in _FIT_SCALARS}
        for n in ("i", "j", "order"):
            scal[n] = int(scal[n])
        fits.append(KernelFit(a=z[f"fit{k}_a"], b=z[f"fit{k}_b"], c=z[f"fit{k}_c"],
                              poles=z[f"fit{k}_poles"], **scal))
    report = PassivityReport(
        violations=tuple((float(lo), float(hi)) for lo, hi in z["violations"]),
        **{k: float(z[f"report_{k}"]) for k in _REPORT_SCALARS},
    )
    return _assemble(fits, np.array(z["A_inf"]), str(z["a_inf_source"]), report,
                     np.array(z["omega"]))


def cached_fluid_memory(db: HydroDatabase, **settings: Any) -> FluidMemory:
    """``fit_fluid_memory(db, **settings)``, fitted once per database, settings and fit code.

    Parameters
    ----------
    db : HydroDatabase
        The hull's database (body FRD, SI).
    **settings
        Keyword arguments of `gnc.hydro.fluid_memory.fit_fluid_memory` (``a_inf``,
        ``couplings``, ``tolerance``, ...), part of the cache key.

    Returns
    -------
    FluidMemory
        Equal to a fresh fit's (matrices, ``A_inf``, per-pair fits and the passivity report).
    """
    from gnc.hydro.fluid_memory import fit_fluid_memory
    from gnc.rt.cachetrust import check_private

    path = memory_cache_file(db, **settings)
    if path.is_file():
        check_private(path.parent, "fluid-memory cache folder")
        check_private(path, "fluid-memory cache file")
        with np.load(path, allow_pickle=False) as z:
            return _from_arrays(z)
    fm = fit_fluid_memory(db, **settings)
    path.parent.mkdir(parents=True, exist_ok=True, mode=0o700)
    check_private(path.parent, "fluid-memory cache folder")
    tmp = path.with_name(path.stem + f".tmp{id(fm)}.npz")
    np.savez(tmp, **_to_arrays(fm))
    tmp.replace(path)
    return fm
