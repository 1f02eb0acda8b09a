"""Open-loop simulation of a vessel model under a constant load (the `gnc simulate` job)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from gnc.errors import ArgumentError, SingularityError, check_positive

if TYPE_CHECKING:
    from gnc.models.vessel import VesselModel

__all__ = ["Trajectory", "simulate"]


@dataclass(frozen=True)
class Trajectory:
    """Sampled trajectory: ``t`` shape (N + 1,) [s], ``x`` shape (N + 1, nx) (eta then nu)."""

    t: np.ndarray
    x: np.ndarray
    state_names: tuple[str, ...]


def simulate(
    model: VesselModel,
    *,
    tau: object,
    duration: float,
    dt: float,
    x0: object | None = None,
    nu_c: object | None = None,
    substeps: int = 1,
) -> Trajectory:
    """Integrate the model with RK4 under a constant load and current.

    Parameters
    ----------
    model : VesselModel
    tau : array_like, shape (ntau,)
        Constant load [N, N m].
    duration, dt : float
        Simulated time and step [s]; ``duration`` must be a whole number of steps.
    x0 : array_like, shape (nx,), optional
        Initial state; default rest at the origin.
    nu_c : array_like, shape (ncurrent,), optional
        NED current velocity [m/s]; default still water.
    substeps : int
        RK4 sub-steps per sample.

    Returns
    -------
    Trajectory
    """
    from gnc.models.integrators import rk4  # CasADi: imported on use, not with the package
    from gnc.models.vessel import check_input, check_state

    duration = check_positive("duration", duration)
    dt = check_positive("dt", dt)
    n_steps = round(duration / dt)
    if n_steps < 1 or abs(n_steps * dt - duration) > 1e-9 * max(1.0, duration):
        raise ArgumentError(f"duration {duration} s is not a whole number of steps of dt = {dt} s")
    x0 = np.zeros(model.nx) if x0 is None else check_state(model, x0, name="x0")
    tau, nu_c = check_input(model, tau, nu_c)
    step = rk4(model, dt, substeps=substeps)
    rollout = step.mapaccum(n_steps)
    xs = np.array(rollout(x0, np.tile(tau[:, None], n_steps), np.tile(nu_c[:, None], n_steps))).T
    x = np.vstack([x0, xs])
    bad = np.flatnonzero(~np.all(np.isfinite(x), axis=1))
    if bad.size:
        k = int(bad[0])
        raise SingularityError(
            f"the trajectory left the model's domain at t = {k * dt:.3f} s (state not finite; "
            "6 DOF: pitch reached the Euler-angle singularity)"
        )
    return Trajectory(t=np.arange(n_steps + 1) * dt, x=x, state_names=model.state_names)
