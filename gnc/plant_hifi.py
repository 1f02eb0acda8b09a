"""The high-fidelity plant: the basin plant plus wave loads and fluid memory, as one step.

The basin plant (`gnc.plant`) integrates the actuators and a parametric hull under the
allocated thrust and the scenario's loads. This tier adds what a sea does to the hull, in the
Cummins form of the 6 DOF equations (Fossen 2021, sec. 5.4 and 10.2)::

    (M_RB + A_inf) nu_dot + C_RB(nu) nu + C_A(nu_r) nu_r + D_visc(nu_r) nu_r + mu + g(eta)
        + C_c eta = tau_thr + tau_env + tau_wave(t, eta)
    mu = C_r x_r,   x_r_dot = A_r x_r + B_r nu          (fluid memory, `gnc.hydro.fluid_memory`)

- the hull terms are the parametric hull's (`gnc.models.parametric`, the same function as the
  basin plant, its matrices in ``p_plant``): for this tier the harness packs ``M_A = A_inf``
  and the restoring diagonal of the database (`gnc.sim.hifi_plant.hifi_plant_vector`), and
  ``D`` / ``D_quad`` are the viscous (low-frequency) damping, since the potential damping is
  in the fluid memory;
- ``C_c`` is the off-diagonal part of the database's hydrostatic stiffness (e.g. heave-pitch),
  folded in as a constant (the diagonal is the potential restoring ``g(eta)`` of ``p_hull``);
- ``tau_wave(t, eta)`` [N, N m, body] is a Function ``(t, eta) -> tau_wave`` built from a
  `gnc.hydro.database.HydroDatabase` and `gnc.hydro.seastate.WaveComponents` by
  `gnc.hydro.loads` (first-order loads, mean and slowly varying drift), the components folded in
  as constants;
- ``A_r, B_r, C_r`` are folded in as constants (``None``: no fluid memory, ``n_r = 0``).

The step (`hifi_step_function`) has the basin step's ports, the fluid-memory state appended to
the hull state and the time ``t`` [s] of the step start::

    <vessel>_plant_hifi_step(x, a, t, f_cmd, alpha_cmd, alpha_given, env, p_plant)
        -> (x_next, a_next, f_act, alpha_used)

``x = [eta (6); nu (6); x_r (n_r)]``. Per step: the basin plant's actuator step, then one
classical RK4 step (`gnc.models.integrators.rk4_stage`) of ``[x; t]`` with ``t_dot = 1``, so the
wave loads are evaluated at the stage times ``t, t + h/2, t + h/2, t + h`` and stage poses,
the thrust and ``env`` held (zero-order hold, as in the basin plant). With no waves and no
fluid memory the hull state follows the basin plant's step exactly (the same operations).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from gnc.errors import ArgumentError, DimensionError, check_positive
from gnc.models.actuators import ACTUATOR_LAYOUT
from gnc.models.hull_params import hull_parameter_size
from gnc.models.integrators import rk4_stage
from gnc.models.parametric import parametric_dynamics
from gnc.plant import actuator_state_size, actuator_step, external_load

__all__ = [
    "FluidMemoryMatrices",
    "hifi_dynamics_function",
    "hifi_step_function",
    "memory_matrices",
]


class FluidMemoryMatrices:
    """``(A_r (n, n), B_r (n, 6), C_r (6, n))`` of a fluid-memory model, checked (NumPy).

    Built from any object with ``Ar``, ``Br``, ``Cr`` attributes (`gnc.hydro.fluid_memory`'s
    ``FluidMemory``) by `memory_matrices`.
    """

    __slots__ = ("Ar", "Br", "Cr")

    def __init__(self, Ar: object, Br: object, Cr: object) -> None:
        Ar = np.atleast_2d(np.asarray(Ar, dtype=float))
        n = Ar.shape[0] if Ar.size else 0
        Ar = Ar.reshape(n, n)
        Br = np.asarray(Br, dtype=float).reshape(n, 6) if n else np.zeros((0, 6))
        Cr = np.asarray(Cr, dtype=float).reshape(6, n) if n else np.zeros((6, 0))
        for name, m in (("Ar", Ar), ("Br", Br), ("Cr", Cr)):
            if not np.all(np.isfinite(m)):
                raise ArgumentError(f"fluid memory {name} must be finite")
        if n and np.max(np.linalg.eigvals(Ar).real) >= 0.0:
            raise ArgumentError("fluid memory Ar must be Hurwitz (all eigenvalues in Re < 0)")
        self.Ar, self.Br, self.Cr = Ar, Br, Cr

    @property
    def n(self) -> int:
        """Number of fluid-memory states."""
        return int(self.Ar.shape[0])


def memory_matrices(memory: Any | None) -> FluidMemoryMatrices:
    """`FluidMemoryMatrices` of a ``FluidMemory`` (``None``: no memory, ``n = 0``)."""
    if memory is None:
        return FluidMemoryMatrices(np.zeros((0, 0)), np.zeros((0, 6)), np.zeros((6, 0)))
    if isinstance(memory, FluidMemoryMatrices):
        return memory
    try:
        Ar, Br, Cr = memory.Ar, memory.Br, memory.Cr
    except AttributeError:
        raise ArgumentError(
            f"memory must have Ar, Br, Cr (a FluidMemory), got {type(memory).__name__}"
        ) from None
    n = int(np.shape(Ar)[0]) if np.size(Ar) else 0
    if np.shape(Br) != (n, 6) or np.shape(Cr) != (6, n):
        raise DimensionError(
            f"fluid memory Br must be ({n}, 6) and Cr (6, {n}), got {np.shape(Br)}, {np.shape(Cr)}"
        )
    return FluidMemoryMatrices(Ar, Br, Cr)


def _check_wave_load(wave_load: ca.Function | None) -> None:
    if wave_load is None:
        return
    if not isinstance(wave_load, ca.Function):
        raise ArgumentError(f"wave_load must be a casadi.Function, got {type(wave_load).__name__}")
    sizes = [int(wave_load.numel_in(i)) for i in range(wave_load.n_in())]
    if sizes != [1, 6] or wave_load.n_out() < 1 or int(wave_load.numel_out(0)) != 6:
        raise DimensionError(
            f"wave_load must be (t (1), eta (6)) -> tau_wave (6), got {wave_load.name()} "
            f"with inputs {sizes}"
        )


def hifi_dynamics_function(
    name: str,
    *,
    memory: Any | None = None,
    wave_load: ca.Function | None = None,
    C_coupling: object | None = None,
) -> ca.Function:
    """``<name>_plant_hifi_dynamics(x, tau, nu_c, p_hull) -> x_dot`` of ``x = [eta; nu; x_r; t]``.

    Parameters
    ----------
    name : str
        Vessel name (the prefix of the Function).
    memory : FluidMemory or None
        Fluid memory (``Ar``, ``Br``, ``Cr``); ``None``: none.
    wave_load : casadi.Function or None
        ``(t [s], eta (6) NED pose) -> tau_wave (6) [N, N m, body]``; ``None``: calm water.
    C_coupling : (6, 6) array_like or None
        Restoring coupling ``C_c`` added to the potential restoring (its diagonal must be zero:
        the diagonal is ``p_hull``'s); ``None``: none.

    Returns
    -------
    casadi.Function
        Ports ``x`` (13 + n_r: the hull state, the fluid-memory state and the time),
        ``tau`` (6, body), ``nu_c`` (3, NED current [m/s]), ``p_hull``; ``x_dot`` with
        ``t_dot = 1``. Never inlined, so a step calls one copy of the wave loads per stage.
    """
    mem = memory_matrices(memory)
    _check_wave_load(wave_load)
    Cc = np.zeros((6, 6)) if C_coupling is None else np.asarray(C_coupling, dtype=float)
    if Cc.shape != (6, 6) or not np.all(np.isfinite(Cc)):
        raise DimensionError(f"C_coupling must be a finite (6, 6) array, got {Cc.shape}")
    if np.any(np.diag(Cc) != 0.0):
        raise ArgumentError("C_coupling must have a zero diagonal (the diagonal is p_hull's G)")
    nr = mem.n
    base = parametric_dynamics(name, 6)
    x = ca.SX.sym("x", 13 + nr)
    tau = ca.SX.sym("tau", 6)
    nu_c = ca.SX.sym("nu_c", 3)
    p = ca.SX.sym("p_hull", hull_parameter_size())
    eta, nu, xr, t = x[0:6], x[6:12], x[12 : 12 + nr], x[12 + nr]
    load = tau
    if nr:
        load = load - ca.DM(mem.Cr) @ xr
    if np.any(Cc != 0.0):
        load = load - ca.DM(Cc) @ eta
    if wave_load is not None:
        load = load + wave_load(t, eta)
    parts = [base(x[0:12], load, nu_c, p)]
    if nr:
        parts.append(ca.DM(mem.Ar) @ xr + ca.DM(mem.Br) @ nu)
    parts.append(ca.SX(1.0))
    return ca.Function(
        f"{name}_plant_hifi_dynamics",
        [x, tau, nu_c, p],
        [ca.vertcat(*parts)],
        ["x", "tau", "nu_c", "p_hull"],
        ["x_dot"],
        {"never_inline": True},
    )


def hifi_step_function(
    params: Any,
    plant_dt: float,
    *,
    memory: Any | None = None,
    wave_load: ca.Function | None = None,
    C_coupling: object | None = None,
    suffix: str = "",
) -> ca.Function:
    """``<vessel>_plant_hifi_step[<suffix>]``: actuators, then one RK4 step of the hifi hull.

    Parameters
    ----------
    params : VesselParams
        The vessel (its thruster layout orders ``a`` and ``f_cmd``).
    plant_dt : float
        Step ``h`` [s].
    memory, wave_load, C_coupling
        As `hifi_dynamics_function`.
    suffix : str
        Appended to the Function's name (a bundle holding several sea states keeps them apart).

    Returns
    -------
    casadi.Function
        ``(x, a, t, f_cmd, alpha_cmd, alpha_given, env, p_plant) -> (x_next, a_next, f_act,
        alpha_used)``; ``x`` has ``12 + n_r`` entries, ``t`` is the time of the step start [s],
        the other ports are the basin step's (`gnc.plant.basin_step_function`).
    """
    plant_dt = check_positive("plant_dt", plant_dt)
    f = hifi_dynamics_function(
        params.name, memory=memory, wave_load=wave_load, C_coupling=C_coupling
    )
    nr = int(f.numel_in(0)) - 13
    nf = sum(t.n_forces for t in params.thrusters)
    n_az = sum(t.kind == "azimuth" for t in params.thrusters)
    nh = hull_parameter_size()
    n_p = nh + 6 * nf + len(ACTUATOR_LAYOUT) * len(params.thrusters)
    x = ca.SX.sym("x", 12 + nr)
    a = ca.SX.sym("a", actuator_state_size(params))
    t = ca.SX.sym("t", 1)
    f_cmd = ca.SX.sym("f_cmd", nf)
    alpha_cmd = ca.SX.sym("alpha_cmd", n_az)
    alpha_given = ca.SX.sym("alpha_given", 1)
    env = ca.SX.sym("env", 8)
    p = ca.SX.sym("p_plant", n_p)
    B6 = ca.reshape(p[nh : nh + 6 * nf], 6, nf)
    a_next, f_act, alpha_used = actuator_step(
        params, a, f_cmd, alpha_cmd, alpha_given, p[nh + 6 * nf :]
    )
    load, nu_c = external_load(env, x[5], 6)
    xt_next = rk4_stage(f, ca.vertcat(x, t), (B6 @ f_act + load, nu_c, p[0:nh]), plant_dt)
    return ca.Function(
        f"{params.name}_plant_hifi_step{suffix}",
        [x, a, t, f_cmd, alpha_cmd, alpha_given, env, p],
        [xt_next[0 : 12 + nr], a_next, f_act, alpha_used],
        ["x", "a", "t", "f_cmd", "alpha_cmd", "alpha_given", "env", "p_plant"],
        ["x_next", "a_next", "f_act", "alpha_used"],
    )
