"""The controller gains of one vessel: defaults designed on the fly, and the TOML gains file.

File format (``gnc design velocity|dp --out FILE`` and ``examples/design_voyager.py`` write it,
`load_gains` reads it; matrices as lists of rows; ``inf`` means no limit)::

    vessel = "voyager"
    controller_rate_hz = 50.0
    source = "free text"
    [velocity]           # PI-RFF
    method = "bandwidth"
    K_p = [[...], [...], [...]]
    K_i = [[...], [...], [...]]
    [dp]                 # DP PID
    method = "pid"
    K_p = ...
    K_d = ...
    K_i = ...
    [ref_filter]         # third-order reference filter
    omega = [w_x, w_y, w_psi]        # rad/s
    delta = [1.0, 1.0, 1.0]
    v_max = [..., ..., ...]          # m/s, m/s, rad/s (NED rates)
    a_max = [..., ..., ...]          # m/s^2, m/s^2, rad/s^2
    [los]
    lookahead = 2.5                  # m
    sigma = 0.1                      # integral LOS gain (1/s scaled)
    k_psi = 0.8                      # heading gain r_d = -k_psi wrap(psi - psi_d) [1/s]
    r_max = 0.3                      # rad/s

A file may hold only some sections; `load_gains` fills the rest from `default_gains` when a
vessel is given, else refuses.
"""

from __future__ import annotations

import math
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from gnc.design._common import check_hurwitz, check_schur, per_dof
from gnc.design.capacity import load_capacity
from gnc.design.dp import DpGains, design_dp_pid, dp_plant
from gnc.design.velocity import (
    VelocityGains,
    design_velocity_bandwidth,
    velocity_error_system_discrete,
)
from gnc.errors import ArgumentError, ParameterError, check_finite, check_positive, check_shape
from gnc.models.params import VesselParams
from gnc.rt import gainsfile
from gnc.rt.runtime import file_sha256

__all__ = [
    "SCHEMA",
    "ControllerGains",
    "LosGains",
    "RefFilterGains",
    "default_gains",
    "dumps_gains",
    "load_gains",
    "save_gains",
]


def _set_frozen(obj: object, name: str, arr: np.ndarray) -> None:
    arr = np.array(arr, dtype=float)
    arr.setflags(write=False)
    object.__setattr__(obj, name, arr)


@dataclass(frozen=True)
class RefFilterGains:
    """Third-order reference filter parameters per DOF (x, y, psi; NED).

    Attributes
    ----------
    omega : numpy.ndarray, shape (3,)
        Natural frequencies [rad/s].
    delta : numpy.ndarray, shape (3,)
        Relative damping ratios.
    v_max, a_max : numpy.ndarray, shape (3,)
        Velocity [m/s, m/s, rad/s] and acceleration [m/s^2, m/s^2, rad/s^2] limits
        (``inf``: none).
    """

    omega: np.ndarray
    delta: np.ndarray = field(default_factory=lambda: np.ones(3))
    v_max: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))
    a_max: np.ndarray = field(default_factory=lambda: np.full(3, np.inf))

    def __post_init__(self) -> None:
        for name in ("omega", "delta"):
            _set_frozen(self, name, per_dof(name, getattr(self, name)))
        for name in ("v_max", "a_max"):
            arr = np.asarray(getattr(self, name), dtype=float)
            arr = np.full(3, float(arr)) if arr.ndim == 0 else check_shape(name, arr, (3,))
            if np.any(np.isnan(arr)) or np.any(arr <= 0.0):
                raise ArgumentError(f"{name} must be positive (or inf), got {arr.tolist()}")
            _set_frozen(self, name, arr)


@dataclass(frozen=True)
class LosGains:
    """Line-of-sight guidance parameters.

    Attributes
    ----------
    lookahead : float
        Lookahead distance Delta [m].
    sigma : float
        Integral LOS gain (``0`` gives plain LOS) [-].
    k_psi : float
        Heading-to-yaw-rate gain ``r_d = -k_psi wrap(psi - psi_d)`` [1/s].
    r_max : float
        Yaw-rate reference limit [rad/s].
    """

    lookahead: float
    sigma: float = 0.1
    k_psi: float = 0.5
    r_max: float = 0.3

    def __post_init__(self) -> None:
        check_positive("lookahead", self.lookahead)
        check_positive("sigma", self.sigma, strict=False)
        check_positive("k_psi", self.k_psi)
        check_positive("r_max", self.r_max)
        for name in ("lookahead", "sigma", "k_psi", "r_max"):
            object.__setattr__(self, name, float(getattr(self, name)))


@dataclass(frozen=True)
class ControllerGains:
    """Every run-time controller gain of one vessel (what a gains file holds).

    ``file_sha256`` is the SHA-256 of the gains file the gains were read from (`load_gains`;
    ``None`` for gains designed in memory); a vessel bundle records it in its manifest.
    """

    vessel: str
    controller_rate_hz: float
    velocity: VelocityGains
    dp: DpGains
    ref_filter: RefFilterGains
    los: LosGains
    source: str = ""
    file_sha256: str | None = None

    def __post_init__(self) -> None:
        rate = check_positive("controller_rate_hz", self.controller_rate_hz)
        object.__setattr__(self, "controller_rate_hz", rate)

    @property
    def dt(self) -> float:
        """Controller sample time [s]."""
        return 1.0 / self.controller_rate_hz


def default_gains(params: VesselParams, *, controller_rate_hz: float = 50.0) -> ControllerGains:
    """Design every controller gain of a vessel from its 3 DOF M, D and its thruster capacity.

    Rules (per DOF ``i``, capacity ``F_i`` from `load_capacity`, inertia ``M_ii``, damping
    ``D_ii``):

    - DP PID: natural frequency ``w_n = clip(sqrt(0.5 F_i / (M_ii e_i)), 0.3, w_max)`` rad/s,
      ``w_max = (1.0, 1.0, 2.5)``, with
      ``e = (0.1 m, 0.1 m, 0.05 rad)`` (half the capacity at that error), ``zeta = 1``,
      integral pole ``0.25 w_n``.
    - Reference filter: ``omega = w_n / 3`` (slower than the loop; the smaller of x and y for
      both; yaw at most 1.5 times that, as turns and moves share the thrusters),
      ``delta = 1``, limits
      ``v_max = 0.4 F / D``, ``a_max = 0.4 F / M`` with the weaker of surge and sway used for
      x and y (NED axes see both), capped at 0.25 m/s and 0.3 rad/s.
    - PI-RFF: ``w_n = clip(0.5 F_i / (2 M_ii e_i), 0.3, 2.0)``, ``e = (0.05 m/s, 0.05 m/s,
      0.05 rad/s)``, ``zeta = 1``, discrete design at the controller rate.
    - LOS: lookahead ``2.5 L``, ``sigma = 0.1``, ``k_psi = 0.5 /s``, ``r_max = 0.3 rad/s``.
    """
    rate = check_positive("controller_rate_hz", controller_rate_hz)
    dt = 1.0 / rate
    M, D = params.matrices_3dof()
    m, d = np.diag(M), np.diag(D)
    F = load_capacity(params)
    e_pos = np.array([0.1, 0.1, 0.05])
    wn_dp = np.clip(np.sqrt(0.5 * F / (m * e_pos)), 0.3, [1.0, 1.0, 2.5])
    dp = design_dp_pid(M, D, omega_n=wn_dp, damping=1.0, integral_ratio=0.25)
    xy = [0, 1]
    v_lim = 0.4 * F / np.maximum(d, 1e-9)
    a_lim = 0.4 * F / m
    v_max = np.array([v_lim[xy].min(), v_lim[xy].min(), v_lim[2]])
    a_max = np.array([a_lim[xy].min(), a_lim[xy].min(), a_lim[2]])
    v_max = np.minimum(v_max, [0.25, 0.25, 0.3])
    w_ref = wn_dp / 3.0
    w_ref[xy] = w_ref[xy].min()
    # turns share the thrusters with moves: the yaw reference at most 1.5x the translation one
    w_ref[2] = min(w_ref[2], 1.5 * w_ref[0])
    ref = RefFilterGains(omega=w_ref, delta=np.ones(3), v_max=v_max, a_max=a_max)
    e_vel = np.array([0.05, 0.05, 0.05])
    wn_vel = np.clip(0.5 * F / (2.0 * m * e_vel), 0.3, 2.0)
    MiD = np.linalg.solve(M, D)
    diagonal = np.allclose(MiD, np.diag(np.diag(MiD)), atol=1e-12)
    vel = design_velocity_bandwidth(M, D, omega_n=wn_vel, damping=1.0, dt=dt if diagonal else None)
    los = LosGains(lookahead=2.5 * params.L, sigma=0.1, k_psi=0.5, r_max=0.3)
    return ControllerGains(
        vessel=params.name,
        controller_rate_hz=rate,
        velocity=vel,
        dp=dp,
        ref_filter=ref,
        los=los,
        source="gnc.design.default_gains",
    )


# ----------------------------------------------------------------------------- TOML writer
def _fmt_float(v: float) -> str:
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if math.isnan(v):
        raise ArgumentError("cannot write NaN to a gains file")
    return repr(float(v))


def _fmt_value(v: object) -> str:
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    arr = np.asarray(v)
    if arr.ndim == 0:
        return _fmt_float(float(arr))
    if arr.ndim == 1:
        return "[" + ", ".join(_fmt_float(float(x)) for x in arr) + "]"
    return "[" + ", ".join(_fmt_value(row) for row in arr) + "]"


def _section(name: str, items: dict[str, object]) -> list[str]:
    return [f"[{name}]", *(f"{k} = {_fmt_value(v)}" for k, v in items.items()), ""]


def dumps_gains(gains: ControllerGains) -> str:
    """The TOML text of a gains file (see module docstring)."""
    vel, dp, ref, los = gains.velocity, gains.dp, gains.ref_filter, gains.los
    lines = [
        f"vessel = {_fmt_value(gains.vessel)}",
        f"controller_rate_hz = {_fmt_float(gains.controller_rate_hz)}",
        f"source = {_fmt_value(gains.source)}",
        "",
    ]
    lines += _section("velocity", {"method": vel.method, "K_p": vel.K_p, "K_i": vel.K_i})
    lines += _section("dp", {"method": dp.method, "K_p": dp.K_p, "K_d": dp.K_d, "K_i": dp.K_i})
    lines += _section(
        "ref_filter",
        {"omega": ref.omega, "delta": ref.delta, "v_max": ref.v_max, "a_max": ref.a_max},
    )
    lines += _section(
        "los",
        {"lookahead": los.lookahead, "sigma": los.sigma, "k_psi": los.k_psi, "r_max": los.r_max},
    )
    return "\n".join(lines)


def save_gains(gains: ControllerGains, path: str | Path) -> Path:
    """Write a gains file (creating its folder) through a unique temporary name, then rename.

    Concurrent writers of one path never leave a half-written file; returns the path.

    Raises
    ------
    ArgumentError
        The path is a directory or cannot be written (one line naming it).
    """
    path = Path(path)
    text = dumps_gains(gains)
    if path.is_dir():
        raise ArgumentError(f"gains file {path} is a directory")
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, path)
        tmp = None
    except OSError as exc:
        raise ArgumentError(f"cannot write gains file {path}: {exc.strerror or exc}") from None
    finally:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
    return path


# ----------------------------------------------------------------------------- reader
#: Schema of a gains file (module docstring); sections optional, keys strict. Its home is the
#: run-time side (`gnc.rt.gainsfile`), which checks a library against a file on the vessel.
SCHEMA = gainsfile.SCHEMA


def _matrix(section: str, data: dict, key: str) -> np.ndarray:
    if key not in data:
        raise ParameterError(f"gains file: [{section}] lacks {key}")
    return check_finite(f"[{section}] {key}", check_shape(f"[{section}] {key}", data[key], (3, 3)))


def load_gains(
    path: str | Path,
    *,
    params: VesselParams | None = None,
    controller_rate_hz: float | None = None,
) -> ControllerGains:
    """Read a gains file.

    Parameters
    ----------
    path : str or Path
    params : VesselParams, optional
        The vessel; sections missing from the file come from `default_gains` of it, and the
        file's ``vessel`` must match ``params.name``.
    controller_rate_hz : float, optional
        The rate the gains will run at [Hz] (a bundle's ``1 / control_dt``): the file's
        ``controller_rate_hz`` must equal it (the sampled velocity design depends on it); a
        file without that key takes it. Default: the file's rate, else 50 Hz.

    Returns
    -------
    ControllerGains
        With ``file_sha256`` of the file and ``source`` the file's (else the file name).

    Raises
    ------
    ParameterError
        Unreadable file, vessel mismatch, rate mismatch, a missing section without ``params``,
        or (with ``params``) gains whose closed loop on the vessel's 3 DOF model is unstable;
        every message names the file (and the key).
    """
    path = Path(path)
    data = gainsfile.read_gains_file(path)
    vessel = data["vessel"]
    if params is not None and params.name != vessel:
        raise ParameterError(f"gains file {path}: vessel is {vessel!r}, not {params.name!r}")
    rate = float(data.get("controller_rate_hz", controller_rate_hz or 50.0))
    if controller_rate_hz is not None and not math.isclose(rate, controller_rate_hz, rel_tol=1e-9):
        raise ParameterError(
            f"gains file {path}: controller_rate_hz is {rate:g} Hz, the bundle runs at "
            f"{controller_rate_hz:g} Hz (design for that rate: gnc design --rate "
            f"{controller_rate_hz:g})"
        )
    base = default_gains(params, controller_rate_hz=rate) if params is not None else None
    missing = [s for s in ("velocity", "dp", "ref_filter", "los") if s not in data]
    if missing and base is None:
        raise ParameterError(f"gains file {path} lacks sections {missing}; pass params=")
    dt = 1.0 / rate
    if "velocity" in data:
        v = data["velocity"]
        K_p, K_i = _matrix("velocity", v, "K_p"), _matrix("velocity", v, "K_i")
        poles = np.full(6, np.nan)
        if params is not None:
            A, B = velocity_error_system_discrete(*params.matrices_3dof(), dt)
            poles = np.linalg.eigvals(A - B @ np.hstack([K_i, K_p]))
            check_schur(poles, what=f"{path}: sampled velocity loop")
        method = str(v.get("method", "file"))
        vel = VelocityGains(K_p=K_p, K_i=K_i, poles=poles, method=method, dt=dt)
    else:
        vel = base.velocity  # type: ignore[union-attr]
    if "dp" in data:
        s = data["dp"]
        K_p, K_d, K_i = (_matrix("dp", s, k) for k in ("K_p", "K_d", "K_i"))
        poles = np.full(9, np.nan)
        if params is not None:
            A, B = dp_plant(*params.matrices_3dof())
            poles = np.linalg.eigvals(A - B @ np.hstack([K_i, K_p, K_d]))
            check_hurwitz(poles, what=f"{path}: DP loop")
        dp = DpGains(K_p=K_p, K_d=K_d, K_i=K_i, poles=poles, method=str(s.get("method", "file")))
    else:
        dp = base.dp  # type: ignore[union-attr]
    if "ref_filter" in data:
        r = data["ref_filter"]
        ref = RefFilterGains(
            omega=r["omega"],
            delta=r.get("delta", 1.0),
            v_max=r.get("v_max", np.inf),
            a_max=r.get("a_max", np.inf),
        )
    else:
        ref = base.ref_filter  # type: ignore[union-attr]
    los = LosGains(**data["los"]) if "los" in data else base.los  # type: ignore[union-attr]
    return ControllerGains(
        vessel=vessel,
        controller_rate_hz=rate,
        velocity=vel,
        dp=dp,
        ref_filter=ref,
        los=los,
        source=str(data.get("source", path.name)),
        file_sha256=file_sha256(path),
    )
