"""One control period of the closed loop on the high-fidelity plant (`gnc.plant_hifi`).

As `gnc.tick.basin_period_function`, with the time of the period start as an input (the wave
loads depend on it) and the fluid-memory state inside the plant state::

    <tick>_period_hifi(x, a, t, s, pose, pose_valid, ref, mask, env, p_plant, wave)
        -> (x_next, a_next, s_next, row, poses, act)

``x = [eta (6); nu (6); x_r (n_r)]`` (`gnc.plant_hifi`), ``t`` [s] the time of the tick; plant
step ``k`` of the period starts at ``t + k plant_dt``; ``wave`` the sea
(`gnc.sim.hifi_inputs.wave_vector`), its tables interpolated at the heading of the tick
(`gnc.plant_hifi.wave_coefficient_function`) and held over the period; its last
``WIND_SIZE`` entries are the wind (`gnc.hydro.wind`). The other ports are the
basin period's: the harness (`gnc.sim.loop`) runs this tier as the basin tier, adding ``t`` and
``wave``.
"""

from __future__ import annotations

from typing import Any

import casadi as ca

from gnc.errors import ArgumentError, check_positive
from gnc.hydro.wind import WIND_SIZE
from gnc.models.params import STATE3_INDEX
from gnc.tick import _actuated_steps, _tick_in_period

__all__ = ["hifi_period_function"]


def hifi_period_function(
    tick: ca.Function,
    step: ca.Function,
    params: Any,
    steps: int,
    plant_dt: float,
    *,
    coefficients: ca.Function | None = None,
) -> ca.Function:
    """One control period on the hifi plant: the tick, then ``steps`` hifi plant steps.

    Parameters
    ----------
    tick : casadi.Function
        A control tick (`gnc.tick.control_tick_function`).
    step : casadi.Function
        ``<vessel>_plant_hifi_step`` (`gnc.plant_hifi.hifi_step_function`).
    params : VesselParams
        The vessel (its thruster layout orders the actuator state).
    steps : int
        Plant steps per control period (>= 1).
    plant_dt : float
        The step's ``h`` [s] (the times of the steps within the period).
    coefficients : casadi.Function or None
        ``(psi, wave) -> wave_c`` (`gnc.plant_hifi.wave_coefficient_function`) of the step's
        waves; ``None`` for a step without waves (``wave`` then holds only the wind).

    Returns
    -------
    casadi.Function
        ``<tick>_period_hifi``; ports as the module docstring, outputs as
        `gnc.tick.basin_period_function`'s.
    """
    if steps < 1:
        raise ArgumentError(f"steps must be >= 1, got {steps}")
    plant_dt = check_positive("plant_dt", plant_dt)
    if "t" not in step.name_in():
        raise ArgumentError(f"{step.name()} is not a hifi plant step (no input 't')")
    x = ca.MX.sym("x", int(step.numel_in("x")))
    a = ca.MX.sym("a", int(step.numel_in("a")))
    t = ca.MX.sym("t", 1)
    p_plant = ca.MX.sym("p_plant", int(step.numel_in("p_plant")))
    ports, r, s_next, row = _tick_in_period(tick, x[list(STATE3_INDEX)])
    env = ca.MX.sym("env", 8 * steps)
    n_w = int(step.numel_in("wave_w"))
    if (coefficients is None) != (n_w == 0):
        raise ArgumentError("a hifi step with waves needs its coefficient function, and only it")
    n = WIND_SIZE if coefficients is None else int(coefficients.numel_in("wave"))
    wave = ca.MX.sym("wave", n)  # components, tables, the wind last
    w = wave[0:n_w]
    c = ca.MX(0, 1) if coefficients is None else coefficients(x[5], wave)
    wind = wave[n - WIND_SIZE :]
    xk, ak, poses, act = _actuated_steps(
        tick, step, params, r, x, a, env, p_plant, steps,
        extra=lambda k: {"t": t + k * plant_dt, "wave_w": w, "wave_c": c, "wind": wind},
    )  # fmt: skip
    names = ["x", "a", "t", *ports, "env", "p_plant", "wave"]
    return ca.Function(
        f"{tick.name()}_period_hifi",
        [x, a, t, *ports.values(), env, p_plant, wave],
        [xk, ak, s_next, row, poses, act],
        names,
        ["x_next", "a_next", "s_next", "row", "poses", "act"],
    )
