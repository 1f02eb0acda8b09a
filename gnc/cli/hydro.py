"""``gnc hydro``: hydrodynamic databases (show, export) and the mooring-test drift table.

- ``gnc hydro show --vessel csad [--plots DIR]`` (or ``gnc hydro show FILE`` with a netCDF
  database or a lab vessel JSON): a short summary; with ``--plots`` the diagonal of A(w) and
  B(w), force- and motion-RAO amplitudes and the mean drift coefficients against frequency
  at a few relative headings (``--headings``, degrees).
- ``gnc hydro export --vessel csad --out csad.nc``: the database as netCDF (Capytaine layout).
- ``gnc hydro drift-table --vessel csad``: mean surge, sway and yaw drift loads for the basin's
  grid of 44 sea states (Hs 0.5 to 5.5 cm in steps of 0.5 cm x Tp 0.71, 1.01, 1.31, 1.61 s,
  JONSWAP gamma 3.3, long-crested) at one relative heading: from the spectrum
  (``2 int S D dw``), from a seeded realisation, and MCSimPython's ``WaveLoad`` on the same
  components when it is installed (a parity column and plot).

- ``gnc hydro build --vessel voyager [--shape parametric|box | --stl FILE] [--out FILE]``: a
  parametric hull of the vessel's L, B, T and block coefficient (or a box at the draft of its
  mass, or an STL hull clipped at the waterline) solved by Capytaine (``bem`` extra; cached
  by a hash of mesh and settings).

The CSAD database comes from the installed MCSimPython package (GPL-3.0, never copied);
netCDF needs the ``hydro`` extra (xarray, h5netcdf).
"""

from __future__ import annotations

import argparse
import contextlib
import io
from pathlib import Path

import numpy as np

from gnc.cli._args import finite_float, in_path, out_path, positive_float, positive_int
from gnc.errors import ArgumentError, ConfigError

__all__ = ["HS_GRID_M", "TP_GRID_S", "drift_table", "load_database", "register"]

HS_GRID_M = tuple(round(0.005 * i, 4) for i in range(1, 12))  # 0.5 .. 5.5 cm
TP_GRID_S = (0.71, 1.01, 1.31, 1.61)
_DOFS = ("surge", "sway", "heave", "roll", "pitch", "yaw")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``hydro`` sub-command and its actions."""
    p = sub.add_parser("hydro", help="hydrodynamic databases and wave drift tables")
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")

    show = actions.add_parser("show", help="summary and plots of a hydrodynamic database")
    _add_source(show)
    show.add_argument("--plots", type=Path, default=None, metavar="DIR",
                      help="write A, B, RAO and drift plots (PNG) into DIR")
    show.add_argument("--headings", default="0,45,90,135,180", metavar="DEG,...",
                      help="relative headings of the RAO and drift plots [deg] (0 = following)")
    show.set_defaults(func=_show)

    export = actions.add_parser("export", help="write a database as netCDF (Capytaine layout)")
    _add_source(export)
    export.add_argument("--out", type=out_path, required=True, metavar="FILE")
    export.set_defaults(func=_export)

    bem = actions.add_parser("build", help="compute a box-hull database with Capytaine "
                             "(bem extra)")
    bem.add_argument("--vessel", required=True, help="a fleet vessel (its L, B and mass)")
    bem.add_argument("--out", type=out_path, default=None, metavar="FILE",
                     help="also write the database here (netCDF)")
    bem.add_argument("--shape", choices=("parametric", "box"), default="parametric",
                     help="parametric hull at the vessel's draft and block coefficient, or a "
                          "box at the draft of its mass")
    bem.add_argument("--stl", type=in_path, default=None, metavar="FILE",
                     help="an STL hull instead (x forward, y port, z up, waterline z = 0), "
                          "clipped at the waterline")
    bem.add_argument("--panel-size", type=positive_float, default=0.04, metavar="M")
    bem.add_argument("--cache-dir", type=Path, default=None, metavar="DIR")
    bem.set_defaults(func=_build)

    table = actions.add_parser("drift-table",
                               help="mean drift loads over the basin's 44 sea states")
    _add_source(table)
    table.add_argument("--heading", type=finite_float, default=135.0, metavar="DEG",
                       help="relative wave heading [deg] (0 = following, 180 = head sea)")
    table.add_argument("--components", type=positive_int, default=100, metavar="N")
    table.add_argument("--seed", type=int, default=0)
    table.add_argument("--csv", type=out_path, default=None, metavar="FILE")
    table.add_argument("--plots", type=Path, default=None, metavar="DIR",
                       help="write the parity plot against MCSimPython (PNG) into DIR")
    table.set_defaults(func=_drift_table)


def _add_source(p: argparse.ArgumentParser) -> None:
    p.add_argument("path", nargs="?", type=in_path, default=None,
                   help="a netCDF database or a lab vessel JSON file")
    p.add_argument("--vessel", default=None, help="a vessel with a database (csad)")


def load_database(vessel: str | None, path: Path | None):
    """The database named by ``--vessel`` or given as a file (netCDF or lab vessel JSON)."""
    from gnc.hydro.database import HydroDatabase

    if (vessel is None) == (path is None):
        raise ArgumentError("give either --vessel NAME or a database FILE")
    if vessel is not None:
        if vessel.lower() != "csad":
            raise ConfigError(
                f"no hydrodynamic database for vessel {vessel!r} (available: csad; "
                "compute one with gnc hydro build --vessel NAME --out FILE)"
            )
        from gnc.hydro.csad import load_csad

        return load_csad()
    if path.suffix == ".json":
        from gnc.hydro.csad import read_vessel_json

        abc = path.with_name("vesselABC_json.json")
        if abc.is_file():
            return read_vessel_json(path, abc_path=abc, vessel=path.parent.name.lower())
        return read_vessel_json(path, a_inf="highest", vessel=path.parent.name.lower())
    return HydroDatabase.load(path)


def _parse_degrees(text: str) -> np.ndarray:
    try:
        vals = np.array([float(v) for v in text.split(",") if v.strip()])
    except ValueError:
        raise ArgumentError(f"--headings must be comma-separated degrees, got {text!r}") from None
    if vals.size == 0 or not np.all(np.isfinite(vals)):
        raise ArgumentError(f"--headings must be comma-separated degrees, got {text!r}")
    return vals


def _show(args: argparse.Namespace) -> int:
    db = load_database(args.vessel, args.path)
    print(db.summary())
    if args.plots is not None:
        for f in _plot_database(db, _parse_degrees(args.headings), args.plots):
            print(f"wrote {f}")
    return 0


def _export(args: argparse.Namespace) -> int:
    db = load_database(args.vessel, args.path)
    path = db.save(args.out)
    print(f"wrote {path} ({path.stat().st_size / 1e3:.0f} kB)")
    return 0


def _build(args: argparse.Namespace) -> int:
    from gnc.hydro.bem_capytaine import BoxSettings, box_database
    from gnc.models import fleet

    p = fleet.load(args.vessel)
    shape = "stl" if args.stl is not None else args.shape
    settings = BoxSettings(vessel=p.name, L=p.L, B=p.B, mass=p.m, panel_size=args.panel_size,
                           rho=p.rho, g=p.g, shape=shape,
                           T=p.T if shape == "parametric" else None,
                           mesh_file=None if args.stl is None else str(args.stl))
    db = box_database(settings, cache_dir=args.cache_dir)
    print(db.summary())
    if args.out is not None:
        print(f"wrote {db.save(args.out)}")
    return 0


def _nearest_heading(db, deg: float) -> int:
    d = np.abs(np.angle(np.exp(1j * (db.heading - np.radians(deg)))))
    return int(np.argmin(d))


def _plot_database(db, headings_deg: np.ndarray, out: Path) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    w = db.omega
    cols = [_nearest_heading(db, h) for h in headings_deg]
    written = []

    def grid(title: str, curves, ylabel: str, name: str) -> None:
        fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), sharex=True)
        for i, ax in enumerate(axes.flat):
            for label, y in curves(i):
                ax.plot(w, y, label=label)
            ax.set_title(_DOFS[i])
            ax.grid(True, alpha=0.3)
            if i >= 3:
                ax.set_xlabel("omega [rad/s]")
        axes.flat[0].set_ylabel(ylabel)
        if any(True for _ in curves(0)):
            axes.flat[0].legend(fontsize=7)
        fig.suptitle(f"{db.vessel}: {title}")
        fig.tight_layout()
        path = out / f"{db.vessel}_{name}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        written.append(path)

    grid("added mass A_ii(w) (dashed: A_inf)",
         lambda i: [("A_ii", db.A[:, i, i]), ("A_inf", np.full_like(w, db.A_inf[i, i]))],
         "kg, kg m^2", "added_mass")
    grid("potential damping B_ii(w)", lambda i: [("B_ii", db.B[:, i, i])],
         "kg/s, kg m^2/s", "damping")
    deg = [f"{np.degrees(db.heading[c]):.0f} deg" for c in cols]
    grid("|force RAO| [N/m, N m/m]",
         lambda i: [(d, np.abs(db.force_rao[:, c, i])) for d, c in zip(deg, cols, strict=True)],
         "N/m", "force_rao")
    grid("|motion RAO| [m/m, rad/m]",
         lambda i: [(d, np.abs(db.motion_rao[:, c, i])) for d, c in zip(deg, cols, strict=True)],
         "m/m", "motion_rao")
    grid("mean drift coefficient [N/m^2, N m/m^2]",
         lambda i: [(d, db.drift[:, c, i]) for d, c in zip(deg, cols, strict=True)],
         "N/m^2", "drift")
    return written


def drift_table(
    db,
    heading_deg: float,
    *,
    n_components: int = 100,
    seed: int = 0,
    hs_m: tuple[float, ...] = HS_GRID_M,
    tp_s: tuple[float, ...] = TP_GRID_S,
) -> list[dict]:
    """Mean drift loads (surge, sway, yaw) of the basin's 44 sea states at one heading.

    Per sea state: ``spectral`` = ``2 int S D dw`` (JONSWAP gamma 3.3), ``ours`` = ``sum a^2 D``
    of a seeded long-crested realisation (`gnc.hydro.seastate.realise_sea`), ``mcsim`` = the
    mean of MCSimPython's second-order load on the same components (``sum a^2 Q_kk`` of its
    QTF at its heading index) or None when MCSimPython is not installed. The heading is
    snapped to MCSimPython's heading grid ``linspace(0, 2 pi, 360)`` so both use the same one;
    the vessel's drift table is taken as the file has it (MCSimPython's reading).
    ``hs_m`` [m] and ``tp_s`` [s] choose a sub-grid.
    """
    from gnc.hydro.loads import mean_drift_spectrum, wave_load_model
    from gnc.hydro.seastate import SeaState, realise_sea
    from gnc.models.waves import jonswap

    grid = np.linspace(0.0, 2 * np.pi, 360)
    j = int(np.argmin(np.abs(grid - np.mod(np.radians(heading_deg), 2 * np.pi))))
    beta = float(grid[j])
    rows = []
    dofs = [0, 1, 5]
    for Tp in tp_s:
        for Hs in hs_m:
            state = SeaState(Hs=Hs, Tp=Tp, gamma=3.3, direction=beta, n_components=n_components,
                             seed=seed)
            waves = realise_sea(state, g=db.g)
            ours = wave_load_model(db, waves).evaluate(0.0, np.zeros(6))["tau_mean"]
            wf = np.linspace(0.2 * 2 * np.pi / Tp, 6.0 * 2 * np.pi / Tp, 4000)
            spectral = mean_drift_spectrum(db, wf, jonswap(wf, Hs, Tp, 3.3), beta)
            mcsim = _mcsim_mean(waves, j)
            rows.append({
                "Hs_m": Hs, "Tp_s": Tp, "heading_deg": float(np.degrees(beta)),
                "spectral": spectral[dofs], "ours": ours[dofs],
                "mcsim": None if mcsim is None else mcsim[dofs],
            })
    return rows


def _mcsim_mean(waves, j: int) -> np.ndarray | None:
    try:
        from MCSimPython.waves.wave_loads import WaveLoad
    except ImportError:
        return None
    from gnc.hydro.csad import csad_files

    vessel_json, _ = csad_files()
    with contextlib.redirect_stdout(io.StringIO()):
        wl = WaveLoad(waves.amplitude, waves.omega, -waves.phase, waves.direction,
                      str(vessel_json))
    a = waves.amplitude
    return np.einsum("k,dkk,k->d", a, wl._Q[:, j], a)


def _drift_table(args: argparse.Namespace) -> int:
    from gnc.hydro.csad import load_csad

    if args.vessel is not None and args.vessel.lower() == "csad":
        db = load_csad(symmetrise_yaw_drift=False)  # as MCSimPython reads it
    else:
        db = load_database(args.vessel, args.path)
    rows = drift_table(db, args.heading, n_components=args.components, seed=args.seed)
    head = rows[0]["heading_deg"]
    print(f"{db.vessel}: mean drift loads, long-crested JONSWAP (gamma 3.3), relative heading "
          f"{head:.3f} deg, {args.components} components, seed {args.seed}")
    print("  spectral = 2 int S D dw; ours = sum a^2 D of the realisation; "
          "MCSimPython on the same components")
    print(f"{'Hs [cm]':>7} {'Tp [s]':>6} | {'X spec':>9} {'X ours':>9} {'X mcsim':>9} | "
          f"{'Y spec':>9} {'Y ours':>9} {'Y mcsim':>9} | {'N spec':>9} {'N ours':>9} "
          f"{'N mcsim':>9}   [N, N m]")
    worst = 0.0
    lines = ["Hs_m,Tp_s,heading_deg,X_spectral,X_ours,X_mcsim,Y_spectral,Y_ours,Y_mcsim,"
             "N_spectral,N_ours,N_mcsim"]
    for r in rows:
        m = r["mcsim"] if r["mcsim"] is not None else np.full(3, np.nan)
        cells = []
        for i in range(3):
            cells += [r["spectral"][i], r["ours"][i], m[i]]
        print(f"{r['Hs_m'] * 100:7.1f} {r['Tp_s']:6.2f} | "
              + " | ".join(" ".join(f"{v:9.4f}" for v in cells[3 * i:3 * i + 3])
                           for i in range(3)))
        lines.append(",".join(f"{v:.10g}" for v in [r["Hs_m"], r["Tp_s"], r["heading_deg"],
                                                     *cells]))
        if r["mcsim"] is not None:
            scale = np.maximum(np.abs(m), 1e-9)
            worst = max(worst, float(np.max(np.abs(r["ours"] - m) / scale)))
    if rows[0]["mcsim"] is not None:
        print(f"largest relative difference ours vs MCSimPython: {worst:.1e}")
    else:
        print("MCSimPython is not installed: no parity column (pip install MCSimPython==0.1.6)")
    if args.csv is not None:
        args.csv.parent.mkdir(parents=True, exist_ok=True)
        args.csv.write_text("\n".join(lines) + "\n")
        print(f"wrote {args.csv}")
    if args.plots is not None and rows[0]["mcsim"] is not None:
        print(f"wrote {_parity_plot(rows, args.plots, db.vessel)}")
    return 0


def _parity_plot(rows: list[dict], out: Path, vessel: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    for i, (ax, name) in enumerate(zip(axes, ("surge X [N]", "sway Y [N]", "yaw N [N m]"),
                                       strict=True)):
        m = np.array([r["mcsim"][i] for r in rows])
        o = np.array([r["ours"][i] for r in rows])
        s = np.array([r["spectral"][i] for r in rows])
        lo, hi = min(m.min(), o.min(), s.min()), max(m.max(), o.max(), s.max())
        ax.plot([lo, hi], [lo, hi], "k-", lw=0.8)
        ax.plot(m, o, "o", ms=4, label="ours (same components)")
        ax.plot(m, s, "x", ms=4, label="ours, spectral integral")
        ax.set_xlabel("MCSimPython")
        ax.set_ylabel("gnc")
        ax.set_title(name)
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=8)
    fig.suptitle(f"{vessel}: mean drift, 44 basin sea states, heading "
                 f"{rows[0]['heading_deg']:.1f} deg")
    fig.tight_layout()
    path = out / f"{vessel}_drift_parity.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
