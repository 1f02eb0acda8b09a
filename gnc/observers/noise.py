"""Observer noise and tuning from TOML data files (``gnc/observers/data/``).

``default.toml`` holds every key; ``<vessel>.toml`` (optional) overrides some of them. A user
file passed as ``path`` overrides both. See ``default.toml`` for the keys and their units.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from gnc.errors import ParameterError, check_choice
from gnc.models.params import DOF3_INDEX, VesselParams
from gnc.rt import configfile as cf

__all__ = ["SCHEMA", "EkfNoise", "load_config", "load_ekf_noise"]

_SIGMA = cf.FloatArray((None,), min=0.0, scalar_ok=True)  # standard deviations, >= 0
_RATIO = cf.Float(min=0.0, exclusive_min=True)
#: Schema of every observer file (``default.toml``, ``<vessel>.toml``, a user file): each key
#: optional here; `load_config` checks that the merged result is complete.
SCHEMA = cf.Table(
    {
        "ekf": cf.Table(
            {
                "gate_probability": cf.Float(min=0.0, max=1.0),
                "process": cf.Table(
                    {k: _SIGMA for k in ("eta", "tau", "bias", "eta6", "tau6", "bias6")}
                ),
                "measurement": cf.Table(
                    {k: _SIGMA for k in ("pose", "pose6", "gyro", "accel", "velocity")}
                ),
            }
        ),
        "passive": cf.Table(
            {
                "omega_0": cf.FloatArray((3,), min=0.0),
                "lambda": cf.FloatArray((3,), min=0.0),
                "zeta_n": cf.FloatArray((3,), min=0.0),
                "omega_c_ratio": _RATIO,
                "velocity_ratio": _RATIO,
                "bias_ratio": _RATIO,
                "T_bias": _RATIO,
            }
        ),
    }
)


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load_config(vessel: str, *, path: str | Path | None = None) -> dict:
    """Observer configuration of a vessel: defaults, then ``<vessel>.toml``, then ``path``."""
    data = Path(str(resources.files("gnc.observers") / "data"))
    what = "observer file"
    cfg = cf.load(data / "default.toml", SCHEMA, what=what)
    vf = data / f"{vessel}.toml"
    if vf.is_file():
        cfg = _merge(cfg, cf.load(vf, SCHEMA, what=what))
    if path is not None:
        cfg = _merge(cfg, cf.load(path, SCHEMA, what=what))
    return cfg


def _vec(cfg: dict, key: str, n: int) -> np.ndarray:
    v = np.atleast_1d(np.asarray(cfg[key], dtype=float))
    if v.size == 1:
        v = np.full(n, float(v[0]))
    if v.shape != (n,) or np.any(~np.isfinite(v)) or np.any(v < 0):
        raise ParameterError(f"observer noise {key!r} must be {n} non-negative numbers, got {v}")
    return v


@dataclass(frozen=True)
class EkfNoise:
    """Discrete EKF noise covariances for one vessel, DOF set and step.

    Attributes
    ----------
    Q : numpy.ndarray
        Process noise covariance per step ``dt``, (nx + nb, nx + nb).
    R_pose, R_imu, R_velocity : numpy.ndarray
        Measurement covariances: pose (3 or 6), IMU ``[rates; specific force]`` (3 or 6,
        3 DOF: ``[r, f_x, f_y]``), body velocity (3 or 6).
    gate_probability : float
        Probability of the NIS gate (``chi2.ppf(p, m)`` is the threshold).
    """

    Q: np.ndarray
    R_pose: np.ndarray
    R_imu: np.ndarray
    R_velocity: np.ndarray
    gate_probability: float


def load_ekf_noise(
    params: VesselParams,
    *,
    dof: int = 3,
    dt: float,
    bias: bool = False,
    path: str | Path | None = None,
) -> EkfNoise:
    """Build the EKF covariances of a vessel from its data files.

    ``Q = blockdiag(diag(q_eta^2), M^-1 diag(q_tau^2) M^-1, diag(q_b^2)) dt`` (first-order
    discretisation of continuous white noise; ``M`` the inertia of this DOF set).
    """
    check_choice("dof", dof, (3, 6))
    cfg = load_config(params.name, path=path)["ekf"]
    pr, me = cfg["process"], cfg["measurement"]
    sfx = "" if dof == 3 else "6"
    idx = list(DOF3_INDEX) if dof == 3 else list(range(6))
    M = params.M[np.ix_(idx, idx)]
    Minv = np.linalg.inv(M)
    q_eta = _vec(pr, "eta" + sfx, dof)
    q_tau = _vec(pr, "tau" + sfx, dof)
    blocks = [np.diag(q_eta**2), Minv @ np.diag(q_tau**2) @ Minv.T]
    if bias:
        blocks.append(np.diag(_vec(pr, "bias" + sfx, dof) ** 2))
    n = sum(b.shape[0] for b in blocks)
    Q = np.zeros((n, n))
    k = 0
    for b in blocks:
        Q[k : k + b.shape[0], k : k + b.shape[0]] = b
        k += b.shape[0]
    Q = 0.5 * (Q + Q.T) * dt
    R_pose = np.diag(_vec(me, "pose" + sfx, dof) ** 2)
    nrate = 1 if dof == 3 else 3
    nacc = 2 if dof == 3 else 3
    R_imu = np.diag(np.concatenate([_vec(me, "gyro", nrate) ** 2, _vec(me, "accel", nacc) ** 2]))
    R_velocity = np.diag(_vec(me, "velocity", dof) ** 2)
    p = float(cfg["gate_probability"])
    if not 0.0 < p < 1.0:
        raise ParameterError(f"ekf.gate_probability must be in (0, 1), got {p}")
    return EkfNoise(Q=Q, R_pose=R_pose, R_imu=R_imu, R_velocity=R_velocity, gate_probability=p)
