"""The high-fidelity plant: the basin plant plus wave loads and fluid memory, as one step.

The basin plant (`gnc.plant`) integrates the actuators and a parametric hull under the
allocated thrust and the scenario's loads. This tier adds what a sea does to the hull, in the
Cummins form of the 6 DOF equations (Fossen 2021, sec. 5.4 and 10.2)::

    (M_RB + A_inf) nu_dot + C_RB(nu) nu + C_A(nu_r) nu_r + D(nu_r) nu_r + mu + g(eta)
        + C_c eta = tau_thr + tau_env + tau_wave(t, eta) + tau_wind(eta, nu)
    mu = C_r x_r,   x_r_dot = A_r x_r + B_r nu          (fluid memory, `gnc.hydro.fluid_memory`)

- the hull terms are the parametric hull's (`gnc.models.parametric`, the same function as the
  basin plant, its matrices in ``p_plant``, packed by `gnc.sim.hifi_inputs.hifi_plant_vector`
  from the library's `gnc.rt.manifest.HifiRecord`); see "Hull" below;
- ``C_c`` is the off-diagonal part of the database's hydrostatic stiffness (e.g. heave-pitch),
  folded in as a constant (the diagonal is the potential restoring ``g(eta)`` of ``p_hull``);
- ``tau_wave(t, eta)`` [N, N m, body]: first-order loads, mean and slowly varying (Newman)
  drift of the sea's components, with the arithmetic of `gnc.hydro.loads.WaveLoadModel`
  (the NumPy oracle). The sea is an input vector ``wave`` (`gnc.sim.hifi_inputs.wave_vector`:
  components and their frequency-interpolated tables, up to ``n_waves`` components), so one
  library serves every sea state; the tables are interpolated in relative heading once per
  control period (`wave_coefficient_function`, heading held over the period) and the loads
  evaluated at every RK4 stage (`wave_load_expr`, blocks of components looped in the C);
- ``A_r, B_r, C_r`` are folded in as constants (``None``: no fluid memory, ``n_r = 0``);
- ``tau_wind`` [N, N, N m in surge, sway, yaw]: a steady wind with constant coefficients
  (`gnc.hydro.wind.wind_load`, relative to the hull's velocity, at every RK4 stage), from the
  input ``wind = [V_w, beta_w, k_x, k_y, k_n]`` (zero: no wind).

Hull: the hydrodynamics belong to one loading condition, so the plant is that hull, not the
controllers' model of the fleet vessel:

- ``A_inf`` is the one estimated by the fluid-memory fit itself
  (``fit_fluid_memory(db, a_inf="estimate")``, `hifi_bundle_inputs`): the constant that makes
  ``A(w)`` Kramers-Kronig consistent with ``B(w)``, so the memory and the mass matrix agree.
  On CSAD: 60 states, every pair (couplings heave-pitch, sway-roll-yaw included) within 2 %
  of ``A(w)``, ``B(w)``, passive at every frequency. (The lab file's ``MA`` as ``A_inf`` left
  heave 5 % off and the model not passive; its heave-pitch couplings had to be dropped.)
- ``M_RB`` is the database's (``HydroDatabase.M_RB``) when it has one: for CSAD the lab
  file's ``MRB``, 127.5 kg, the loading condition (draft T = 0.133 m) of the VERES data. The
  fleet's ``drillship`` (92.7 kg, the controllers' model) is 27 % lighter: the hifi run is a
  real model mismatch, as a basin run is. A database without one (a Capytaine build) keeps
  the fleet vessel's ``M_RB``.
- The viscous damping ``D`` and ``D_quad`` are the scenario's basin plant's (the fleet file's
  shoebox damping, scaled as the basin preset scales it), not the lab file's ``Bv``
  (``HydroDatabase.D_visc``). ``Bv`` is a linearisation for the lab's seakeeping simulator:
  its sway term, 128.8 kg/s, is a cross-flow drag ``0.5 rho C_d L T |v|`` (17.6 kg/s at
  0.1 m/s with ``C_d = 1``) linearised at about 0.7 m/s, far above DP speeds; on the 4-corner
  reference (0.1 m/s) it asks 13 N of sway force of six 1 N thrusters, and the run fails on
  saturation (position RMSE 0.54 m against the reference, 0.02 m with the fleet damping,
  120 s of the test, calm water). The potential damping is the memory's and vanishes as
  ``w -> 0`` (``B(0) = 0``), so nothing is counted twice at low frequency.
- The thrusters, actuators and sensors are the scenario's basin plant's.

Why an input and not constants (measured on CSAD, N = 500, one control period with the passive
tick and two plant steps, gcc -O3, one core): tables as C constants and the loads unrolled:
8.9 MB of C, 196 s to compile per sea state, 1.7 ms per period; tables as an input, loads
unrolled: 2.7 MB, 176 s once, 0.68 ms; blocks of 50 components looped: 0.8 MB, 44 s once (the
tick dominates), 0.49 ms (40x real time at 50 Hz).

The step (`hifi_step_function`) has the basin step's ports, the fluid-memory state appended to
the hull state, the time ``t`` [s] of the step start and the period's wave ports::

    <vessel>_plant_hifi_step(x, a, t, wave_w, wave_c, wind, f_cmd, alpha_cmd, alpha_given, env,
                             p_plant) -> (x_next, a_next, f_act, alpha_used)

``x = [eta (6); nu (6); x_r (n_r)]``. Per step: the basin plant's actuator step, then one
classical RK4 step (`gnc.models.integrators.rk4_stage`) of ``[x; t]`` with ``t_dot = 1``, so the
wave loads are evaluated at the stage times ``t, t + h/2, t + h/2, t + h`` and stage poses,
the thrust and ``env`` held (zero-order hold, as in the basin plant). With no waves and no
fluid memory the hull state follows the basin plant's step (the same operations).
"""

from __future__ import annotations

import logging
from typing import Any

import casadi as ca
import numpy as np

from gnc.errors import ArgumentError, DimensionError, check_positive
from gnc.hydro.wind import WIND_SIZE, wind_load
from gnc.models.actuators import ACTUATOR_LAYOUT
from gnc.models.hull_params import hull_parameter_size
from gnc.models.integrators import rk4_stage
from gnc.models.parametric import parametric_dynamics
from gnc.plant import actuator_state_size, actuator_step, external_load

_log = logging.getLogger(__name__)

__all__ = [
    "FluidMemoryMatrices",
    "hifi_bundle_inputs",
    "hifi_dynamics_function",
    "hifi_functions",
    "hifi_step_function",
    "hifi_wave_load_function",
    "memory_matrices",
    "wave_coefficient_function",
    "wave_load_expr",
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


def _wave_symbols(n_waves: int, n_rows: int, sym=ca.SX) -> tuple:
    """``w = [a; omega; phi; chi; k]`` (5 n) and the held coefficients ``c`` ((n_rows + 2) n)."""
    return sym.sym("wave_w", 5 * n_waves), sym.sym("wave_c", (n_rows + 2) * n_waves)


def wave_coefficient_function(
    name: str,
    *,
    n_waves: int,
    heading: object,
    drift_dofs: tuple[int, ...],
    interpolation: str = "polar",
    qtf: str = "newman",
) -> ca.Function:
    """``<name>_wave_coefficients(psi, wave) -> c``: the tables at the relative headings.

    Per component ``k``: ``beta_k = chi_k - psi`` wrapped onto the closed heading grid, the
    tables of ``wave`` (`gnc.sim.hifi_inputs.wave_vector`) interpolated linearly in heading
    (as `gnc.hydro.loads.WaveLoadModel`), the force RAO as real and imaginary parts, and
    ``cos chi_k``, ``sin chi_k``: ``c = vec([Re X (6); Im X (6); D (nd); cos chi; sin chi])``
    ``((14 + nd) x n``, column-major). With ``qtf="geometric"`` (Standing's QTF,
    `gnc.hydro.loads`) ``D`` is replaced by ``sqrt(max(D, 0))`` and ``sqrt(max(-D, 0))``
    (``2 nd`` rows) of the heading-interpolated drift. Called once per control period (the
    heading held over it: at 0.1 rad/s yaw rate the tables move by 0.002 rad in 20 ms).
    """
    if interpolation not in ("polar", "complex"):
        raise ArgumentError(f"interpolation must be 'polar' or 'complex', got {interpolation!r}")
    _check_qtf(qtf)
    if n_waves < 2:
        raise ArgumentError(f"n_waves must be at least 2, got {n_waves}")
    h = np.asarray(heading, dtype=float)
    nd = len(drift_dofs)
    m = 12 + nd
    psi = ca.MX.sym("psi")
    n_tab = 5 * n_waves + m * n_waves * h.size
    wave = ca.MX.sym("wave", n_tab + WIND_SIZE)  # the period's wave input, the wind last
    chi = wave[3 * n_waves : 4 * n_waves]
    V = wave[5 * n_waves : n_tab]
    lut = ca.interpolant(
        f"{name}_wave_tables",
        "linear",
        [np.arange(n_waves, dtype=float), h],
        m,
        {"lookup_mode": ["exact", "binary"]},
    )
    beta = chi - psi
    beta = beta - 2.0 * np.pi * ca.floor((beta - h[0]) / (2.0 * np.pi))
    pts = ca.horzcat(ca.DM(np.arange(n_waves, dtype=float)), beta).T
    out = lut.map(n_waves, [False, True], [False])(pts, V)  # (m, n)
    # per component: the RAO as real and imaginary parts, cos and sin of the direction
    o, ch = ca.SX.sym("o", m), ca.SX.sym("chi")
    ra, rb = o[0:6], o[6:12]
    re, im = (ra * ca.cos(rb), ra * ca.sin(rb)) if interpolation == "polar" else (ra, rb)
    D = o[12:m]
    if qtf == "geometric":
        D = ca.vertcat(ca.sqrt(ca.fmax(D, 0.0)), ca.sqrt(ca.fmax(-D, 0.0)))
    conv = ca.Function(
        f"{name}_wave_coefficient_{interpolation}" + ("_geometric" if qtf == "geometric" else ""),
        [o, ch],
        [ca.vertcat(re, im, D, ca.cos(ch), ca.sin(ch))],
    )
    c = conv.map(n_waves)(out, chi.T)
    return ca.Function(
        f"{name}_wave_coefficients", [psi, wave], [ca.vec(c)], ["psi", "wave"], ["wave_c"]
    )


#: Components per unrolled block of the wave load: the generated C loops over blocks (a map),
#: each block's code is straight-line (measured, N = 500 on CSAD: unrolled 0.68 ms per period
#: and 176 s of gcc, one call per component 0.91 ms, blocks of 50 in between).
_BLOCK = 50


def _check_qtf(qtf: str) -> None:
    if qtf not in ("newman", "geometric"):
        raise ArgumentError(f"qtf must be 'newman' or 'geometric', got {qtf!r}")


def _drift_rows(nd: int, qtf: str) -> int:
    """Drift rows of the coefficients per component: ``D`` or ``sqrt(D+), sqrt(D-)``."""
    return 2 * nd if qtf == "geometric" else nd


def _block_size(n: int) -> int:
    return max(b for b in range(1, min(n, _BLOCK) + 1) if n % b == 0)


def _block_function(nd: int, nb: int, qtf: str = "newman") -> ca.Function:
    """Sums over a block of ``nb`` components at ``(t, x, y)``: ``[tau_wf (6); sum D A (nd);
    sum D B (nd); sum A; sum B]``, ``A = a cos theta``, ``B = a sin theta``; geometric QTF:
    ``[tau_wf; sum P A; sum P B; sum M A; sum M B]`` (``P = sqrt(D+)``, ``M = sqrt(D-)``)."""
    nq = _drift_rows(nd, qtf)
    t, x, y = ca.SX.sym("t"), ca.SX.sym("x"), ca.SX.sym("y")
    W = ca.SX.sym("w", 5, nb)  # rows a, omega, phi, chi (unused: cos, sin are in c), k
    C = ca.SX.sym("c", 14 + nq, nb)
    th = W[1, :] * t - W[4, :] * (x * C[12 + nq, :] + y * C[13 + nq, :]) + W[2, :]
    A, B = (W[0, :] * ca.cos(th)).T, (W[0, :] * ca.sin(th)).T
    tau_wf = C[0:6, :] @ A - C[6:12, :] @ B
    if qtf == "geometric":
        P, M = C[12 : 12 + nd, :], C[12 + nd : 12 + nq, :]
        out = ca.vertcat(tau_wf, P @ A, P @ B, M @ A, M @ B)
        return ca.Function(f"hifi_wave_block_geometric_{nd}_{nb}", [t, x, y, W, C], [out])
    D = C[12 : 12 + nd, :]
    out = ca.vertcat(tau_wf, D @ A, D @ B, ca.sum1(A), ca.sum1(B))
    return ca.Function(f"hifi_wave_block_{nd}_{nb}", [t, x, y, W, C], [out])


def wave_load_expr(
    t: ca.SX, eta: ca.SX, w: ca.SX, c: ca.SX, n_waves: int, drift_dofs: tuple[int, ...],
    qtf: str = "newman",
) -> tuple[ca.SX, ca.SX, ca.SX]:
    """``(tau_wave, tau_wf, tau_2)`` (6 each, body [N, N m]) at ``t`` and pose ``eta``.

    First order ``tau_wf = sum_k a_k (Re X_k cos theta_k - Im X_k sin theta_k)``; second order
    (mean plus Newman slow drift) ``tau_2 = (sum D A) (sum A) + (sum D B) (sum B)`` with
    ``A_k = a_k cos theta_k``, ``B_k = a_k sin theta_k`` (`gnc.hydro.loads`; geometric QTF:
    ``(sum P A)^2 + (sum P B)^2 - (sum M A)^2 - (sum M B)^2``), ``theta_k =
    omega_k t - k_k (x cos chi_k + y sin chi_k) + phi_k``; ``w``, ``c`` as
    `wave_coefficient_function`. The per-component terms are one small Function mapped over
    the components (a loop in the generated C, not ``n`` unrolled copies), summed by the map.
    """
    n, nd = n_waves, len(drift_dofs)
    W = ca.reshape(w, n, 5).T
    C = ca.reshape(c, 14 + _drift_rows(nd, qtf), n)
    nb = _block_size(n)
    total = _block_function(nd, nb, qtf).map(n // nb, [True, True, True, False, False], [True])
    s = total(t, eta[0], eta[1], W, C)
    tau_wf = s[0:6]
    rows = [ca.MX(0.0)] * 6 if isinstance(s, ca.MX) else [ca.SX(0.0)] * 6
    for r, i in enumerate(drift_dofs):
        if qtf == "geometric":
            pa, pb, ma, mb = (s[6 + q * nd + r] for q in range(4))
            rows[int(i)] = pa * pa + pb * pb - ma * ma - mb * mb
        else:
            rows[int(i)] = s[6 + r] * s[6 + 2 * nd] + s[6 + nd + r] * s[7 + 2 * nd]
    tau_2 = ca.vertcat(*rows)
    return tau_wf + tau_2, tau_wf, tau_2


def hifi_wave_load_function(
    name: str,
    *,
    n_waves: int,
    heading: object,
    drift_dofs: tuple[int, ...],
    interpolation: str = "polar",
    qtf: str = "newman",
) -> ca.Function:
    """``<name>_hifi_wave_load(t, eta, wave) -> (tau_wave, tau_wf, tau_2)``: the plant's wave
    load at one instant (coefficients at ``eta[5]``), for logs and tests."""
    coef = wave_coefficient_function(
        name, n_waves=n_waves, heading=heading, drift_dofs=drift_dofs,
        interpolation=interpolation, qtf=qtf,
    )  # fmt: skip
    t = ca.MX.sym("t")
    eta = ca.MX.sym("eta", 6)
    wave = ca.MX.sym("wave", int(coef.numel_in("wave")))
    c = coef(eta[5], wave)
    outs = wave_load_expr(t, eta, wave[0 : 5 * n_waves], c, n_waves, drift_dofs, qtf)
    return ca.Function(
        f"{name}_hifi_wave_load",
        [t, eta, wave],
        list(outs),
        ["t", "eta", "wave"],
        ["tau_wave", "tau_wf", "tau_2"],
    )


def hifi_dynamics_function(
    name: str,
    *,
    n_waves: int = 0,
    drift_dofs: tuple[int, ...] = (),
    memory: Any | None = None,
    C_coupling: object | None = None,
    qtf: str = "newman",
) -> ca.Function:
    """``<name>_plant_hifi_dynamics(x, tau, nu_c, p_hull, wave_w, wave_c, wind) -> x_dot``.

    Parameters
    ----------
    name : str
        Vessel name (the prefix of the Function).
    n_waves : int
        Wave components (0: calm water, no wave ports' contents used).
    drift_dofs : tuple of int
        DOFs with drift loads.
    memory : FluidMemory or None
        Fluid memory (``Ar``, ``Br``, ``Cr``); ``None``: none.
    C_coupling : (6, 6) array_like or None
        Restoring coupling ``C_c`` added to the potential restoring (its diagonal must be zero:
        the diagonal is ``p_hull``'s); ``None``: none.

    Returns
    -------
    casadi.Function
        ``x = [eta; nu; x_r; t]`` (13 + n_r), ``tau`` (6, body), ``nu_c`` (3, NED current
        [m/s]), ``p_hull``, the wave ports of `wave_load_expr`; ``x_dot`` with ``t_dot = 1``.
        Never inlined, so a step holds one copy of the wave loads and calls it per stage.
    """
    mem = memory_matrices(memory)
    Cc = np.zeros((6, 6)) if C_coupling is None else np.asarray(C_coupling, dtype=float)
    if Cc.shape != (6, 6) or not np.all(np.isfinite(Cc)):
        raise DimensionError(f"C_coupling must be a finite (6, 6) array, got {Cc.shape}")
    if np.any(np.diag(Cc) != 0.0):
        raise ArgumentError("C_coupling must have a zero diagonal (the diagonal is p_hull's G)")
    nr = mem.n
    base = parametric_dynamics(name, 6)
    x = ca.MX.sym("x", 13 + nr)
    tau = ca.MX.sym("tau", 6)
    nu_c = ca.MX.sym("nu_c", 3)
    p = ca.MX.sym("p_hull", hull_parameter_size())
    _check_qtf(qtf)
    w, c = _wave_symbols(n_waves, 12 + _drift_rows(len(drift_dofs), qtf), ca.MX)
    wind = ca.MX.sym("wind", WIND_SIZE)
    eta, nu, xr, t = x[0:6], x[6:12], x[12 : 12 + nr], x[12 + nr]
    X_w, Y_w, N_w = wind_load(wind, eta[5], nu[0], nu[1])
    z = ca.MX(0.0)
    load = tau + ca.vertcat(X_w, Y_w, z, z, z, N_w)
    if nr:
        load = load - ca.DM(mem.Cr) @ xr
    if np.any(Cc != 0.0):
        load = load - ca.DM(Cc) @ eta
    if n_waves:
        load = load + wave_load_expr(t, eta, w, c, n_waves, drift_dofs, qtf)[0]
    parts = [base(x[0:12], load, nu_c, p)]
    if nr:
        parts.append(ca.DM(mem.Ar) @ xr + ca.DM(mem.Br) @ nu)
    parts.append(ca.MX(1.0))
    return ca.Function(
        f"{name}_plant_hifi_dynamics",
        [x, tau, nu_c, p, w, c, wind],
        [ca.vertcat(*parts)],
        ["x", "tau", "nu_c", "p_hull", "wave_w", "wave_c", "wind"],
        ["x_dot"],
        {"never_inline": True},
    )


def hifi_step_function(
    params: Any,
    plant_dt: float,
    *,
    n_waves: int = 0,
    drift_dofs: tuple[int, ...] = (),
    memory: Any | None = None,
    C_coupling: object | None = None,
    qtf: str = "newman",
) -> ca.Function:
    """``<vessel>_plant_hifi_step``: actuators, then one RK4 step of the hifi hull.

    Parameters
    ----------
    params : VesselParams
        The vessel (its thruster layout orders ``a`` and ``f_cmd``).
    plant_dt : float
        Step ``h`` [s].
    n_waves, drift_dofs, memory, C_coupling, qtf
        As `hifi_dynamics_function` (``qtf``: ``"newman"`` or ``"geometric"``, the
        off-diagonal QTF of the slowly varying drift, `gnc.hydro.loads`).

    Returns
    -------
    casadi.Function
        ``(x, a, t, wave_w, wave_c, wind, f_cmd, alpha_cmd, alpha_given, env, p_plant) ->
        (x_next, a_next, f_act, alpha_used)``; ``x`` has ``12 + n_r`` entries, ``t`` is the
        time of the step start [s], ``wave_w`` / ``wave_c`` the components and the coefficients
        of the period (`wave_coefficient_function`), ``wind`` `gnc.hydro.wind`'s vector, the
        other ports are the basin step's.
    """
    plant_dt = check_positive("plant_dt", plant_dt)
    f = hifi_dynamics_function(
        params.name, n_waves=n_waves, drift_dofs=drift_dofs, memory=memory, C_coupling=C_coupling,
        qtf=qtf,
    )  # fmt: skip
    nr = int(f.numel_in(0)) - 13
    nf = sum(t.n_forces for t in params.thrusters)
    n_az = sum(t.kind == "azimuth" for t in params.thrusters)
    nh = hull_parameter_size()
    n_p = nh + 6 * nf + len(ACTUATOR_LAYOUT) * len(params.thrusters)
    x = ca.SX.sym("x", 12 + nr)
    a = ca.SX.sym("a", actuator_state_size(params))
    t = ca.SX.sym("t", 1)
    w, c = _wave_symbols(n_waves, 12 + _drift_rows(len(drift_dofs), qtf))
    wind = ca.SX.sym("wind", WIND_SIZE)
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
    xt_next = rk4_stage(f, ca.vertcat(x, t), (B6 @ f_act + load, nu_c, p[0:nh], w, c, wind),
                         plant_dt)
    return ca.Function(
        f"{params.name}_plant_hifi_step",
        [x, a, t, w, c, wind, f_cmd, alpha_cmd, alpha_given, env, p],
        [xt_next[0 : 12 + nr], a_next, f_act, alpha_used],
        ["x", "a", "t", "wave_w", "wave_c", "wind", "f_cmd", "alpha_cmd", "alpha_given", "env",
         "p_plant"],
        ["x_next", "a_next", "f_act", "alpha_used"],
    )


def hifi_functions(
    params: Any,
    plant_dt: float,
    db: Any,
    *,
    n_waves: int = 500,
    memory: Any | None = None,
    interpolation: str = "polar",
    qtf: str = "newman",
) -> tuple[ca.Function, ca.Function, ca.Function, Any]:
    """The hifi tier of a vessel bundle for one hydrodynamic database (module docstring).

    Parameters
    ----------
    params : VesselParams
        The vessel (rigid body, viscous damping, thrusters: the scenario's basin plant).
    plant_dt : float
        Plant step [s].
    db : HydroDatabase
        The hull's database (`gnc.hydro.database`): its headings (a full circle), drift DOFs,
        hydrostatic stiffness (off-diagonal part folded in as ``C_coupling``), rigid body
        ``M_RB`` and, without ``memory``, its ``A_inf``.
    n_waves : int
        Most wave components a sea may have (a smaller sea is padded).
    memory : FluidMemory or None
        Fluid memory of the database (`gnc.hydro.fluid_memory.fit_fluid_memory`); its
        ``A_inf`` is the plant's added mass.
    interpolation : {"polar", "complex"}
        Heading interpolation of the force RAO (`gnc.hydro.loads`).
    qtf : {"newman", "geometric"}
        Off-diagonal QTF of the slowly varying drift (`gnc.hydro.loads`).

    Returns
    -------
    (step, coefficients, wave_load, record)
        `hifi_step_function`, `wave_coefficient_function`, `hifi_wave_load_function` and the
        manifest record (`gnc.rt.manifest.HifiRecord`).
    """
    from gnc.hydro.loads import wave_load_model
    from gnc.rt.manifest import HifiRecord
    from gnc.sim.hifi_inputs import database_digest

    if isinstance(n_waves, bool) or not isinstance(n_waves, int) or n_waves < 2:
        raise ArgumentError(f"n_waves must be an integer >= 2, got {n_waves!r}")
    # the database's closed heading grid and drift DOFs, as its wave tables will have them
    probe = wave_load_model(db, _probe_components(db), interpolation=interpolation)
    heading = np.asarray(probe.heading, dtype=float)
    drift_dofs = tuple(int(i) for i in np.flatnonzero(np.any(db.drift != 0.0, axis=(0, 1))))
    C = np.asarray(db.C, dtype=float)
    Cc = C - np.diag(np.diag(C))
    mem = memory_matrices(memory)
    step = hifi_step_function(
        params, plant_dt, n_waves=n_waves, drift_dofs=drift_dofs, memory=mem, C_coupling=Cc,
        qtf=qtf,
    )  # fmt: skip
    kw = {"n_waves": n_waves, "heading": heading, "drift_dofs": drift_dofs, "qtf": qtf}
    coef = wave_coefficient_function(params.name, interpolation=interpolation, **kw)
    load = hifi_wave_load_function(params.name, interpolation=interpolation, **kw)
    a_inf = getattr(memory, "A_inf", None)
    record = HifiRecord(
        step=step.name(),
        n_r=mem.n,
        n_waves=n_waves,
        heading=tuple(float(v) for v in heading),
        drift_dofs=drift_dofs,
        interpolation=interpolation,
        A_inf=np.asarray(db.A_inf if a_inf is None else a_inf, dtype=float),
        C=C,
        M_RB=getattr(db, "M_RB", None),
        a_inf_source="database" if a_inf is None else str(memory.a_inf_source),
        database=f"{db.vessel}: {db.source}",
        database_sha256=database_digest(db),
        qtf=qtf,
    )
    return step, coef, load, record


def _probe_components(db: Any) -> Any:
    from gnc.hydro.seastate import WaveComponents

    w = np.array([db.omega[0]])
    return WaveComponents(amplitude=[0.0], omega=w, phase=[0.0], direction=[0.0], k=w**2 / db.g)


def hifi_bundle_inputs(vessel: str, hydro: str = "") -> dict:
    """``hydro`` and ``fluid_memory`` arguments of `gnc.bundles.vessel_bundle` for a hifi run.

    The database as `gnc.sim.hifi_inputs.load_hydro` finds it (``hydro``: ``"csad"``, a netCDF
    file or ``""`` for the vessel's default), and its fluid memory
    ``fit_fluid_memory(db, a_inf="estimate")`` (every pair, bounded couplings, passive; cached
    by `gnc.hydro.memory_cache.cached_fluid_memory`), whose ``A_inf`` the plant uses.
    """
    from gnc.hydro.memory_cache import cached_fluid_memory
    from gnc.sim.hifi_inputs import load_hydro

    db = load_hydro(vessel, hydro)
    fm = cached_fluid_memory(db, a_inf="estimate")
    if not fm.passivity.passive:
        _log.warning("the fluid memory of %s is not passive on %s", db.vessel,
                     fm.passivity.violations)  # fmt: skip
    return {"hydro": db, "fluid_memory": fm}
