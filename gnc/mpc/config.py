"""Options of the model predictive controller (`MpcConfig`) and its TOML table ``[mpc]``.

NumPy and `gnc.rt.configfile` only, so that a vessel install can read the table of a file that
also holds other sections. The table (every key optional; unknown keys are errors naming the
nearest valid key)::

    [mpc]
    N = 20                        # horizon [stages]
    dt = 0.02                     # stage length = the control period [s]
    variant = "tau"               # "tau" (generalised force) or "thruster" (per-thruster)
    solver = "rti"                # "rti" | "sqp" | "sqpmethod" (see gnc.mpc.solver)
    max_iter = 1                  # SQP iterations per call (rti: always 1)
    tol = 1e-8                    # step norm at which the SQP stops [decision-vector units]
    Q_eta = [20.0, 20.0, 2.0]     # pose error weights [1/m^2, 1/m^2, 1/rad^2]
    Q_nu = [2.0, 2.0, 2.0]        # velocity error weights [s^2/m^2, s^2/m^2, s^2/rad^2]
    R = [0.05]                    # force weights [1/N^2 (1/(N m)^2 for yaw)], 1 or m entries
    R_rate = [20.0]               # force-increment weights, per stage [1/N^2]
    R_alpha_rate = 0.05           # azimuth angle-increment weight [1/rad^2] (variant thruster)
    P_N = [...]                   # 36 numbers, row-major terminal weight; absent: DARE
    walls = [-5.0, 5.0, -5.0, 5.0]  # [north_min, north_max, east_min, east_max] [m]; absent: none
    wall_margin = 0.2             # [m] kept from the walls (soft)
    wall_l1 = 100.0               # L1 / L2 weights of the wall slack [1/m, 1/m^2]
    wall_l2 = 1000.0
    speed_max = [0.5, 0.3, 0.5]   # |u|, |v| [m/s], |r| [rad/s] (soft); absent: none
    speed_l1 = 10.0               # L1 / L2 weights of the relative speed excess
    speed_l2 = 100.0
    default_rate_limit_N_s = 2.0  # force rate of thrusters whose fleet file gives none [N/s]
    tau_box = "inner"             # variant tau: "inner" (attainable box) or "outer" (extremes)
    qp_max_iter = 30              # interior-point iterations of each QP at most
    qp_tol = 1e-6                 # QP stops at mean complementarity and residual below it
    disturbance_T = 3.0           # [s] filter of the load-disturbance estimate (EKF, truth)

Weights are of the squared errors of the reference-aligned pose error
``[R(psi_ref)^T (p - p_ref); psi - psi_ref]`` and of ``nu - nu_ref`` (body frame). The five
weights (``Q_eta, Q_nu, R, R_rate, R_alpha_rate``; the values above are variant ``tau``'s) left
out of the table take the variant's defaults, `VARIANT_WEIGHTS`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from gnc.errors import ArgumentError
from gnc.rt import configfile as cf

__all__ = [
    "SCHEMA",
    "SOLVERS",
    "VARIANTS",
    "VARIANT_WEIGHTS",
    "WEIGHTS",
    "MpcConfig",
    "load_mpc_config",
    "mpc_config_from_table",
]

Variant = Literal["tau", "thruster"]
Solver = Literal["rti", "sqp", "sqpmethod"]

#: The OCP variants: generalised force ``tau`` or per-thruster decision variables.
VARIANTS: tuple[str, ...] = ("tau", "thruster")
#: The solver chains (`gnc.mpc.solver`).
SOLVERS: tuple[str, ...] = ("rti", "sqp", "sqpmethod")
#: The weights whose default depends on the variant (`VARIANT_WEIGHTS`).
WEIGHTS: tuple[str, ...] = ("Q_eta", "Q_nu", "R", "R_rate", "R_alpha_rate")

#: Default weights per variant (`MpcConfig` fields left ``None``), chosen by measurement on
#: C/S Voyager's basin plant (EKF, seed 0; ``scripts/mpc_variant_table.py`` prints the table:
#: 4-corner position / yaw RMSE against the reference and impulse; path lap time, cross-track
#: RMSE and impulse). PID + dynamic allocation: 0.0178 m, 0.39 deg, 66.6 N s; lap 261.1 s,
#: 0.022 m, 79.8 N s.
#:
#: - ``tau`` hands its load to the dynamic allocator, whose servo slew and thrust lags it
#:   cannot see, on a hull with 0.12-0.15x the model's surge and sway damping. With the stiff
#:   weights (``R_rate`` 0.5, yaw ``Q_eta`` 10 / ``Q_nu`` 1) it ran a 0.34 Hz sway/yaw limit
#:   cycle: 0.0123 m, 0.78 deg, 79.9 N s; lap 204 N s. A 40x rate weight and a softer yaw
#:   damp it: 0.0155 m, 0.56 deg, 54.0 N s; lap 268.4 s, 0.0021 m, 103 N s. ``R`` 0.5 on top
#:   (lap 89.9 N s) costs the 4-corner 0.041 m.
#: - ``thruster`` models the rates and the slew itself; the tau weights cost it the 4-corner
#:   (0.042 m, 2.1 deg; ``R_rate`` 20 alone 0.17 m). Its impulse was in ``R``, which weighs
#:   the forces about the least-norm target (`gnc.mpc.ocp`): at 0.05 the OCP pays little for
#:   thrust the allocation cancels (lap 418 N s, 4-corner 0.0140 m, 0.49 deg, 59.9 N s); at 0.5:
#:   0.0167 m, 0.88 deg, 55.3 N s; lap 262.0 s, 0.0026 m, 96.7 N s (``R_alpha_rate`` 1:
#:   lap 316 N s; ``R_rate`` 5 with ``R_alpha_rate`` 0.5: 393 N s, with ``R`` 0.5 too: 92.7 N s
#:   and 0.0176 m).
VARIANT_WEIGHTS: dict[str, dict[str, tuple[float, ...] | float]] = {
    "tau": {
        "Q_eta": (20.0, 20.0, 2.0),
        "Q_nu": (2.0, 2.0, 2.0),
        "R": (0.05,),
        "R_rate": (20.0,),
        "R_alpha_rate": 0.05,
    },
    "thruster": {
        "Q_eta": (20.0, 20.0, 10.0),
        "Q_nu": (2.0, 2.0, 1.0),
        "R": (0.5,),
        "R_rate": (0.5,),
        "R_alpha_rate": 0.05,
    },
}


def _floats(name: str, value: object, length: int | None, *, positive: bool) -> tuple:
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise ArgumentError(f"{name} must be numbers, got {value!r}") from None
    if arr.ndim != 1 or (length is not None and arr.size != length) or arr.size == 0:
        want = f"{length} numbers" if length is not None else "a non-empty list of numbers"
        raise ArgumentError(f"{name} must be {want}, got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ArgumentError(f"{name} must be finite, got {value!r}")
    if positive and not np.all(arr > 0):
        raise ArgumentError(f"{name} must be positive, got {value!r}")
    return tuple(float(v) for v in arr)


def _number(name: str, value: object, *, positive: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ArgumentError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or (v <= 0 if positive else v < 0):
        raise ArgumentError(f"{name} must be {'> 0' if positive else '>= 0'}, got {value!r}")
    return v


@dataclass(frozen=True)
class MpcConfig:
    """Options of the NMPC (frozen; validated once).

    Parameters
    ----------
    N : int
        Horizon [stages], ``>= 2``.
    dt : float
        Stage length [s]: the control period (fixed at code generation).
    variant : {"tau", "thruster"}
        Decision variables: generalised force ``tau`` (followed by the bundle's allocator) or
        per-thruster forces and azimuth angles (allocation inside the OCP).
    solver : {"rti", "sqp", "sqpmethod"}
        ``rti``: one Gauss-Newton SQP iteration per call (real-time iteration);
        ``sqp``: Gauss-Newton SQP iterations until the step is below ``tol`` or ``max_iter``;
        ``sqpmethod``: CasADi's exact-Hessian ``sqpmethod`` with ``qrqp`` (a measured
        alternative). All compile to self-contained C.
    max_iter : int
        SQP iterations per call (``rti``: 1 whatever is given).
    tol : float
        Step (infinity norm) at which the SQP counts as converged.
    Q_eta, Q_nu : tuple of 3 floats or None
        Stage weights of the pose and velocity errors (positive).
    R, R_rate : tuple of floats or None
        Weights of the forces and of their increments per stage; one number (every force) or
        one per force decision variable of the variant (``tau``: 3).
    R_alpha_rate : float or None
        Weight of the azimuth angle increments [1/rad^2] (variant ``thruster``).
        These five weights: ``None`` (the default) is the variant's `VARIANT_WEIGHTS` entry,
        kept ``None`` in the instance (so ``dataclasses.replace(cfg, variant=...)`` takes the
        new variant's defaults); read them with `weight`.
    P_N : tuple of 36 floats or None
        Terminal weight (row-major 6x6); ``None``: the DARE solution of the model linearised
        at rest, sampled by the OCP's own RK4 step, with ``Q = diag(Q_eta, Q_nu)`` and the
        tau weights ``R``.
    walls : tuple of 4 floats or None
        Basin box ``(north_min, north_max, east_min, east_max)`` [m] in NED; ``None``: none.
    wall_margin : float
        Distance kept from the walls [m] (a soft constraint: slack with L1 + L2 penalty).
    wall_l1, wall_l2 : float
        Penalty weights of the wall slack.
    speed_max : tuple of 3 floats or None
        Soft limits of ``|u|, |v|`` [m/s] and ``|r|`` [rad/s]; ``None``: none.
    speed_l1, speed_l2 : float
        Penalty weights of the relative speed excess ``|nu_i| / speed_max_i - 1``.
    default_rate_limit_N_s : float
        Force rate [N/s] of a thruster whose fleet file states none (the bundle allocator's
        default, `gnc.bundles.DEFAULT_DYNAMIC_ALLOCATOR`).
    tau_box : {"inner", "outer"}
        Variant ``tau``'s force box (`gnc.mpc.limits.tau_box`): the largest box every point of
        which the thrusters attain, or the per-axis extremes.
    qp_max_iter : int
        Iteration cap of the QP solver (`gnc.mpc.ipm`; ``sqpmethod``'s qrqp: its own default).
    qp_tol : float
        The QP stops when the mean complementarity and the primal residual are below it.
    disturbance_T : float
        Time constant [s] of the MPC tick's load-disturbance estimate for observers without a
        bias state (EKF, truth; `gnc.mpc.disturbance`); the passive observer's bias ``b`` is
        used as it is.
    """

    N: int = 20
    dt: float = 0.02
    variant: Variant = "tau"
    solver: Solver = "rti"
    max_iter: int = 1
    tol: float = 1e-8
    Q_eta: tuple[float, ...] | None = None
    Q_nu: tuple[float, ...] | None = None
    R: tuple[float, ...] | None = None
    R_rate: tuple[float, ...] | None = None
    R_alpha_rate: float | None = None
    P_N: tuple[float, ...] | None = None
    walls: tuple[float, ...] | None = None
    wall_margin: float = 0.2
    wall_l1: float = 100.0
    wall_l2: float = 1000.0
    speed_max: tuple[float, ...] | None = None
    speed_l1: float = 10.0
    speed_l2: float = 100.0
    default_rate_limit_N_s: float = 2.0
    tau_box: Literal["inner", "outer"] = "inner"
    qp_max_iter: int = 30
    qp_tol: float = 1e-6
    disturbance_T: float = 3.0
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        sets = object.__setattr__
        for name in ("N", "max_iter", "qp_max_iter"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise ArgumentError(f"{name} must be a positive integer, got {v!r}")
        if self.N < 2:
            raise ArgumentError(f"N must be >= 2, got {self.N}")
        if self.variant not in VARIANTS:
            raise ArgumentError(f"variant must be one of {VARIANTS}, got {self.variant!r}")
        if self.tau_box not in ("inner", "outer"):
            raise ArgumentError(f"tau_box must be 'inner' or 'outer', got {self.tau_box!r}")
        if self.solver not in SOLVERS:
            raise ArgumentError(f"solver must be one of {SOLVERS}, got {self.solver!r}")
        for name in ("dt", "tol", "qp_tol", "default_rate_limit_N_s", "disturbance_T"):
            sets(self, name, _number(name, getattr(self, name)))
        if self.R_alpha_rate is not None:
            sets(self, "R_alpha_rate", _number("R_alpha_rate", self.R_alpha_rate))
        for name in ("wall_margin", "wall_l1", "wall_l2", "speed_l1", "speed_l2"):
            sets(self, name, _number(name, getattr(self, name), positive=False))
        for name, length in (("Q_eta", 3), ("Q_nu", 3), ("R", None), ("R_rate", None)):
            if getattr(self, name) is not None:
                sets(self, name, _floats(name, getattr(self, name), length, positive=True))
        if self.P_N is not None:
            P = np.asarray(_floats("P_N", self.P_N, 36, positive=False)).reshape(6, 6)
            if not np.allclose(P, P.T) or np.linalg.eigvalsh(0.5 * (P + P.T)).min() < 0:
                raise ArgumentError("P_N must be a symmetric positive semidefinite 6x6 matrix")
            sets(self, "P_N", tuple(P.reshape(-1)))
        if self.walls is not None:
            w = _floats("walls", self.walls, 4, positive=False)
            if not (w[0] + 2 * self.wall_margin < w[1] and w[2] + 2 * self.wall_margin < w[3]):
                raise ArgumentError(
                    "walls must be [north_min, north_max, east_min, east_max] with room for "
                    f"the margin {self.wall_margin:g} m on both sides, got {list(w)}"
                )
            sets(self, "walls", w)
        if self.speed_max is not None:
            sets(self, "speed_max", _floats("speed_max", self.speed_max, 3, positive=True))
        if self.solver == "rti":
            sets(self, "max_iter", 1)

    def weight(self, name: str) -> tuple[float, ...] | float:
        """The weight ``name`` (one of `WEIGHTS`): the configured one, else the variant's
        default (`VARIANT_WEIGHTS`)."""
        if name not in WEIGHTS:
            raise ArgumentError(f"{name!r} is not one of the weights {WEIGHTS}")
        v = getattr(self, name)
        return VARIANT_WEIGHTS[self.variant][name] if v is None else v

    def weights(self, name: str, m: int) -> np.ndarray:
        """``R`` or ``R_rate`` (`weight`) broadcast to the ``m`` force decision variables of a
        stage."""
        v = np.asarray(self.weight(name), dtype=float)
        if v.size == 1:
            return np.full(m, v[0])
        if v.size != m:
            raise ArgumentError(f"{name} must have 1 or {m} entries, got {v.size}")
        return v

    def to_table(self) -> dict:
        """The ``[mpc]`` table of this configuration (``None`` entries left out)."""
        out = {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items()}
        return {k: v for k, v in out.items() if v is not None and k != "source"}


_V3 = cf.FloatArray((3,))
_POS = cf.Float(min=0.0, exclusive_min=True)
_NONNEG = cf.Float(min=0.0)
#: Schema of the ``[mpc]`` table (module docstring).
SCHEMA = cf.Table(
    {
        "N": cf.Int(min=2),
        "dt": _POS,
        "variant": cf.Str(choices=VARIANTS),
        "solver": cf.Str(choices=SOLVERS),
        "max_iter": cf.Int(min=1),
        "tol": _POS,
        "Q_eta": _V3,
        "Q_nu": _V3,
        "R": cf.FloatArray((None,), scalar_ok=True),
        "R_rate": cf.FloatArray((None,), scalar_ok=True),
        "R_alpha_rate": _POS,
        "P_N": cf.FloatArray((36,)),
        "walls": cf.FloatArray((4,)),
        "wall_margin": _NONNEG,
        "wall_l1": _NONNEG,
        "wall_l2": _NONNEG,
        "speed_max": _V3,
        "speed_l1": _NONNEG,
        "speed_l2": _NONNEG,
        "default_rate_limit_N_s": _POS,
        "tau_box": cf.Str(choices=("inner", "outer")),
        "qp_max_iter": cf.Int(min=1),
        "qp_tol": _POS,
        "disturbance_T": _POS,
    }
)


def mpc_config_from_table(table: Mapping[str, object], *, source: str = "[mpc]") -> MpcConfig:
    """`MpcConfig` from a parsed ``[mpc]`` table (checked against `SCHEMA`; one-line errors)."""
    data = cf.validate(dict(table), SCHEMA, source=source)
    for key in ("R", "R_rate"):
        if key in data and not isinstance(data[key], list):
            data[key] = [data[key]]
    args = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
    try:
        return MpcConfig(**args, source=source)
    except ArgumentError as exc:
        raise cf.ConfigError(f"{source}: {exc}") from None


def load_mpc_config(path: str | Path, *, table: str = "mpc") -> MpcConfig:
    """Read the ``[mpc]`` table (or ``table``) of a TOML file with the strict reader.

    Other top-level tables of the file are left to their own readers; a file without the
    table gives the defaults.
    """
    data = cf.read_toml(path, what="MPC config file")
    section = data.get(table, {})
    if not isinstance(section, dict):
        raise cf.ConfigError(f"{path}: [{table}] must be a table")
    return mpc_config_from_table(section, source=f"{path} [{table}]")
