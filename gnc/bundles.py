"""The vessel bundle: every run-time artefact of one vessel configuration, in one library.

One place gathers what the simulation harness and the hardware loop load: the plant RK4 steps
(6 and 3 DOF), the observers, the control laws and the allocators, the fused control ticks
(per observer) and the simulation periods built on them (`gnc.tick`), with
the data their NumPy wrappers need (thruster layout, EKF noise, rates, gains, tick layouts) in
the typed bundle contract (`gnc.rt.manifest.Manifest`), so that a consumer needs neither
CasADi nor the fleet files.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import chi2

from gnc import allocation, control, observers
from gnc.allocation.config import DynamicConfig
from gnc.allocation.layout import configuration_matrix, layout_meta
from gnc.codegen import Bundle
from gnc.design.gains import ControllerGains, default_gains, dumps_gains
from gnc.errors import ArgumentError, ParameterError, check_positive
from gnc.models import VesselModel, VesselParams, rk4
from gnc.observers.noise import load_ekf_noise
from gnc.plant import actuator_state_size, basin_step_function, plant_parameter_layout
from gnc.rt.manifest import (
    EkfRecord,
    Manifest,
    MpcRecord,
    PlantRecord,
    ThrusterLayout,
    TickLayout,
)
from gnc.rt.modes import Mode
from gnc.tick import (
    OBSERVER_STATE_SIZE,
    basin_period_function,
    control_tick_function,
    observe_function,
    sim_period_function,
    tick_layout,
)

__all__ = ["DEFAULT_DYNAMIC_ALLOCATOR", "vessel_bundle"]

#: Dynamic-allocator options of the vessel bundle: a thruster force rate of 2 N/s (full
#: range of a 1 N lab thruster in 0.5 s; skadipy's 0.5 N/s lags a 50 Hz DP loop so much that
#: the small, light vessels lose yaw stability), and the CLF regularisation that rate needs
#: (``U dt < 2 zeta``).
DEFAULT_DYNAMIC_ALLOCATOR: tuple[tuple[str, float], ...] = (
    ("default_rate_limit_N_s", 2.0),
    ("zeta", 0.05),
)


def _check_gains(gains: ControllerGains, params: VesselParams, control_dt: float) -> None:
    """Refuse gains of another vessel or designed for another controller rate (one line)."""
    where = f"gains {gains.source!r}" if gains.source else "gains"
    if gains.vessel != params.name:
        raise ParameterError(f"{where}: vessel is {gains.vessel!r}, not {params.name!r}")
    if abs(gains.controller_rate_hz * control_dt - 1.0) > 1e-9:
        raise ParameterError(
            f"{where}: controller_rate_hz is {gains.controller_rate_hz:g} Hz, the bundle's "
            f"control_dt {control_dt:g} s runs at {1.0 / control_dt:g} Hz"
        )


def vessel_bundle(
    params: VesselParams,
    *,
    plant_dt: float = 0.01,
    control_dt: float = 0.02,
    gains: ControllerGains | None = None,
    allocator: tuple[tuple[str, float], ...] = DEFAULT_DYNAMIC_ALLOCATOR,
    feedforward: bool = True,
    hydro: object | None = None,
    n_waves: int = 500,
    fluid_memory: object | None = None,
    mpc: object | None = None,
) -> Bundle:
    """Bundle of one vessel: plant, observers, controllers and allocators.

    Parameters
    ----------
    params : VesselParams
    plant_dt : float
        Plant RK4 step [s] (``<vessel>_rk4_step``, ``<vessel>_3dof_rk4_step``).
    control_dt : float
        Controller, observer and allocator sample time [s]; a whole multiple of ``plant_dt``.
    gains : ControllerGains, optional
        Default: designed for this vessel by `gnc.design.default_gains`. Gains read from a
        file (`gnc.design.load_gains`, ``gnc codegen --gains FILE``) must be this vessel's and
        designed at ``1 / control_dt``; the manifest records the file's SHA-256.
    allocator : tuple of (name, value)
        Options of the dynamic allocator (`gnc.allocation.DynamicConfig`), besides ``dt``.
    feedforward : bool
        DP PID with the reference feed-forward ``M nu_d_dot + D nu_d`` (default); ``False`` is
        the lab's published configuration (PID alone).
    hydro : HydroDatabase, optional
        Adds the high-fidelity plant tier (`gnc.plant_hifi.hifi_functions`): a ``"hifi"``
        period per tick (`gnc.hifi_period`) for any sea of up to ``n_waves`` components
        (an input of the period), and its record ``meta.hifi``
        (`gnc.rt.manifest.HifiRecord`).
    n_waves : int
        Wave components of the hifi tier.
    fluid_memory : FluidMemory, optional
        The database's fluid memory (`gnc.hydro.fluid_memory`); ``None``: none.
    mpc : MpcConfig, optional
        An MPC bundle (`gnc.mpc.MpcConfig`, its ``dt`` the control period): the MPC
        ``<vessel>_3dof_mpc_<variant>`` (`gnc.mpc.mpc_functions`) and, in place of the PID
        ticks, the MPC ticks ``<vessel>_3dof_tick_<observer>_mpc`` (`gnc.tick_mpc`: every
        mode plus ``mpc``) with their periods; recorded in ``meta.mpc``
        (`gnc.rt.manifest.MpcRecord`). The bundle is named ``<vessel>_mpc``. ``None``: the
        vessel bundle without MPC.

    Returns
    -------
    Bundle
        ``meta`` is a complete vessel `gnc.rt.manifest.Manifest`: ``vessel``,
        ``display_name``, ``plant_dt``, ``control_dt``,
        ``layout`` (3 DOF, `gnc.allocation.layout_meta`), ``B6`` (6 DOF configuration matrix),
        ``ekf`` (``Q``, ``R_pose``, ``P0``, ``gate_probability``), ``ticks`` (per control
        tick `gnc.tick.tick_layout` and its simulation periods ``period``: ``"6"`` / ``"3"``
        (ideal plant of that DOF) or ``"basin"`` (`gnc.tick.basin_period_function`) -> name),
        ``plant`` (the basin plant: its step's name, actuator state size, ``p_plant`` layout),
        ``modes`` (multiplexer mode codes, `gnc.rt.modes.Mode.codes`), ``gains_toml`` (the
        complete gains, `gnc.design.dumps_gains`) and ``gains_file_sha256`` (of the gains
        file, ``None`` for designed defaults; `gnc.rt.gainsfile.check_library_gains`).
    """
    plant_dt = check_positive("plant_dt", plant_dt)
    control_dt = check_positive("control_dt", control_dt)
    ratio = control_dt / plant_dt
    if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
        raise ArgumentError(
            f"control_dt = {control_dt} s must be a whole multiple of plant_dt = {plant_dt} s"
        )
    if gains is None:
        gains = default_gains(params, controller_rate_hz=1.0 / control_dt)
    _check_gains(gains, params, control_dt)
    plant6 = rk4(VesselModel(params, dof=6), plant_dt)
    plant3 = rk4(VesselModel(params, dof=3), plant_dt)
    functions = [
        plant6,
        plant3,
        *observers.bundle_functions(params, dt=control_dt),
        *control.bundle_functions(params, gains=gains, dt=control_dt, feedforward=feedforward),
        *allocation.bundle_functions(
            params, dt=control_dt, dynamic=DynamicConfig(dt=control_dt, **dict(allocator))
        ),
    ]
    noise = load_ekf_noise(params, dof=3, dt=control_dt, bias=False)
    gate = float(chi2.ppf(noise.gate_probability, 3)) if noise.gate_probability < 1 else np.inf
    by_name = {f.name(): f for f in functions}
    prefix = f"{params.name}_3dof"
    observer_noise = {"Q": noise.Q, "R_pose": noise.R_pose, "gate": gate}
    mpc_record = None
    if mpc is None:
        ticks = [
            control_tick_function(by_name, prefix, observer=obs, **observer_noise)
            for obs in OBSERVER_STATE_SIZE
        ]
    else:
        ticks, mpc_record = _mpc_ticks(params, mpc, control_dt, by_name, functions, observer_noise)
    observes = [
        observe_function(by_name, prefix, observer=obs, **observer_noise)
        for obs in OBSERVER_STATE_SIZE
    ]
    steps = round(ratio)
    B6 = configuration_matrix(params, 6)
    B3 = configuration_matrix(params, 3)
    plants = {6: (plant6, B6), 3: (plant3, B3)}
    basin_step = basin_step_function(params, plant_dt)
    functions.append(basin_step)
    hifi = None
    if hydro is not None:
        from gnc.hifi_period import hifi_period_function
        from gnc.plant_hifi import hifi_functions

        hifi = hifi_functions(params, plant_dt, hydro, n_waves=n_waves, memory=fluid_memory)
        functions += [hifi[0], hifi[2]]
    tick_meta = {}
    for tick, observe in zip(ticks, observes, strict=True):
        periods = {
            str(dof): sim_period_function(tick, plant, B, steps)
            for dof, (plant, B) in plants.items()
        }
        periods["basin"] = basin_period_function(tick, basin_step, params, steps)
        if hifi is not None:
            periods["hifi"] = hifi_period_function(
                tick, hifi[0], params, steps, plant_dt, coefficients=hifi[1]
            )
        functions += [tick, observe, *periods.values()]
        tick_meta[tick.name()] = TickLayout(
            **tick_layout(tick),
            period={key: f.name() for key, f in periods.items()},
            observe=observe.name(),
        )
    sd0 = np.full(6, 0.1)
    meta = Manifest(
        vessel=params.name,
        display_name=params.display_name,
        plant_dt=plant_dt,
        control_dt=control_dt,
        layout=ThrusterLayout.from_json(layout_meta(params, 3)),
        B6=B6,
        ticks=tick_meta,
        modes=Mode.codes(),
        ekf=EkfRecord(
            Q=np.asarray(noise.Q, dtype=float),
            R_pose=np.asarray(noise.R_pose, dtype=float),
            P0=np.diag(sd0**2),
            gate_probability=float(noise.gate_probability),
            gate=float(gate) if np.isfinite(gate) else None,
        ),
        gains_toml=dumps_gains(gains),
        gains_file_sha256=gains.file_sha256,
        feedforward=bool(feedforward),
        plant=PlantRecord(
            basin_step=basin_step.name(),
            actuator_state_size=actuator_state_size(params),
            p_layout=plant_parameter_layout(params),
        ),
        mpc=mpc_record,
        hifi=None if hifi is None else hifi[3],
    ).require_vessel(f"vessel_bundle({params.name})")
    name = params.name if mpc is None else f"{params.name}_mpc"
    return Bundle(name, functions, params=params, meta=meta)


def _mpc_ticks(
    params: VesselParams,
    config: object,
    control_dt: float,
    by_name: dict,
    functions: list,
    observer_noise: dict,
) -> tuple[list, MpcRecord]:
    """The MPC ticks of an MPC bundle, per observer, and its manifest record; the MPC
    Function is appended to ``functions`` (and ``by_name``)."""
    from gnc.mpc import mpc_functions
    from gnc.tick_mpc import mpc_tick_function

    if abs(float(config.dt) - control_dt) > 1e-12:  # type: ignore[attr-defined]
        raise ParameterError(
            f"the MPC's dt {config.dt:g} s is not the bundle's control_dt {control_dt:g} s"  # type: ignore[attr-defined]
        )
    prefix = f"{params.name}_3dof"
    name = f"{prefix}_mpc_{config.variant}"  # type: ignore[attr-defined]
    mpc_fn = mpc_functions(params, config)[name]
    functions.append(mpc_fn)
    by_name[name] = mpc_fn
    ticks = [
        mpc_tick_function(
            by_name,
            prefix,
            params,
            observer=obs,
            horizon=int(config.N),  # type: ignore[attr-defined]
            dt=control_dt,
            fallback_on_cap=config.solver != "rti",  # type: ignore[attr-defined]
            disturbance_T=float(config.disturbance_T),  # type: ignore[attr-defined]
            **observer_noise,
        )
        for obs in OBSERVER_STATE_SIZE
    ]
    record = MpcRecord(
        function=name,
        variant=config.variant,  # type: ignore[attr-defined]
        horizon=int(config.N),  # type: ignore[attr-defined]
        dt=float(config.dt),  # type: ignore[attr-defined]
        n_w=int(mpc_fn.numel_in("w")),
        config=config.to_table(),  # type: ignore[attr-defined]
    )
    return ticks, record

