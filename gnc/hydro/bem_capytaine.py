"""Source 2 of a `HydroDatabase`: a hull solved by Capytaine (optional ``bem`` extra).

Capytaine (GPL-3.0, ``pip install 'basin-gnc[bem]'``) is imported only here, at call time.
`box_database` meshes either a parametric hull ``|y| = (B/2)(1 - |2x/L|^p)(1 - (-z/T)^p)`` whose
block coefficient ``(p / (p + 1))^2`` is the vessel's ``m / (rho L B T)`` (``shape =
"parametric"``: it floats at the real draft with the real mass), or a rectangular box at the
draft at which it floats with the real mass (``T = m / (rho L B)``; a box of Voyager's L, B
and T would displace 30 kg, not 13.7 kg), or an STL hull (``shape = "stl"``, Capytaine's axes:
x forward, y port, z up, waterline at z = 0) clipped at the waterline; it closes the
waterplane with a lid (irregular frequencies:
the first is near 11.6 rad/s for a Voyager-size box), and solves radiation, diffraction and
the Kochin functions (far-field mean drift, Capytaine's ``far_field_mean_drift_force``).

Conversions into the project's conventions (each is a line of `_to_project`):

- frame: Capytaine's body axes are x forward, y port, z up; ours FRD. Loads and motions map
  with ``T = diag(1, -1, -1, 1, -1, -1)``, matrices as ``T A T``;
- heading: Capytaine's wave direction is the propagation angle from +x towards +y (port);
  ours towards starboard, so ``beta = -beta_capytaine``;
- time: Capytaine's complex amplitudes multiply ``exp(-i w t)``, ours ``exp(+i w t)``: the
  complex values are conjugated;
- headings: solved on ``[0, pi]`` and mirrored to the full circle with the port-starboard
  symmetry of the box (``X_i(-beta) = s_i X_i(beta)``, ``s = (1, -1, 1, -1, 1, -1)``).

Motion RAOs add a linear viscous roll damping ``2 zeta_roll sqrt(C44 (I44 + A44))`` (without
it the potential-flow roll RAO of a box peaks absurdly). Results are cached on disk by a
SHA-256 of the mesh and the settings.
"""

from __future__ import annotations

import hashlib
import json
import logging
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from gnc.errors import ArgumentError, ConfigError, DependencyError, check_choice, check_positive
from gnc.hydro.database import HydroDatabase

__all__ = ["BoxSettings", "box_database", "parametric_hull_mesh", "read_stl"]

LOG = logging.getLogger(__name__)
_T = np.array([1.0, -1.0, -1.0, 1.0, -1.0, -1.0])
_MIRROR = np.array([1.0, -1.0, 1.0, -1.0, 1.0, -1.0])
_GENERATOR_VERSION = 2  # part of the cache key: bump when the computation changes


@dataclass(frozen=True)
class BoxSettings:
    """What a box database is computed from (its hash names the cache entry).

    Attributes
    ----------
    vessel : str
    L, B : float
        Length and beam [m].
    mass : float
        Vessel mass [kg]; the draft is ``mass / (rho L B)``.
    kzz, kxx : float
        Radii of gyration in yaw/pitch and roll as fractions of L and B.
    z_g : float
        Centre of gravity above the waterline [m] (negative: below).
    omega : tuple of float
        Frequencies [rad/s].
    n_headings : int
        Headings solved on ``[0, pi]`` (mirrored to the full circle).
    panel_size : float
        Largest panel radius [m].
    zeta_roll : float
        Viscous roll damping ratio of the motion RAOs.
    rho, g : float
    """

    vessel: str
    L: float
    B: float
    mass: float
    kzz: float = 0.25
    kxx: float = 0.35
    z_g: float = 0.0
    omega: tuple[float, ...] = tuple(np.round(np.linspace(1.0, 11.0, 21), 6))
    n_headings: int = 7
    panel_size: float = 0.04
    zeta_roll: float = 0.05
    rho: float = 1000.0
    g: float = 9.81
    shape: str = "box"
    T: float | None = None
    mesh_file: str | None = None

    def __post_init__(self) -> None:
        for name in ("L", "B", "mass", "kzz", "kxx", "panel_size", "rho", "g"):
            check_positive(name, getattr(self, name))
        check_choice("shape", self.shape, ("box", "parametric", "stl"))
        if (self.shape == "stl") != (self.mesh_file is not None):
            raise ArgumentError("shape='stl' and mesh_file go together (an STL hull file)")
        if self.shape == "parametric":
            if self.T is None:
                raise ArgumentError("shape='parametric' needs the draft T [m]")
            check_positive("T", self.T)
            if not 0.3 <= self.block_coefficient <= 0.95:
                raise ArgumentError(
                    f"block coefficient mass / (rho L B T) must be within [0.3, 0.95], got "
                    f"{self.block_coefficient:.3f}"
                )
        check_positive("zeta_roll", self.zeta_roll, strict=False)
        if self.n_headings < 2:
            raise ArgumentError(f"n_headings must be at least 2, got {self.n_headings}")
        w = np.asarray(self.omega, dtype=float)
        if w.size < 2 or np.any(np.diff(w) <= 0) or w[0] <= 0:
            raise ArgumentError("omega must hold at least 2 positive, ascending frequencies")

    @property
    def draft(self) -> float:
        """Draft [m]: ``T`` of a parametric hull, ``mass / (rho L B)`` of a box."""
        if self.shape == "parametric":
            return float(self.T)
        if self.shape == "stl":
            return float(-read_stl(self.mesh_file)[0][:, 2].min())
        return self.mass / (self.rho * self.L * self.B)

    @property
    def block_coefficient(self) -> float:
        """``mass / (rho L B T)`` (1 for the box)."""
        return self.mass / (self.rho * self.L * self.B * self.draft)

    @property
    def exponent(self) -> float:
        """Exponent ``p`` of the parametric hull, ``(p / (p + 1))^2 = C_B``."""
        r = np.sqrt(self.block_coefficient)
        return float(r / (1.0 - r)) if r < 1.0 else np.inf

    def digest(self) -> str:
        """SHA-256 of the settings, the mesh file's content, Capytaine's and this generator's
        versions."""
        import capytaine

        fields = {**asdict(self), "capytaine": capytaine.__version__,
                  "generator": _GENERATOR_VERSION}
        if self.mesh_file is not None:  # the file's content, not its name
            fields["mesh_file"] = hashlib.sha256(Path(self.mesh_file).read_bytes()).hexdigest()
        text = json.dumps(fields, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def _capytaine():
    try:
        import capytaine as cpt
    except ImportError:
        raise DependencyError(
            "Capytaine is needed to compute a hydrodynamic database: pip install 'basin-gnc[bem]'"
        ) from None
    return cpt


def read_stl(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (duplicates merged) and triangle faces ``[a, b, c, c]`` of an STL file (ASCII
    or binary), NumPy only.

    Raises
    ------
    ConfigError
        The file is missing or not an STL mesh.
    """
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise ConfigError(f"mesh file {path}: {exc.strerror or exc}") from None
    if data[:5].lower() == b"solid" and b"facet" in data[:1000]:
        words = data.decode("ascii", errors="replace").split()
        pts = [words[i + 1:i + 4] for i, w in enumerate(words) if w == "vertex"]
        try:
            tri = np.asarray(pts, dtype=float).reshape(-1, 3, 3)
        except ValueError:
            raise ConfigError(f"{path}: not an ASCII STL mesh") from None
    else:
        if len(data) < 84:
            raise ConfigError(f"{path}: not an STL mesh (too short)")
        n = int(np.frombuffer(data[80:84], dtype="<u4")[0])
        if len(data) < 84 + 50 * n:
            raise ConfigError(f"{path}: binary STL with {n} triangles is truncated")
        rec = np.frombuffer(data[84:84 + 50 * n], dtype=np.dtype(
            [("normal", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")]))
        tri = rec["v"].astype(float)
    if tri.shape[0] == 0:
        raise ConfigError(f"{path}: no triangles")
    verts, inverse = np.unique(np.round(tri.reshape(-1, 3), 9), axis=0, return_inverse=True)
    faces = inverse.reshape(-1, 3)
    return verts, np.concatenate([faces, faces[:, 2:3]], axis=1)


def parametric_hull_mesh(
    L: float, B: float, T: float, p: float, panel: float
) -> tuple[np.ndarray, np.ndarray]:
    """Vertices and faces (triangles) of the wetted hull ``|y| = (B/2)(1 - |2x/L|^p)(1 - (-z/T)^p)``
    (Capytaine's axes, z up, waterline at 0), normals outward. Its block coefficient is
    ``(p / (p + 1))^2`` and its waterplane area ``L B p / (p + 1)``."""
    nx = max(8, int(np.ceil(L / panel)) + 1)
    nz = max(3, int(np.ceil(T / panel)) + 1)
    xi = np.sin(np.linspace(-np.pi / 2, np.pi / 2, nx))  # finer at bow and stern
    zeta = np.sin(np.linspace(0.0, np.pi / 2, nz))  # finer towards the keel
    X, Z = np.meshgrid(xi, zeta, indexing="ij")
    Y = 0.5 * B * (1.0 - np.abs(X) ** p) * (1.0 - Z**p)
    verts, faces = [], []
    for side in (1.0, -1.0):
        base = sum(v.shape[0] for v in verts)
        pts = np.stack([0.5 * L * X, side * Y, -T * Z], axis=-1).reshape(-1, 3)
        verts.append(pts)
        for i in range(nx - 1):
            for j in range(nz - 1):
                a, b, c, d = (base + k for k in (i * nz + j, (i + 1) * nz + j,
                                                  (i + 1) * nz + j + 1, i * nz + j + 1))
                # two flat triangles (a repeated last vertex) instead of a warped quad
                tris = ([a, b, c, c], [a, c, d, d]) if side > 0 else ([a, c, b, b], [a, d, c, c])
                faces.extend(tris)
    return np.concatenate(verts), np.asarray(faces)


def _solve(s: BoxSettings):
    """Capytaine's dataset, motion RAOs and mean drift (its own conventions), panel counts."""
    cpt = _capytaine()
    import xarray as xr

    T = s.draft
    if s.shape == "box":
        mesh = cpt.mesh_parallelepiped(size=(s.L, s.B, T), center=(0.0, 0.0, -T / 2),
                                       faces_max_radius=s.panel_size, missing_sides={"top"})
    elif s.shape == "parametric":
        mesh = cpt.Mesh(*parametric_hull_mesh(s.L, s.B, T, s.exponent, s.panel_size),
                        name=f"{s.vessel}_hull")
    else:  # an STL hull in Capytaine's axes (z up, waterline z = 0), clipped at the waterline
        mesh = cpt.Mesh(*read_stl(s.mesh_file), name=f"{s.vessel}_stl").immersed_part()
    lid = mesh.generate_lid(z=-1e-3 * T)
    cog = (0.0, 0.0, s.z_g)
    body = cpt.FloatingBody(mesh=mesh, lid_mesh=lid,
                            dofs=cpt.rigid_body_dofs(rotation_center=(0.0, 0.0, 0.0)),
                            center_of_mass=cog, mass=s.mass, name=s.vessel)
    body.hydrostatic_stiffness = body.compute_hydrostatic_stiffness(rho=s.rho, g=s.g)
    m = s.mass
    M = np.zeros((6, 6))
    M[:3, :3] = m * np.eye(3)
    I44, I55 = m * (s.kxx * s.B) ** 2, m * (s.kzz * s.L) ** 2
    M[3, 3], M[4, 4], M[5, 5] = I44, I55, I55
    zg = s.z_g  # coupling of translations and rotations through the COG height (FLU)
    M[0, 4] = M[4, 0] = m * zg
    M[1, 3] = M[3, 1] = -m * zg
    body.inertia_matrix = body.add_dofs_labels_to_matrix(M)
    headings = np.linspace(0.0, np.pi, s.n_headings)
    theta = np.linspace(-0.2, 2 * np.pi + 0.2, 181)
    test = xr.Dataset(coords={
        "omega": np.asarray(s.omega, dtype=float),
        "wave_direction": headings,
        "radiating_dof": list(body.dofs),
        "water_depth": [np.inf],
        "rho": [s.rho],
        "g": [s.g],
        "theta": theta,
    })
    ds = cpt.BEMSolver().fill_dataset(test, body, n_threads=1, progress_bar=False)
    ds = ds.squeeze(drop=False)
    A44 = float(ds["added_mass"].sel(radiating_dof="Roll", influenced_dof="Roll").mean())
    C44 = float(ds["hydrostatic_stiffness"].sel(radiating_dof="Roll", influenced_dof="Roll"))
    B_visc = np.zeros((6, 6))
    B_visc[3, 3] = 2.0 * s.zeta_roll * np.sqrt(max(C44, 0.0) * (I44 + A44))
    X = cpt.post_pro.rao(ds, dissipation=body.add_dofs_labels_to_matrix(B_visc))
    drift = cpt.post_pro.far_field_mean_drift_force(X, ds)
    # the infinite-frequency added mass (phi = 0 on the free surface), FLU, A_inf[i, j]
    solver = cpt.BEMSolver()
    dofs = ["Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw"]
    A_inf = np.zeros((6, 6))
    for j, dof in enumerate(dofs):
        res = solver.solve(cpt.RadiationProblem(body=body, omega=np.inf, radiating_dof=dof,
                                                rho=s.rho, g=s.g), keep_details=False)
        for i, other in enumerate(dofs):
            A_inf[i, j] = float(np.real(res.added_masses[other]))
    ds.attrs["gnc_A_inf_flu"] = A_inf.ravel().tolist()
    return ds, X, drift, len(mesh.faces), len(lid.faces)


def _to_project(s: BoxSettings, ds, X, drift, panels: tuple[int, int]) -> HydroDatabase:
    """Frame, heading and time conventions into ours (module docstring), then the mirror."""
    dofs = ["Surge", "Sway", "Heave", "Roll", "Pitch", "Yaw"]
    rad = {"radiating_dof": dofs, "influenced_dof": dofs}
    # Capytaine: added_mass[omega, radiating j, influenced i] is the load in i due to j
    A = np.swapaxes(ds["added_mass"].sel(**rad).transpose("omega", "radiating_dof",
                                                           "influenced_dof").values, 1, 2)
    B = np.swapaxes(ds["radiation_damping"].sel(**rad).transpose("omega", "radiating_dof",
                                                                  "influenced_dof").values, 1, 2)
    C = ds["hydrostatic_stiffness"].sel(**rad).transpose("influenced_dof", "radiating_dof").values
    F = ds["excitation_force"].sel(influenced_dof=dofs).transpose(
        "omega", "wave_direction", "influenced_dof").values
    Xi = X.sel(radiating_dof=dofs).transpose("omega", "wave_direction", "radiating_dof").values
    D = np.zeros(F.shape)
    for i, var in ((0, "drift_force_surge"), (1, "drift_force_sway"), (5, "drift_force_yaw")):
        # Capytaine gives the bidirectional form (directions k, l): one sea is its diagonal
        pair = drift[var].transpose("omega", "wave_direction_k", "wave_direction_l").values
        D[..., i] = np.real(np.diagonal(pair, axis1=1, axis2=2))
    TT = np.outer(_T, _T)
    A, B, C = A * TT, B * TT, C * TT
    F, Xi, D = np.conj(F) * _T, np.conj(Xi) * _T, D * _T
    beta_c = np.asarray(ds["wave_direction"].values, dtype=float)
    # ours at beta = -beta_c (0, -dh, ..., -pi); mirrored: +dh .. +pi - dh
    n = beta_c.size
    heading = np.concatenate([beta_c, 2 * np.pi - beta_c[-2:0:-1]])  # 0 .. 2 pi - dh
    # our value at +beta_c equals the mirror of ours at -beta_c; at 0 and pi (their own
    # mirrors) the symmetric part, which removes the mesh's numerical asymmetry
    def full(V: np.ndarray) -> np.ndarray:
        pos = V * _MIRROR
        for j in (0, n - 1):
            pos[:, j] = 0.5 * (V[:, j] + pos[:, j])
        return np.concatenate([pos, V[:, -2:0:-1]], axis=1)

    F_full, X_full, D_full = full(F), full(Xi), full(D)
    w = np.asarray(ds["omega"].values, dtype=float)
    A_inf = np.asarray(ds.attrs["gnc_A_inf_flu"]).reshape(6, 6) * TT
    return HydroDatabase(
        vessel=s.vessel,
        source=(f"Capytaine {s.shape} hull L={s.L} B={s.B} T={s.draft:.4f} m (mass {s.mass} kg, "
                f"C_B {s.block_coefficient:.3f}), "
                f"{panels[0]} panels + lid {panels[1]}, zeta_roll {s.zeta_roll}; A_inf solved at "
                f"omega = inf; settings {s.digest()[:12]}"),
        omega=w, heading=heading, A=A, B=B, A_inf=A_inf, C=C,
        force_rao=F_full, motion_rao=X_full, drift=D_full, rho=s.rho, g=s.g, L=s.L,
    )


def box_database(settings: BoxSettings, *, cache_dir: str | Path | None = None) -> HydroDatabase:
    """Compute (or read from the cache) the database of a box hull with Capytaine.

    Parameters
    ----------
    settings : BoxSettings
    cache_dir : path_like, optional
        Cache folder (default ``~/.cache/gnc/hydro``); entries ``<vessel>-<hash16>.nc``.

    Raises
    ------
    DependencyError
        Capytaine or xarray is not installed.
    """
    _capytaine()
    root = Path(cache_dir).expanduser() if cache_dir else Path.home() / ".cache" / "gnc" / "hydro"
    path = root / f"{settings.vessel}-{settings.digest()[:16]}.nc"
    if path.is_file():
        LOG.info("hydro database from cache %s", path)
        return HydroDatabase.load(path)
    ds, X, drift, nf, nl = _solve(settings)
    db = _to_project(settings, ds, X, drift, (nf, nl))
    db.save(path)
    return db
