"""Reader of the lab's vessel JSON format (C/S Arctic Drillship, CSAD) into a `HydroDatabase`.

The lab's simulator MCSimPython (GPL-3.0, ``pip install MCSimPython==0.1.6``) ships the CSAD
data as ``vessel_data/CSAD/vessel_json.json`` (VERES strip theory: A, B, C per frequency, force
and motion RAOs, mean drift) and ``vesselABC_json.json`` (the lab's fluid-memory fit and its
infinite-frequency added mass ``MA``). This module reads those installed files; nothing of
them is copied into the repository. It needs NumPy only (the package is located without
importing it).

What the file holds and how it maps onto the database (each point checked in
``tests/test_hydro_csad.py``):

- ``freqs`` (47,) [rad/s] and ``headings`` (36,) [rad], 0 to 350 deg in 10 deg steps. Arrays
  are ``[dof, ...]``-first, ``A[i, j, w]``, ``forceRAO.amp[dof, w, heading, speed]``; only the
  zero-speed slice (speed index 0, the file's ``velocities`` is 0) is used.
- Frame: body FRD about the body origin, like the project's. Checked from the data: heave
  force and motion RAOs tend to ``-C33`` and ``-1`` at low frequency (z down); the motion RAOs
  solve ``(C - w^2 (M_RB + A) + i w B) xi = X`` with the file's own matrices (heave and pitch;
  roll near resonance carries VERES' viscous roll damping).
- Heading: the file's heading is the wave propagation direction relative to the bow,
  positive towards starboard, 0 = following sea: the project's convention unchanged. Checked
  from the long-wave limits: the surge force leads the elevation by 90 deg at 0 deg (the fluid
  accelerates towards +x), the sway force by 90 deg and the roll motion by 90 deg at 90 deg
  (waves travelling to starboard), pitch lags by 90 deg at 0 deg (bow up on the rising slope).
- Phase: ``F = Re(amp exp(i phase) a exp(i w t))``, i.e. a phase *lead* on the elevation at
  the origin, so ``force_rao = amp * exp(1j * phase)``. This is what the motion-RAO relation
  above requires (with a lag the damping would have to be negative). MCSimPython instead
  evaluates ``amp cos(w t - k x - eps - phase)``: it conjugates the RAO (the wave load then
  runs backwards in time against its own elevation, which is ``cos(w t - k x - eps)``).
  Phases in the file are not wrapped (values like 1835 deg or -1260 deg occur); a complex
  value does not care.
- Drift: ``driftfrc.amp[dof]`` holds surge, sway and *yaw* in slots 0, 1, 2 (slots 3-5 are 0);
  slot 2 goes to yaw (index 5), as MCSimPython does. [N/m^2, N m/m^2].
  The file's yaw drift is symmetric about 180 deg, ``N(2 pi - beta) = N(beta)``, while the
  sway drift and every force RAO have the mirror symmetry of a port-starboard symmetric hull
  (``Y(-beta) = -Y(beta)``, ``N(-beta) = -N(beta)``): the half 190-350 deg was mirrored
  without flipping the sign of the yaw moment. ``symmetrise_yaw_drift=True`` (the default)
  keeps 0-180 deg and sets ``N(2 pi - beta) = -N(beta)``; ``False`` keeps the file as it is
  (what MCSimPython uses).
- ``A_inf``: the JSON has none (A still falls at its highest frequency, 9.36 rad/s).
  ``a_inf="abc"`` (default) takes ``MA`` of ``vesselABC_json.json``, the lab's estimate from its
  fluid-memory identification; ``"highest"`` takes A at the highest frequency.
- ``C`` is the same at every frequency in the file; ``C[:, :, 0]``.
- Loading condition: ``MRB`` (m 127.5 kg, ``I = m k^2`` with the file's radii of gyration
  ``k44, k55, k66``) goes to ``M_RB``, the viscous damping ``Bv`` (surge, sway, roll, yaw) to
  ``D_visc``: the hull the hydrodynamics belong to, as the lab's ``CSAD_DP_Seakeeping``
  integrates it (``M_RB + MA``, ``D = Bv``, fluid memory). The roll damping table is not read.
- ``g`` is stored as a float32 value (9.8100004); it is rounded to 9.81. ``rho`` 1025, ``L`` = Lpp.
"""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path
from typing import Any, Literal

import numpy as np

from gnc.errors import ConfigError, DependencyError, check_choice
from gnc.hydro.database import HydroDatabase

__all__ = ["csad_files", "load_csad", "read_vessel_json"]

_HINT = "pip install MCSimPython==0.1.6 (GPL-3.0; the test extra installs it)"


def csad_files() -> tuple[Path, Path]:
    """Paths of CSAD's ``vessel_json.json`` and ``vesselABC_json.json`` in installed MCSimPython.

    Raises
    ------
    DependencyError
        MCSimPython is not installed or has no CSAD data.
    """
    spec = importlib.util.find_spec("MCSimPython")
    if spec is None or not spec.submodule_search_locations:
        raise DependencyError(f"the CSAD data comes with MCSimPython: {_HINT}")
    base = Path(next(iter(spec.submodule_search_locations))) / "vessel_data" / "CSAD"
    files = (base / "vessel_json.json", base / "vesselABC_json.json")
    for f in files:
        if not f.is_file():
            raise DependencyError(f"{f} is missing from the MCSimPython installation: {_HINT}")
    return files


def _read_json(path: Path) -> dict[str, Any]:
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except FileNotFoundError:
        raise ConfigError(f"vessel file {path} does not exist") from None
    except (OSError, json.JSONDecodeError) as exc:
        raise ConfigError(f"{path}: not a readable JSON file ({exc})") from None


def _get(data: dict[str, Any], path: str, name: Path) -> np.ndarray:
    node: Any = data
    for key in path.split("."):
        if not isinstance(node, dict) or key not in node:
            raise ConfigError(f"{name}: missing key {path!r}")
        node = node[key]
    try:
        return np.asarray(node, dtype=float)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: {path!r} is not a numeric array") from None


def _polar(data: dict[str, Any], key: str, name: Path, nw: int, nh: int) -> np.ndarray:
    amp = _get(data, f"{key}.amp", name)
    phase = _get(data, f"{key}.phase", name)
    if amp.ndim != 4 or amp.shape[:3] != (6, nw, nh) or phase.shape != amp.shape:
        raise ConfigError(
            f"{name}: {key}.amp and .phase must be (6, {nw}, {nh}, n_speed), got "
            f"{amp.shape} and {phase.shape}"
        )
    z = amp[..., 0] * np.exp(1j * phase[..., 0])  # (dof, w, h), phase lead (module docstring)
    return np.moveaxis(z, 0, -1)


def read_vessel_json(
    path: str | Path,
    *,
    abc_path: str | Path | None = None,
    vessel: str = "csad",
    a_inf: Literal["abc", "highest"] = "abc",
    symmetrise_yaw_drift: bool = True,
) -> HydroDatabase:
    """Read a vessel JSON file of the lab's simulator into a `HydroDatabase`.

    Parameters
    ----------
    path : path_like
        ``vessel_json.json`` (the VERES data).
    abc_path : path_like, optional
        ``vesselABC_json.json`` (needed for ``a_inf="abc"``).
    vessel : str
        Name stored in the database.
    a_inf : {"abc", "highest"}
        Source of the infinite-frequency added mass: ``MA`` of the ABC file, or A at the
        highest frequency of the JSON (module docstring).
    symmetrise_yaw_drift : bool
        Replace the yaw drift on 190-350 deg by the mirror image (sign flipped) of 10-170 deg.

    Returns
    -------
    HydroDatabase
        Body FRD, heading 0 = following sea, phase lead on the elevation at the origin.

    Raises
    ------
    ConfigError
        A file is missing, unreadable or lacks a key, or an array has the wrong shape.
    """
    path = Path(path)
    check_choice("a_inf", a_inf, ("abc", "highest"))
    data = _read_json(path)
    omega = _get(data, "freqs", path)
    heading = _get(data, "headings", path)
    nw, nh = omega.size, heading.size
    mats = {}
    for key in ("A", "B", "C"):
        m = _get(data, key, path)
        if m.shape != (6, 6, nw):
            raise ConfigError(f"{path}: {key} must be (6, 6, {nw}), got {m.shape}")
        mats[key] = np.moveaxis(m, -1, 0)  # (w, i, j)
    drift_raw = _get(data, "driftfrc.amp", path)
    if drift_raw.ndim != 4 or drift_raw.shape[:3] != (6, nw, nh):
        raise ConfigError(
            f"{path}: driftfrc.amp must be (6, {nw}, {nh}, n_speed), got {drift_raw.shape}"
        )
    drift = np.zeros((nw, nh, 6))
    drift[:, :, 0] = drift_raw[0, :, :, 0]
    drift[:, :, 1] = drift_raw[1, :, :, 0]
    drift[:, :, 5] = drift_raw[2, :, :, 0]  # the file's slot 2 is yaw
    notes = []
    if symmetrise_yaw_drift:
        drift[:, :, 5] = _antisymmetric_in_heading(drift[:, :, 5], heading, path)
        notes.append("yaw drift made antisymmetric in heading (file's 190-350 deg mirrored)")
    if a_inf == "abc":
        if abc_path is None:
            raise ConfigError("a_inf='abc' needs abc_path (vesselABC_json.json)")
        abc_path = Path(abc_path)
        A_inf = _get(_read_json(abc_path), "MA", abc_path)
        if A_inf.shape != (6, 6):
            raise ConfigError(f"{abc_path}: MA must be (6, 6), got {A_inf.shape}")
        notes.append(f"A_inf = MA of {abc_path.name}")
    else:
        A_inf = mats["A"][int(np.argmax(omega))]
        notes.append(f"A_inf = A at the highest frequency {omega.max():.4g} rad/s")
    main = data.get("main", {})
    try:
        rho = float(main.get("rho", 1025.0))
        g = round(float(main.get("g", 9.81)), 6)
        L = float(main.get("Lpp", 1.0))
    except (TypeError, ValueError):
        raise ConfigError(f"{path}: main.rho, main.g and main.Lpp must be numbers") from None
    extra = {}
    for key, name in (("MRB", "M_RB"), ("Bv", "D_visc")):
        if key in data:
            m = _get(data, key, path)
            if m.shape != (6, 6):
                raise ConfigError(f"{path}: {key} must be (6, 6), got {m.shape}")
            extra[name] = m
    source = f"{path.name} (lab vessel JSON, VERES strip theory, zero speed); " + "; ".join(notes)
    return HydroDatabase(
        vessel=vessel,
        source=source,
        omega=omega,
        heading=heading,
        A=mats["A"],
        B=mats["B"],
        A_inf=A_inf,
        C=mats["C"][0],
        force_rao=_polar(data, "forceRAO", path, nw, nh),
        motion_rao=_polar(data, "motionRAO", path, nw, nh),
        drift=drift,
        rho=rho,
        g=g,
        L=L,
        **extra,
    )


def _antisymmetric_in_heading(d: np.ndarray, heading: np.ndarray, path: Path) -> np.ndarray:
    """``d(2 pi - beta) = -d(beta)`` for beta in (pi, 2 pi), from the values on [0, pi]."""
    out = d.copy()
    two_pi = 2.0 * np.pi
    for j, b in enumerate(heading):
        if b > np.pi + 1e-9:
            mirror = np.flatnonzero(np.abs(heading - (two_pi - b)) < 1e-6)
            if mirror.size != 1:
                raise ConfigError(f"{path}: heading {np.degrees(b):.1f} deg has no mirror heading")
            out[:, j] = -d[:, mirror[0]]
        elif abs(b) < 1e-9 or abs(b - np.pi) < 1e-9:
            out[:, j] = 0.0  # head and following seas: no yaw moment on a symmetric hull
    return out


def load_csad(
    *,
    a_inf: Literal["abc", "highest"] = "abc",
    symmetrise_yaw_drift: bool = True,
) -> HydroDatabase:
    """CSAD's database from the installed MCSimPython data (see `read_vessel_json`).

    Raises
    ------
    DependencyError
        MCSimPython is not installed.
    """
    vessel_json, abc_json = csad_files()
    return read_vessel_json(
        vessel_json,
        abc_path=abc_json,
        vessel="csad",
        a_inf=a_inf,
        symmetrise_yaw_drift=symmetrise_yaw_drift,
    )
