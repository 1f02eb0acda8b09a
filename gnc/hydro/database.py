"""The hydrodynamic database of one hull: one format, several sources (NumPy only).

A `HydroDatabase` holds the frequency-domain data of a hull at zero speed, in the project's
frames and SI units:

- DOF order ``[surge, sway, heave, roll, pitch, yaw]``, body FRD (x forward, y starboard,
  z down), moments about the body origin.
- ``omega`` [rad/s], ascending; ``heading`` [rad], the wave direction relative to the vessel:
  the angle of the wave *propagation* direction in the body frame, ``beta = chi - psi`` with
  ``chi`` the NED propagation direction (0 = travelling north) and ``psi`` the yaw. So
  ``beta = 0`` is a following sea (waves travel towards +x body), ``beta = pi/2`` waves
  travel towards +y body (they come from port), ``beta = pi`` a head sea.
- Matrices ``A[w, i, j]``, ``B[w, i, j]``: the load in DOF ``i`` due to the motion of DOF ``j``
  (Fossen's index order). Units [kg, kg m, kg m^2] (A) and [kg/s, kg m/s, kg m^2/s] (B).
- ``force_rao[w, h, i]`` complex [N/m, N m/m]: the first-order wave excitation per unit wave
  amplitude, phase relative to the wave elevation at the body origin, for a wave
  ``zeta(t) = Re(a exp(i(w t + phi)))`` at the origin the load is
  ``F_i(t) = Re(a force_rao_i(w, beta) exp(i(w t + phi)))``.
- ``motion_rao[w, h, i]`` complex [m/m, rad/m], same phase reference.
- ``drift[w, h, i]`` real [N/m^2, N m/m^2], mean drift coefficients (QTF diagonal): a set of
  components ``a_k`` has the mean load ``sum_k a_k^2 drift(w_k, beta_k)``.

The netCDF file follows Capytaine's dataset layout as far as it applies (variables
``added_mass(omega, radiating_dof, influenced_dof)``, ``radiation_damping``,
``hydrostatic_stiffness(radiating_dof, influenced_dof)``, ``excitation_force(omega,
wave_direction, influenced_dof, complex)``, ``RAO(omega, wave_direction, radiating_dof,
complex)``, complex values split on a ``complex`` dimension with coordinates ``re``, ``im``)
and adds ``added_mass_inf`` and ``drift_force(omega, wave_direction, influenced_dof)``. Unlike a
Capytaine file, the values are in the project's frame and heading convention (attributes
``frame`` and ``heading_convention`` say so), and ``added_mass[w, j, i] = A[w, i, j]``
(``radiating_dof`` is the moving DOF ``j``). Reading and writing need the ``hydro`` extra
(xarray, h5netcdf); the dataclass itself needs NumPy only.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gnc.errors import ArgumentError, ConfigError, DependencyError, check_finite, check_shape

__all__ = ["DOF_NAMES", "FILE_FORMAT_VERSION", "HEADING_CONVENTION", "HydroDatabase"]

DOF_NAMES = ("Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw")
"""Capytaine's DOF names, in the project's DOF order."""

HEADING_CONVENTION = (
    "beta = wave propagation direction (NED, 0 = travelling north) minus yaw psi; "
    "0 = following sea (towards +x body), pi/2 = towards +y body (from port), pi = head sea"
)
FILE_FORMAT_VERSION = 1


def _check_real(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    arr = check_shape(name, value, shape)
    check_finite(name, arr)
    arr = np.array(arr, dtype=float)
    arr.setflags(write=False)
    return arr


def _check_complex(name: str, value: object, shape: tuple[int, ...]) -> np.ndarray:
    try:
        arr = np.array(value, dtype=complex)
    except (TypeError, ValueError) as exc:
        raise ArgumentError(f"{name} must be a complex array, got {type(value).__name__}") from exc
    check_shape(name, arr.real, shape)
    if not (np.all(np.isfinite(arr.real)) and np.all(np.isfinite(arr.imag))):
        flat = int(np.flatnonzero(~np.isfinite(arr))[0])
        idx = tuple(int(i) for i in np.unravel_index(flat, arr.shape))
        raise ArgumentError(f"{name} must be finite, got {arr[idx]} at index {idx}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class HydroDatabase:
    """Frequency-domain hydrodynamic data of one hull (zero speed), project frames and SI units.

    Parameters
    ----------
    vessel : str
        Vessel name (``"csad"``, ``"voyager"``, ...).
    source : str
        Provenance: where the numbers come from (file, program, settings).
    omega : (nw,) array
        Wave frequencies [rad/s], strictly ascending, positive.
    heading : (nh,) array
        Relative wave headings [rad], strictly ascending, within ``[-2 pi, 2 pi]``: the wave
        propagation direction in the body frame (0 = following sea, pi/2 = waves travelling
        towards starboard, i.e. from port; see the module docstring).
    A, B : (nw, 6, 6) arrays
        Frequency-dependent added mass [kg, kg m, kg m^2] and potential damping
        [kg/s, kg m/s, kg m^2/s], ``A[w, i, j]`` the load in DOF ``i`` due to DOF ``j``.
    A_inf : (6, 6) array
        Infinite-frequency added mass.
    C : (6, 6) array
        Hydrostatic restoring stiffness [N/m, N, N m/rad] about the body origin.
    force_rao : (nw, nh, 6) complex array
        First-order excitation per unit wave amplitude [N/m, N m/m], phase relative to the
        wave elevation at the body origin (``F = Re(a X exp(i(w t + phi)))``).
    motion_rao : (nw, nh, 6) complex array
        Motion per unit wave amplitude [m/m, rad/m], same phase reference.
    drift : (nw, nh, 6) array
        Mean drift coefficients [N/m^2, N m/m^2]: mean load ``sum_k a_k^2 drift(w_k, beta_k)``.
    rho : float
        Water density [kg/m^3].
    g : float
        Gravitational acceleration [m/s^2].
    L : float
        Reference length (length between perpendiculars) [m].
    M_RB : (6, 6) array, optional
        Rigid-body mass matrix of the loading condition the hydrodynamics belong to [kg,
        kg m, kg m^2] (Capytaine's ``inertia_matrix``); ``None``: not part of the data.
    D_visc : (6, 6) array, optional
        Linear viscous (low-frequency) damping of that hull [kg/s, kg m/s, kg m^2/s], the part
        potential flow misses (the lab's ``Bv``); ``None``: not part of the data.

    Raises
    ------
    DimensionError
        An array has the wrong shape.
    ArgumentError
        A value is not finite, a grid is not strictly ascending, or a scalar is not positive.
    """

    vessel: str
    source: str
    omega: np.ndarray
    heading: np.ndarray
    A: np.ndarray
    B: np.ndarray
    A_inf: np.ndarray
    C: np.ndarray
    force_rao: np.ndarray
    motion_rao: np.ndarray
    drift: np.ndarray
    rho: float = 1025.0
    g: float = 9.81
    L: float = 1.0
    M_RB: np.ndarray | None = None
    D_visc: np.ndarray | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.vessel, str) or not self.vessel:
            raise ArgumentError(f"vessel must be a non-empty string, got {self.vessel!r}")
        if not isinstance(self.source, str):
            raise ArgumentError(f"source must be a string, got {self.source!r}")
        omega = _check_real("omega", np.atleast_1d(self.omega), (None,))
        heading = _check_real("heading", np.atleast_1d(self.heading), (None,))
        nw, nh = omega.size, heading.size
        if nw < 2 or np.any(np.diff(omega) <= 0.0) or omega[0] <= 0.0:
            raise ArgumentError("omega must hold at least 2 positive, strictly ascending values")
        if nh < 1 or np.any(np.diff(heading) <= 0.0) or np.any(np.abs(heading) > 2 * np.pi):
            raise ArgumentError("heading must be strictly ascending values within [-2 pi, 2 pi]")
        values: dict[str, Any] = {
            "omega": omega,
            "heading": heading,
            "A": _check_real("A", self.A, (nw, 6, 6)),
            "B": _check_real("B", self.B, (nw, 6, 6)),
            "A_inf": _check_real("A_inf", self.A_inf, (6, 6)),
            "C": _check_real("C", self.C, (6, 6)),
            "force_rao": _check_complex("force_rao", self.force_rao, (nw, nh, 6)),
            "motion_rao": _check_complex("motion_rao", self.motion_rao, (nw, nh, 6)),
            "drift": _check_real("drift", self.drift, (nw, nh, 6)),
        }
        for name in ("M_RB", "D_visc"):
            if getattr(self, name) is not None:
                values[name] = _check_real(name, getattr(self, name), (6, 6))
        for name in ("rho", "g", "L"):
            v = getattr(self, name)
            if not isinstance(v, (int, float, np.floating)) or not np.isfinite(v) or v <= 0:
                raise ArgumentError(f"{name} must be a positive number, got {v!r}")
            values[name] = float(v)
        for name, v in values.items():
            object.__setattr__(self, name, v)

    @property
    def nw(self) -> int:
        """Number of frequencies."""
        return int(self.omega.size)

    @property
    def nh(self) -> int:
        """Number of relative headings."""
        return int(self.heading.size)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, HydroDatabase):
            return NotImplemented
        return self.allclose(other, rtol=0.0, atol=0.0)

    __hash__ = None  # type: ignore[assignment]

    def allclose(self, other: HydroDatabase, *, rtol: float = 1e-12, atol: float = 0.0) -> bool:
        """True if ``other`` has the same names, grids and values within the tolerances."""
        if (self.vessel, self.source) != (other.vessel, other.source):
            return False
        arrays = ("omega", "heading", "A", "B", "A_inf", "C", "force_rao", "motion_rao", "drift")
        for name in arrays:
            a, b = getattr(self, name), getattr(other, name)
            if a.shape != b.shape or not np.allclose(a, b, rtol=rtol, atol=atol):
                return False
        for name in ("M_RB", "D_visc"):
            a, b = getattr(self, name), getattr(other, name)
            if (a is None) != (b is None) or (
                a is not None and not np.allclose(a, b, rtol=rtol, atol=atol)
            ):
                return False
        return all(
            np.isclose(getattr(self, n), getattr(other, n), rtol=rtol, atol=atol)
            for n in ("rho", "g", "L")
        )

    def summary(self) -> str:
        """A few lines describing the grids and the main coefficients (for ``gnc hydro show``)."""
        w, h = self.omega, np.degrees(self.heading)
        lines = [
            f"vessel {self.vessel}: {self.source}",
            f"  omega  {self.nw} values, {w[0]:.3f} .. {w[-1]:.3f} rad/s",
            f"  heading {self.nh} values, {h[0]:.1f} .. {h[-1]:.1f} deg (0 = following sea)",
            f"  rho {self.rho:g} kg/m^3, g {self.g:g} m/s^2, L {self.L:g} m",
            "  A_inf diag  " + " ".join(f"{v:.4g}" for v in np.diag(self.A_inf)),
            "  C diag      " + " ".join(f"{v:.4g}" for v in np.diag(self.C)),
            "  max |force_rao| per DOF " + " ".join(
                f"{v:.4g}" for v in np.abs(self.force_rao).max(axis=(0, 1))
            ),
            "  max |drift| per DOF     " + " ".join(
                f"{v:.4g}" for v in np.abs(self.drift).max(axis=(0, 1))
            ),
        ]
        return "\n".join(lines)

    # ------------------------------------------------------------------ netCDF
    def to_dataset(self) -> Any:
        """The database as an `xarray.Dataset` in Capytaine's layout (needs xarray)."""
        xr = _xarray()
        cplx = ("re", "im")

        def split(z: np.ndarray) -> np.ndarray:
            return np.stack([z.real, z.imag], axis=-1)

        coords = {
            "omega": ("omega", self.omega, {"units": "rad/s"}),
            "wave_direction": ("wave_direction", self.heading, {"units": "rad",
                                                                "convention": HEADING_CONVENTION}),
            "radiating_dof": ("radiating_dof", list(DOF_NAMES)),
            "influenced_dof": ("influenced_dof", list(DOF_NAMES)),
            "complex": ("complex", list(cplx)),
        }
        rad = ("radiating_dof", "influenced_dof")
        data = {
            # Capytaine: added_mass[radiating j, influenced i] = A_ij
            "added_mass": (("omega", *rad), np.swapaxes(self.A, 1, 2)),
            "radiation_damping": (("omega", *rad), np.swapaxes(self.B, 1, 2)),
            "added_mass_inf": (rad, self.A_inf.T),
            "hydrostatic_stiffness": (rad, self.C.T),
            "excitation_force": (("omega", "wave_direction", "influenced_dof", "complex"),
                                 split(self.force_rao)),
            "RAO": (("omega", "wave_direction", "radiating_dof", "complex"),
                    split(self.motion_rao)),
            "drift_force": (("omega", "wave_direction", "influenced_dof"), self.drift),
        }
        if self.M_RB is not None:
            data["inertia_matrix"] = (rad, self.M_RB.T)
        if self.D_visc is not None:
            data["viscous_damping"] = (rad, self.D_visc.T)
        attrs = {
            "vessel": self.vessel,
            "source": self.source,
            "rho": self.rho,
            "g": self.g,
            "L": self.L,
            "frame": "body FRD (x forward, y starboard, z down), moments about the body origin",
            "heading_convention": HEADING_CONVENTION,
            "phase_convention": "F(t) = Re(a X exp(i(w t + phi))), phase at the body origin",
            "gnc_hydro_format": FILE_FORMAT_VERSION,
        }
        return xr.Dataset(data_vars=data, coords=coords, attrs=attrs)

    @classmethod
    def from_dataset(cls, ds: Any, *, name: str = "dataset") -> HydroDatabase:
        """Build a database from an `xarray.Dataset` written by `to_dataset`."""
        needed = ("added_mass", "radiation_damping", "added_mass_inf", "hydrostatic_stiffness",
                  "excitation_force", "RAO", "drift_force")
        missing = [v for v in needed if v not in ds.variables]
        if missing:
            raise ConfigError(f"{name}: missing variable(s) {', '.join(missing)}")
        if ds.attrs.get("gnc_hydro_format") != FILE_FORMAT_VERSION:
            raise ConfigError(
                f"{name}: gnc_hydro_format must be {FILE_FORMAT_VERSION}, "
                f"got {ds.attrs.get('gnc_hydro_format')!r}"
            )
        rad = ("radiating_dof", "influenced_dof")

        def mat(var: str, dims: tuple[str, ...]) -> np.ndarray:
            return np.asarray(ds[var].transpose(*dims).values, dtype=float)

        def cplx(var: str, dof: str) -> np.ndarray:
            v = ds[var].transpose("omega", "wave_direction", dof, "complex")
            re = np.asarray(v.sel(complex="re").values, dtype=float)
            im = np.asarray(v.sel(complex="im").values, dtype=float)
            return re + 1j * im

        for dim in rad:
            got = tuple(str(s) for s in ds[dim].values)
            if got != DOF_NAMES:
                raise ConfigError(f"{name}: {dim} must be {DOF_NAMES}, got {got}")
        try:
            return cls(
                vessel=str(ds.attrs["vessel"]),
                source=str(ds.attrs["source"]),
                omega=np.asarray(ds["omega"].values, dtype=float),
                heading=np.asarray(ds["wave_direction"].values, dtype=float),
                A=np.swapaxes(mat("added_mass", ("omega", *rad)), 1, 2),
                B=np.swapaxes(mat("radiation_damping", ("omega", *rad)), 1, 2),
                A_inf=mat("added_mass_inf", rad).T,
                C=mat("hydrostatic_stiffness", rad).T,
                force_rao=cplx("excitation_force", "influenced_dof"),
                motion_rao=cplx("RAO", "radiating_dof"),
                drift=mat("drift_force", ("omega", "wave_direction", "influenced_dof")),
                rho=float(ds.attrs["rho"]),
                g=float(ds.attrs["g"]),
                L=float(ds.attrs["L"]),
                M_RB=mat("inertia_matrix", rad).T if "inertia_matrix" in ds.variables else None,
                D_visc=mat("viscous_damping", rad).T if "viscous_damping" in ds.variables
                else None,
            )
        except KeyError as exc:
            raise ConfigError(f"{name}: missing attribute {exc.args[0]!r}") from None

    def save(self, path: str | Path) -> Path:
        """Write the database as netCDF-4 (h5netcdf engine, zlib-compressed); returns the path."""
        path = Path(path)
        ds = self.to_dataset()
        _require("h5netcdf")
        enc = {v: {"zlib": True, "complevel": 9, "shuffle": True} for v in ds.data_vars}
        path.parent.mkdir(parents=True, exist_ok=True)
        ds.to_netcdf(path, engine="h5netcdf", encoding=enc, invalid_netcdf=False)
        return path

    @classmethod
    def load(cls, path: str | Path) -> HydroDatabase:
        """Read a database written by `save` (or any netCDF in the same layout)."""
        xr = _xarray()
        _require("h5netcdf")
        path = Path(path)
        if not path.is_file():
            raise ConfigError(f"hydrodynamic database {path} does not exist")
        try:
            with xr.open_dataset(path, engine="h5netcdf") as ds:
                ds.load()
                return cls.from_dataset(ds, name=str(path))
        except (OSError, ValueError) as exc:
            if isinstance(exc, ArgumentError):
                raise
            raise ConfigError(f"{path}: not a readable netCDF file ({exc})") from None


def _require(module: str) -> Any:
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        raise DependencyError(
            f"{module} is needed for hydrodynamic databases: pip install 'basin-gnc[hydro]'"
        ) from None


def _xarray() -> Any:
    return _require("xarray")
