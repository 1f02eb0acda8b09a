"""Factories: observers of a vessel from its parameters and data files, and its bundle list."""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gnc.codegen.reference import casadi_runtime
from gnc.errors import check_choice
from gnc.models.params import VesselParams
from gnc.models.vessel import VesselModel
from gnc.observers.ekf import ekf_functions
from gnc.observers.filters import Ekf, PassiveObserver
from gnc.observers.noise import load_ekf_noise
from gnc.observers.passive import passive_observer

__all__ = ["bundle_functions", "make_ekf", "make_passive_observer"]

_UPDATES = ("pose", "imu", "velocity")


def bundle_functions(
    params: VesselParams,
    *,
    dt: float = 0.02,
    bias: bool = False,
    updates: tuple[str, ...] = ("pose",),
    passive: bool = True,
) -> list[ca.Function]:
    """The observer Functions of one vessel for its bundle (3 DOF).

    Returns
    -------
    list of casadi.Function
        ``<name>_3dof_ekf_predict``, ``<name>_3dof_ekf_update_<u>`` for each ``u`` in
        ``updates`` (``ekf_bias`` instead of ``ekf`` with ``bias=True``) and
        ``<name>_3dof_passive_observer`` (if ``passive``).

    Examples
    --------
    >>> from gnc.models import fleet
    >>> names = [f.name() for f in bundle_functions(fleet.load("voyager"))]
    >>> names  # doctest: +NORMALIZE_WHITESPACE
    ['voyager_3dof_ekf_predict', 'voyager_3dof_ekf_update_pose',
     'voyager_3dof_ekf_update_pose_recover', 'voyager_3dof_passive_observer']
    """
    for u in updates:
        check_choice("updates", u, _UPDATES)
    fs = ekf_functions(VesselModel(params, dof=3), dt=dt, bias=bias)
    out = [fs.predict] + [getattr(fs, f"update_{u}") for u in updates]
    if "pose" in updates:  # the recovering pose gate of the control tick (gnc.tick)
        out.append(fs.update_pose_recover)
    if passive:
        out.append(passive_observer(params, dt=dt))
    return out


def make_ekf(
    params: VesselParams,
    *,
    dof: int = 3,
    dt: float = 0.02,
    bias: bool = False,
    runtime: Any = None,
    x0: object | None = None,
    P0: object | None = None,
    noise_path: str | None = None,
    gate_probability: float | None = None,
) -> Ekf:
    """An `Ekf` of a vessel with the noise of its data files.

    Parameters
    ----------
    runtime : optional
        Runtime holding the EKF Functions (compiled or ``casadi_runtime``); default: the
        CasADi Functions built here, in a `gnc.codegen.casadi_runtime`.
    x0, P0 : optional
        Initial estimate (default zeros) and covariance (default ``diag`` of 0.1 m, 0.1 rad,
        0.1 m/s, 0.1 rad/s and 1 N / 1 N m bias standard deviations).
    """
    check_choice("dof", dof, (3, 6))
    noise = load_ekf_noise(params, dof=dof, dt=dt, bias=bias, path=noise_path)
    n = noise.Q.shape[0]
    if runtime is None:
        fs = ekf_functions(VesselModel(params, dof=dof), dt=dt, bias=bias)
        runtime = casadi_runtime(fs.functions, name=f"{params.name}_ekf")
    if P0 is None:
        sd = np.concatenate([np.full(2 * dof, 0.1), np.ones(n - 2 * dof)])
        P0 = np.diag(sd**2)
    return Ekf(
        runtime,
        prefix=params.name if dof == 6 else f"{params.name}_3dof",
        dt=dt,
        x0=np.zeros(n) if x0 is None else x0,
        P0=P0,
        Q=noise.Q,
        R_pose=noise.R_pose,
        R_imu=noise.R_imu,
        R_velocity=noise.R_velocity,
        gate_probability=noise.gate_probability if gate_probability is None else gate_probability,
        variant="ekf_bias" if bias else "ekf",
    )


def make_passive_observer(
    params: VesselParams,
    *,
    dt: float = 0.02,
    runtime: Any = None,
    x0: object | None = None,
    omega_wave: float = 0.0,
) -> PassiveObserver:
    """A `PassiveObserver` of a vessel (gains from its data files; ``omega_wave``: the sea's
    peak frequency [rad/s], 0 calm water, `PassiveObserver`)."""
    if runtime is None:
        runtime = casadi_runtime([passive_observer(params, dt=dt)], name=f"{params.name}_passive")
    return PassiveObserver(runtime, prefix=f"{params.name}_3dof", x0=x0, omega_wave=omega_wave)
