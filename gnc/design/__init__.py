"""Offline controller synthesis: numbers in, frozen result dataclasses out (pure functions).

- `velocity`: PI-RFF velocity-loop gains by LQR, pole placement or bandwidth (continuous and
  discrete at a controller rate).
- `dp`: DP PID gains by bandwidth placement or LQR at zero speed.
- `robustness`: closed-loop poles and step metrics with the plant's M, D off by +-30 %.
- `gains`: the gains of one vessel (`default_gains`) and the TOML gains file
  (`save_gains`, `load_gains`; its schema in `gnc.rt.gainsfile`).
- `poles`: closed-loop poles in words (real poles, complex pairs with zeta and w_n).
"""

from gnc.design.capacity import load_capacity
from gnc.design.dp import (
    DpGains,
    design_dp_lqr,
    design_dp_pid,
    dp_closed_loop,
    dp_plant,
    dp_plant_from_linearization,
)
from gnc.design.gains import (
    ControllerGains,
    LosGains,
    RefFilterGains,
    default_gains,
    dumps_gains,
    load_gains,
    save_gains,
)
from gnc.design.poles import PoleMode, format_poles, pole_modes
from gnc.design.robustness import RobustnessCase, dp_robustness, velocity_robustness
from gnc.design.velocity import (
    VelocityGains,
    design_velocity_bandwidth,
    design_velocity_lqr,
    design_velocity_place,
    mass_damping_from_linearization,
    omega_n_from_bandwidth,
    velocity_error_system,
    velocity_error_system_discrete,
)

__all__ = [
    "ControllerGains",
    "DpGains",
    "LosGains",
    "PoleMode",
    "RefFilterGains",
    "RobustnessCase",
    "VelocityGains",
    "default_gains",
    "design_dp_lqr",
    "design_dp_pid",
    "design_velocity_bandwidth",
    "design_velocity_lqr",
    "design_velocity_place",
    "dp_closed_loop",
    "dp_plant",
    "dp_plant_from_linearization",
    "dp_robustness",
    "dumps_gains",
    "format_poles",
    "load_capacity",
    "load_gains",
    "mass_damping_from_linearization",
    "omega_n_from_bandwidth",
    "pole_modes",
    "save_gains",
    "velocity_error_system",
    "velocity_error_system_discrete",
    "velocity_robustness",
]
