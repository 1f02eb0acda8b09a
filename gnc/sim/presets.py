"""Plant presets: named, sourced sets of plant, sensor and environment values for a scenario.

``ideal`` keeps a scenario as it is (the controllers' own model, instantaneous actuators).

``basin`` is what a basin day adds to a box model, each value with its source:

- **Actuators**: the fleet file's actuator data (`gnc.models.actuators`: servo slew and range,
  thrust lags, deadband, 12-bit PWM quantisation of the lab's ESC calibration).
- **Hull**: the shoebox model's error against an identified model ship of the same size class.
  Source: CyberShip II (NTNU, 1:70 supply ship, L = 1.255 m, m = 23.8 kg), identified by
  Skjetne, Smogeli and Fossen (2004), "Modeling, identification, and adaptive maneuvering of
  CyberShip II", MIC 25(1): I_z = 1.76 kg m^2, X_udot = -2.0, Y_vdot = -10.0, N_rdot = -1.0,
  X_u = -0.7225, Y_v = -0.8897, N_r = -1.9 (linear), X_|u|u = -1.3274, Y_|v|v = -36.4729,
  N_|r|r = -0.75 (quadratic), x_g = 0.046 m. Against the shoebox of its own L, B, T (0.08 m
  assumed), m: I_z x 0.53, M_A x (0.42, 0.42, 3.04), linear D x (0.12, 0.15, 2.31) in surge,
  sway, yaw; its quadratic drag as coefficients (``X_|u|u = rho Cd_x B T / 2``,
  ``Y_|v|v = rho Cd_y L T / 2``, ``N_|r|r = rho Cd_n T L^4 / 64``): Cd = (0.114, 0.727,
  0.242); x_g = 3.7 % of L forward of CO. These ratios are applied to each vessel's shoebox
  model; the thrusters sit at the keel (z = T), so thrust heels and trims the hull.
- **Motion capture** (Qualisys in the MC-Lab): 100 Hz, 1 mm / 0.003 rad noise, 20 ms
  transport latency (camera exposure, processing and the network hop), 1 % dropped samples
  (assumption: the lab's figures are not published).
- **Basin**: a slow residual circulation of 0.01 m/s with +-0.005 m/s variation over 120 s,
  and a Gauss-Markov load of 0.02 N / 0.01 N m (tau 5 s) for reflected waves and the wake of
  the vessel's own thrusters (assumption, sized for C/S Voyager and scaled by mass, and mass
  times length for the moment, to the other hulls).
- **Round hull** (C/S Saucer): `ROUND_HULL`, only the disc's yaw inertia (the ship ratios
  above do not transfer to a disc).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from gnc.errors import ArgumentError
from gnc.models import fleet
from gnc.sim.plant import HullMismatch, PlantConfig
from gnc.sim.scenario import Disturbance, MocapConfig, Scenario

__all__ = ["PRESETS", "ROUND_HULL", "BasinPreset", "apply_preset", "basin_hull"]


@dataclass(frozen=True)
class BasinPreset:
    """The ``basin`` preset's values (module docstring for their sources)."""

    inertia_scale: tuple[float, float, float] = (1.0, 1.0, 0.53)
    added_mass_scale: tuple[float, ...] = (0.42, 0.42, 1.0, 1.0, 1.0, 3.04)
    damping_scale: tuple[float, ...] = (0.12, 0.15, 1.0, 1.0, 1.0, 2.31)
    drag_coefficients: tuple[float, float, float] = (0.114, 0.727, 0.242)
    x_g_fraction_L: float = 0.037
    thruster_depth_fraction_T: float = 1.0
    mocap: MocapConfig = field(
        default_factory=lambda: MocapConfig(
            rate_hz=100.0, pos_std_m=0.001, yaw_std_rad=0.003, dropout_prob=0.01, latency_s=0.02
        )
    )
    current_ned: tuple[float, float] = (0.01, 0.0)
    current_variation: tuple[float, float] = (0.005, 120.0)
    random_force_std: tuple[float, float, float] = (0.02, 0.02, 0.01)
    random_force_tau_s: float = 5.0


#: The round hull (C/S Saucer, modelled as a shoebox with L = B): the CyberShip II ratios are
#: a ship's and do not transfer; the one sourced difference is geometric, the yaw inertia of a
#: uniform disc against the uniform square box of the same size (m L^2 / 8 against
#: m L^2 / 6: x 0.75). No identified hydrodynamics of a disc-shaped model: the rest nominal.
ROUND_HULL = BasinPreset(
    inertia_scale=(1.0, 1.0, 0.75),
    added_mass_scale=(1.0,) * 6,
    damping_scale=(1.0,) * 6,
    drag_coefficients=(0.0, 0.0, 0.0),
    x_g_fraction_L=0.0,
)


def basin_hull(vessel: str, preset: BasinPreset | None = None) -> HullMismatch:
    """The preset's hull differences for one vessel (its L, B, T and mass).

    ``preset`` defaults to `BasinPreset` for ship-shaped hulls and `ROUND_HULL` for a round
    one (a fleet entry with ``L == B``).
    """
    p = fleet.load(vessel)
    if preset is None:
        preset = ROUND_HULL if p.L == p.B else BasinPreset()
    cd_x, cd_y, cd_n = preset.drag_coefficients
    rho = p.rho
    D_quad = (
        0.5 * rho * cd_x * p.B * p.T,
        0.5 * rho * cd_y * p.L * p.T,
        0.0,
        0.0,
        0.0,
        rho * cd_n * p.T * p.L**4 / 64.0,
    )
    return HullMismatch(
        inertia_scale=preset.inertia_scale,
        added_mass_scale=preset.added_mass_scale,
        damping_scale=preset.damping_scale,
        D_quad=D_quad,
        r_g_offset_m=(preset.x_g_fraction_L * p.L, 0.0, 0.0),
        thruster_z_m=preset.thruster_depth_fraction_T * p.T,
    )


def _ideal(scenario: Scenario) -> Scenario:
    return scenario


def _basin(scenario: Scenario, preset: BasinPreset | None = None) -> Scenario:
    d = scenario.disturbance
    hull = basin_hull(scenario.vessel, preset)
    preset = preset or BasinPreset()
    # the random load is sized for C/S Voyager (13.7 kg, 0.99 m): scaled by mass (forces)
    # and by mass x length (moment) for the other hulls
    p = fleet.load(scenario.vessel)
    k_f, k_n = p.m / 13.7, p.m * p.L / (13.7 * 0.99)
    sx, sy, sn = preset.random_force_std
    return scenario.with_(
        plant=PlantConfig(
            kind="basin",
            hull=hull,
            actuators=scenario.plant.actuators,
        ),
        plant_dof=6,
        mocap=preset.mocap,
        disturbance=Disturbance(
            current_ned=preset.current_ned,
            current_variation=preset.current_variation,
            force_ned=d.force_ned,
            random_force_std=(k_f * sx, k_f * sy, k_n * sn),
            random_force_tau_s=preset.random_force_tau_s,
        ),
    )


#: Preset name -> scenario transformation.
PRESETS = {"ideal": _ideal, "basin": _basin}


def apply_preset(scenario: Scenario, name: str) -> Scenario:
    """The scenario on the named plant preset (``ideal`` or ``basin``)."""
    if name not in PRESETS:
        raise ArgumentError(f"unknown plant preset {name!r}; known: {', '.join(PRESETS)}")
    return PRESETS[name](scenario)
