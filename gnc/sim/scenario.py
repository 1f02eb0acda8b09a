"""Scenarios as data: vessel, timing, initial state, reference schedule, disturbances, sensors.

A `Scenario` is a frozen dataclass validated once at construction, so a bad scenario fails
before the run with a message that names the field. `four_corner` builds the lab's 4-corner
DP test; `Scenario.from_toml` reads the same fields from a file. The reference schedule is
DP goals (``goals``), velocity segments (``segments``) or a mission (``legs``): DP goals,
velocity segments and LOS path-following legs (`PathLeg`) in any order, each a ``[[legs]]``
table with ``kind = "dp" | "velocity" | "path"`` and the fields of `Goal`,
`VelocitySegment` or `PathLeg` (`sim.mission`).

Frames and units: NED basin frame (x north along the basin, y east across it), metres,
radians, seconds; 3 DOF poses ``[x, y, psi]``.
"""

from __future__ import annotations

import difflib
import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Literal

import numpy as np

from gnc.errors import ArgumentError
from gnc.hydro.seastate import SeaState
from gnc.hydro.wind import WindState
from gnc.models import fleet
from gnc.rt import configfile
from gnc.rt.configfile import Spec
from gnc.rt.kinematics import dead_reckon
from gnc.rt.modes import ObserverKind
from gnc.sim.mission_legs import PathLeg
from gnc.sim.plant import PlantConfig

__all__ = [
    "Basin",
    "Disturbance",
    "Goal",
    "MocapConfig",
    "PathLeg",
    "Scenario",
    "VelocitySegment",
    "four_corner",
    "four_corner_distinct_headings",
    "velocity_profile",
]

@dataclass(frozen=True)
class Basin:
    """Rectangular basin outline in the NED basin frame [m] (MC-Lab: 32 m x 6.4 m, centred)."""

    x_min: float = -16.0
    x_max: float = 16.0
    y_min: float = -3.2
    y_max: float = 3.2

    def __post_init__(self) -> None:
        if not (self.x_min < self.x_max and self.y_min < self.y_max):
            raise ArgumentError(f"basin limits must be increasing, got {self}")

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        """True if ``(x, y)`` lies inside the outline shrunk by ``margin`` [m]."""
        return (self.x_min + margin <= x <= self.x_max - margin) and (
            self.y_min + margin <= y <= self.y_max - margin
        )


@dataclass(frozen=True)
class Goal:
    """A DP set-point leg: reach ``eta`` within the tolerances, hold, then go on.

    Parameters
    ----------
    eta : tuple of 3 float
        Target pose ``(x [m], y [m], psi [rad])`` in NED.
    pos_tol_m : float
        Position tolerance [m]; positive.
    yaw_tol_rad : float
        Heading tolerance [rad]; positive.
    hold_s : float
        Time the pose must stay within the tolerances [s].
    timeout_s : float
        The leg fails when not completed within this time [s].
    """

    eta: tuple[float, float, float]
    pos_tol_m: float = 0.25
    yaw_tol_rad: float = 0.1
    hold_s: float = 1.0
    timeout_s: float = 60.0

    def __post_init__(self) -> None:
        eta = tuple(float(v) for v in self.eta)
        if len(eta) != 3 or not all(math.isfinite(v) for v in eta):
            raise ArgumentError(f"goal eta must be 3 finite numbers (x, y, psi), got {self.eta!r}")
        object.__setattr__(self, "eta", eta)
        for name in ("pos_tol_m", "yaw_tol_rad", "timeout_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ArgumentError(f"goal {eta}: {name} must be positive, got {v!r}")
        if not (math.isfinite(self.hold_s) and 0.0 <= self.hold_s < self.timeout_s):
            raise ArgumentError(
                f"goal {eta}: hold_s must be in [0, timeout_s), got {self.hold_s!r}"
            )


@dataclass(frozen=True)
class VelocitySegment:
    """A velocity-tracking leg: a smooth transition to the body velocity ``nu``, then hold it.

    The reference goes from the previous segment's velocity (the initial velocity for the
    first) to ``nu`` along a quintic smoothstep of length ``ramp_s``, so ``nu_d`` is twice
    continuously differentiable and ``nu_d_dot`` is exact (analytic), zero at both ends.

    Parameters
    ----------
    nu : tuple of 3 float
        Target body velocity ``(u [m/s], v [m/s], r [rad/s])``.
    duration_s : float
        Length of the segment [s], ramp included; positive.
    ramp_s : float
        Transition time [s], in ``[0, duration_s)`` (0: a step).
    settle_s : float
        Time after the ramp before the tolerances apply [s] (>= 0); ``ramp_s + settle_s``
        must leave part of the segment to judge.
    speed_tol_m_s : float
        Tolerance on the linear velocity error ``|(u, v) - (u_d, v_d)|`` [m/s]; positive.
    yaw_rate_tol_rad_s : float
        Tolerance on the yaw-rate error ``|r - r_d|`` [rad/s]; positive.
    """

    nu: tuple[float, float, float]
    duration_s: float
    ramp_s: float = 2.0
    settle_s: float = 3.0
    speed_tol_m_s: float = 0.02
    yaw_rate_tol_rad_s: float = 0.02

    def __post_init__(self) -> None:
        nu = tuple(float(v) for v in self.nu)
        if len(nu) != 3 or not all(math.isfinite(v) for v in nu):
            raise ArgumentError(f"segment nu must be 3 finite numbers (u, v, r), got {self.nu!r}")
        object.__setattr__(self, "nu", nu)
        for name in ("duration_s", "speed_tol_m_s", "yaw_rate_tol_rad_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ArgumentError(f"segment {nu}: {name} must be positive, got {v!r}")
        for name in ("ramp_s", "settle_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ArgumentError(f"segment {nu}: {name} must be non-negative, got {v!r}")
        if self.ramp_s + self.settle_s >= self.duration_s:
            raise ArgumentError(
                f"segment {nu}: ramp_s + settle_s = {self.ramp_s + self.settle_s} s leaves "
                f"nothing of duration_s = {self.duration_s} s to judge"
            )


#: Leg kinds of a mission (``[[legs]]`` tables) and their dataclasses.
LEG_KINDS: dict[str, type] = {"dp": Goal, "velocity": VelocitySegment, "path": PathLeg}


def leg_kind(leg: object) -> str:
    """The ``kind`` of a mission leg (``dp``, ``velocity`` or ``path``)."""
    for kind, cls in LEG_KINDS.items():
        if isinstance(leg, cls):
            return kind
    raise ArgumentError(
        f"a mission leg must be a Goal, VelocitySegment or PathLeg, got {type(leg).__name__}"
    )


@dataclass(frozen=True)
class Disturbance:
    """Environmental loads on the plant.

    Parameters
    ----------
    current_ned : tuple of 2 float
        Mean current velocity ``(V_N, V_E)`` [m/s].
    current_variation : tuple of 2 float
        Amplitude [m/s] and period [s] of a slow sinusoidal variation of the current speed
        (``(0, 0)``: constant current).
    force_ned : tuple of 3 float
        Constant load ``(X_N, Y_E, N)`` fixed in NED [N, N, N m] (e.g. mean wind/wave drift).
    random_force_std : tuple of 3 float
        Standard deviation of a first-order Gauss-Markov body load ``(X, Y, N)`` [N, N, N m].
    random_force_tau_s : float
        Correlation time of the random load [s].
    """

    current_ned: tuple[float, float] = (0.0, 0.0)
    current_variation: tuple[float, float] = (0.0, 0.0)
    force_ned: tuple[float, float, float] = (0.0, 0.0, 0.0)
    random_force_std: tuple[float, float, float] = (0.0, 0.0, 0.0)
    random_force_tau_s: float = 10.0

    def __post_init__(self) -> None:
        for name, n in (
            ("current_ned", 2),
            ("current_variation", 2),
            ("force_ned", 3),
            ("random_force_std", 3),
        ):
            v = tuple(float(a) for a in getattr(self, name))
            if len(v) != n or not all(math.isfinite(a) for a in v):
                raise ArgumentError(f"disturbance.{name} must be {n} finite numbers, got {v!r}")
            object.__setattr__(self, name, v)
        if any(s < 0 for s in self.random_force_std):
            raise ArgumentError("disturbance.random_force_std must be non-negative")
        amp, period = self.current_variation
        if amp < 0 or (amp > 0 and period <= 0):
            raise ArgumentError(
                "disturbance.current_variation needs amplitude >= 0 and period > 0, "
                f"got {amp, period}"
            )
        if not self.random_force_tau_s > 0:
            raise ArgumentError("disturbance.random_force_tau_s must be positive")


@dataclass(frozen=True)
class MocapConfig:
    """Motion-capture pose sensor of the simulation.

    Parameters
    ----------
    rate_hz : float
        Sample rate [Hz]; must divide the plant rate.
    pos_std_m, yaw_std_rad : float
        White-noise standard deviations [m], [rad].
    dropout_prob : float
        Probability that a sample is lost, in [0, 1).
    latency_s : float
        Transport delay [s] (a whole number of plant steps).
    """

    rate_hz: float = 50.0
    pos_std_m: float = 0.002
    yaw_std_rad: float = 0.003
    dropout_prob: float = 0.0
    latency_s: float = 0.0

    def __post_init__(self) -> None:
        for name in ("rate_hz", "pos_std_m", "yaw_std_rad", "dropout_prob", "latency_s"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ArgumentError(f"mocap.{name} must be a finite number, got {v!r}")
        if not self.rate_hz > 0:
            raise ArgumentError(f"mocap.rate_hz must be positive, got {self.rate_hz!r}")
        if self.pos_std_m < 0 or self.yaw_std_rad < 0 or self.latency_s < 0:
            raise ArgumentError("mocap noise and latency must be non-negative")
        if not 0 <= self.dropout_prob < 1:
            raise ArgumentError(f"mocap.dropout_prob must be in [0, 1), got {self.dropout_prob!r}")


@dataclass(frozen=True)
class Scenario:
    """One closed-loop verification run, as data.

    Parameters
    ----------
    name : str
        Scenario name (logs, plots).
    vessel : str
        Fleet vessel name.
    goals : tuple of Goal
        DP legs in order (dynamic positioning, the ``dp`` mode).
    segments : tuple of VelocitySegment
        Velocity-profile legs in order (PI-RFF velocity tracking, the ``velocity`` mode).
    legs : tuple of Goal, VelocitySegment or PathLeg
        A mission: legs of mixed kinds in order, each run in its mode (``dp``, ``velocity``,
        ``path``) and switched by `sim.mission.MissionSequencer` through the bumpless
        multiplexer. A scenario has exactly one of goals, segments and legs.
    x0 : tuple of 6 float
        Initial 3 DOF state ``[x, y, psi, u, v, r]`` (the 6 DOF plant starts level and at rest
        in heave, roll and pitch).
    plant_dt : float
        Plant integration step [s].
    control_rate_hz : float
        Controller rate [Hz]; the plant rate ``1 / plant_dt`` must be a whole multiple of it.
    plant_dof : {3, 6}
        DOF of the simulated plant (the controller and observer are 3 DOF).
    observer : {'ekf', 'passive', 'truth'}
        State estimate fed to the controller.
    disturbance : Disturbance
    mocap : MocapConfig
    basin : Basin
    seed : int
        Seed of every random stream of the run.
    thruster_failures : tuple of (float, str)
        ``(t [s], thruster name)``: the thruster fails at ``t`` and stays failed (its force is
        zero from the first control tick at or after ``t``; the allocator is told through its
        health mask, as on the vessel).
    max_duration_s : float or None
        Hard stop [s]; default: the sum of the legs' timeouts.
    plant : PlantConfig
        The simulated plant (`sim.plant`): ``ideal`` (the controllers' model, instantaneous
        actuators), ``basin`` (actuator dynamics, hull mismatch; 6 DOF only) or ``hifi``
        (the basin plant with wave loads and fluid memory, `gnc.plant_hifi`).
    sea : SeaState or None
        The irregular sea of a ``hifi`` plant (`gnc.hydro.seastate`, a ``[sea]`` table: ``Hs``,
        ``Tp``, ``gamma``, ``spectrum``, ``direction`` [rad, NED propagation], ``spreading``,
        ``n_components``, ``seed``, ...); ``None``: calm water.
    wind : WindState or None
        A steady wind on a ``hifi`` plant (`gnc.hydro.wind`, a ``[wind]`` table: ``speed``,
        ``direction`` [rad, NED, blowing towards], ``A_F``, ``A_L``, ``L_oa``, ``c_x``, ``c_y``,
        ``c_n``); ``None``: none.
    """

    name: str
    vessel: str
    goals: tuple[Goal, ...] = ()
    segments: tuple[VelocitySegment, ...] = ()
    legs: tuple[Goal | VelocitySegment | PathLeg, ...] = ()
    x0: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    plant_dt: float = 0.01
    control_rate_hz: float = 50.0
    plant_dof: Literal[3, 6] = 6
    observer: str = "ekf"
    disturbance: Disturbance = field(default_factory=Disturbance)
    mocap: MocapConfig = field(default_factory=MocapConfig)
    basin: Basin = field(default_factory=Basin)
    seed: int = 0
    thruster_failures: tuple[tuple[float, str], ...] = ()
    max_duration_s: float | None = None
    plant: PlantConfig = field(default_factory=PlantConfig)
    sea: SeaState | None = None
    wind: WindState | None = None

    def __post_init__(self) -> None:
        if isinstance(self.plant, dict):
            object.__setattr__(self, "plant", PlantConfig.from_dict(self.plant))
        if not isinstance(self.plant, PlantConfig):
            raise ArgumentError(f"plant must be a PlantConfig, got {self.plant!r}")
        if self.plant.kind in ("basin", "hifi") and self.plant_dof != 6:
            raise ArgumentError(f"the {self.plant.kind} plant is 6 DOF: set plant_dof = 6")
        if isinstance(self.sea, dict):
            object.__setattr__(self, "sea", SeaState(**self.sea))
        if self.sea is not None and not isinstance(self.sea, SeaState):
            raise ArgumentError(f"sea must be a SeaState, got {self.sea!r}")
        if self.sea is not None and self.plant.kind != "hifi":
            raise ArgumentError("a sea state needs the wave loads of plant.kind = 'hifi'")
        if isinstance(self.wind, dict):
            object.__setattr__(self, "wind", WindState(**self.wind))
        if self.wind is not None and not isinstance(self.wind, WindState):
            raise ArgumentError(f"wind must be a WindState, got {self.wind!r}")
        if self.wind is not None and self.plant.kind != "hifi":
            raise ArgumentError("a wind needs the wind loads of plant.kind = 'hifi'")
        if self.vessel not in fleet.names():
            raise ArgumentError(
                f"unknown vessel {self.vessel!r}; the fleet has: {', '.join(fleet.names())}"
            )
        goals, segments = tuple(self.goals), tuple(self.segments)
        legs = tuple(self.legs)
        given = [n for n, v in (("goals", goals), ("segments", segments), ("legs", legs)) if v]
        if len(given) != 1:
            why = {0: "neither", 2: f"both (got {' and '.join(given)})", 3: "all three"}
            raise ArgumentError(
                "a scenario needs exactly one of goals (DP), velocity segments or mission "
                f"legs, not {why[len(given)]}"
            )
        if not all(isinstance(g, Goal) for g in goals) or not all(
            isinstance(g, VelocitySegment) for g in segments
        ):
            raise ArgumentError("goals must be Goal and segments VelocitySegment instances")
        for leg in legs:
            leg_kind(leg)
        object.__setattr__(self, "goals", goals)
        object.__setattr__(self, "segments", segments)
        object.__setattr__(self, "legs", legs)
        for k, g in enumerate(goals):
            if not self.basin.contains(g.eta[0], g.eta[1]):
                raise ArgumentError(
                    f"goal {k} at ({g.eta[0]}, {g.eta[1]}) m lies outside the basin "
                    f"x in [{self.basin.x_min}, {self.basin.x_max}], "
                    f"y in [{self.basin.y_min}, {self.basin.y_max}]"
                )
        x0 = tuple(float(v) for v in self.x0)
        if len(x0) != 6 or not all(math.isfinite(v) for v in x0):
            raise ArgumentError(
                f"x0 must be 6 finite numbers [x, y, psi, u, v, r], got {self.x0!r}"
            )
        object.__setattr__(self, "x0", x0)
        if not self.basin.contains(x0[0], x0[1]):
            raise ArgumentError(f"x0 at ({x0[0]}, {x0[1]}) m lies outside the basin")
        if not (math.isfinite(self.plant_dt) and self.plant_dt > 0):
            raise ArgumentError(f"plant_dt must be positive, got {self.plant_dt!r}")
        if not (math.isfinite(self.control_rate_hz) and self.control_rate_hz > 0):
            raise ArgumentError(f"control_rate_hz must be positive, got {self.control_rate_hz!r}")
        plant_rate = 1.0 / self.plant_dt
        for label, rate in (
            ("control_rate_hz", self.control_rate_hz),
            ("mocap.rate_hz", self.mocap.rate_hz),
        ):
            ratio = plant_rate / rate
            if ratio < 1 - 1e-9 or abs(ratio - round(ratio)) > 1e-9:
                raise ArgumentError(
                    f"{label} = {rate} Hz must divide the plant rate {plant_rate:g} Hz "
                    f"(plant steps per sample = {ratio:.4g} is not a whole number)"
                )
        lat_steps = self.mocap.latency_s / self.plant_dt
        if abs(lat_steps - round(lat_steps)) > 1e-9:
            raise ArgumentError("mocap.latency_s must be a whole number of plant steps")
        if self.plant_dof not in (3, 6):
            raise ArgumentError(f"plant_dof must be one of 3, 6, got {self.plant_dof!r}")
        ObserverKind.parse(self.observer)
        if self.max_duration_s is not None and not (
            math.isfinite(self.max_duration_s) and self.max_duration_s > 0
        ):
            raise ArgumentError(f"max_duration_s must be positive, got {self.max_duration_s!r}")
        if not isinstance(self.seed, int) or self.seed < 0:
            raise ArgumentError(f"seed must be a non-negative integer, got {self.seed!r}")
        if segments:
            self._check_velocity_path()
        if legs:
            from gnc.sim.mission import check_mission  # sim.mission imports this module

            check_mission(self)
        self._check_failures()

    def _check_failures(self) -> None:
        if not self.thruster_failures:
            return
        names = [t.name for t in fleet.load(self.vessel).thrusters]
        failures = []
        for item in self.thruster_failures:
            try:
                t, name = float(item[0]), str(item[1])
            except (TypeError, ValueError, IndexError) as exc:
                raise ArgumentError(
                    f"thruster_failures entries are (time_s, thruster name), got {item!r}"
                ) from exc
            if name not in names:
                raise ArgumentError(
                    f"thruster_failures: {self.vessel} has no thruster {name!r}; it has "
                    f"{', '.join(names)}"
                )
            if not (math.isfinite(t) and 0.0 <= t <= self.duration_s):
                raise ArgumentError(
                    f"thruster_failures: time {t!r} s of {name!r} is outside the run "
                    f"[0, {self.duration_s}] s"
                )
            failures.append((t, name))
        object.__setattr__(self, "thruster_failures", tuple(failures))

    def health_mask(self, n_ticks: int, thruster_names: list[str]) -> np.ndarray:
        """Thruster health (1 healthy, 0 failed) at each of the first ``n_ticks`` ticks.

        Returns
        -------
        numpy.ndarray, shape (n_ticks, n_thrusters)
            Columns in the order of ``thruster_names`` (the bundle's layout).
        """
        t = np.arange(n_ticks) * self.control_dt
        mask = np.ones((n_ticks, len(thruster_names)))
        for t_fail, name in self.thruster_failures:
            mask[t >= t_fail - 1e-9, thruster_names.index(name)] = 0.0
        return mask

    @property
    def mode(self) -> Literal["dp", "velocity", "path"]:
        """``dp`` (goals) or ``velocity`` (segments): the control mode of the run; for a
        mission the mode of its first leg (`is_mission`)."""
        if self.legs:
            return leg_kind(self.legs[0])  # type: ignore[return-value]
        return "dp" if self.goals else "velocity"

    @property
    def is_mission(self) -> bool:
        """True for a mission (``legs``): modes switch from leg to leg."""
        return bool(self.legs)

    def velocity_reference(self, n_ticks: int) -> np.ndarray:
        """Reference ``[nu_d (3); nu_d_dot (3)]`` at the first ``n_ticks`` controller ticks.

        Returns
        -------
        numpy.ndarray, shape (n_ticks, 6)
            Body velocity [m/s, m/s, rad/s] and its exact time derivative at ``t = n dt``;
            after the last segment its velocity is held.
        """
        t = np.arange(n_ticks) * self.control_dt
        nu_d = np.empty((n_ticks, 3))
        nu_dd = np.zeros((n_ticks, 3))
        nu_prev = np.asarray(self.x0[3:6], dtype=float)
        t0 = 0.0
        nu_d[:] = nu_prev
        for seg in self.segments:
            nu = np.asarray(seg.nu)
            after = t >= t0 - 1e-12
            tau = (t[after] - t0) / seg.ramp_s if seg.ramp_s > 0 else np.ones(after.sum())
            tau = np.clip(tau, 0.0, 1.0)
            smooth = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
            nu_d[after] = nu_prev + np.outer(smooth, nu - nu_prev)
            if seg.ramp_s > 0:
                rate = 30.0 * tau**2 * (1.0 - tau) ** 2 / seg.ramp_s
                nu_dd[after] = np.outer(rate, nu - nu_prev)
            nu_prev, t0 = nu, t0 + seg.duration_s
        return np.hstack([nu_d, nu_dd])

    def segment_index(self, n_ticks: int) -> np.ndarray:
        """Segment index of each of the first ``n_ticks`` ticks (float, like the DP ``leg``)."""
        t = np.arange(n_ticks) * self.control_dt
        ends = np.cumsum([seg.duration_s for seg in self.segments])
        return np.searchsorted(ends, t + 1e-9, side="right").astype(float)

    def _check_velocity_path(self) -> None:
        """Dead-reckon the velocity reference from ``x0``: it must stay inside the basin."""
        n = round(self.duration_s / self.control_dt) + 1
        nu = self.velocity_reference(n)[:, 0:3]
        dt = self.control_dt
        x, y, _psi = dead_reckon(self.x0[0:3], nu, dt).T
        b = self.basin
        out = (x < b.x_min) | (x > b.x_max) | (y < b.y_min) | (y > b.y_max)
        if np.any(out):
            i = int(np.flatnonzero(out)[0])
            raise ArgumentError(
                f"the velocity schedule leaves the basin at t = {i * dt:.1f} s "
                f"(dead-reckoned reference at ({x[i]:.2f}, {y[i]:.2f}) m)"
            )

    @property
    def steps_per_control(self) -> int:
        """Plant steps per controller tick."""
        return round(1.0 / (self.plant_dt * self.control_rate_hz))

    @property
    def control_dt(self) -> float:
        """Controller period [s]."""
        return 1.0 / self.control_rate_hz

    @property
    def duration_s(self) -> float:
        """Hard stop of the run [s]: ``max_duration_s``, else the sum of the legs' timeouts
        (DP) or of the segments' durations (velocity)."""
        if self.max_duration_s is not None:
            return self.max_duration_s
        if self.legs:
            spans = [
                g.duration_s if isinstance(g, VelocitySegment) else g.timeout_s for g in self.legs
            ]
            return float(sum(spans))
        if self.segments:
            return float(sum(seg.duration_s for seg in self.segments))
        return float(sum(g.timeout_s for g in self.goals))

    def with_(self, **changes: object) -> Scenario:
        """A copy with some fields replaced (validated again)."""
        return replace(self, **changes)

    def to_dict(self) -> dict:
        """JSON-serialisable form (stored in every log); mission legs carry their ``kind``,
        and a scenario without legs has no ``legs`` key."""
        d = asdict(self)
        if self.legs:
            d["legs"] = [{"kind": leg_kind(g), **asdict(g)} for g in self.legs]
        else:
            del d["legs"]
        return d

    @classmethod
    def from_dict(cls, data: dict) -> Scenario:
        """Inverse of `to_dict`; unknown keys raise `ArgumentError`."""
        data = dict(data)
        allowed = set(cls.__dataclass_fields__)
        unknown = set(data) - allowed
        if unknown:
            raise ArgumentError(
                f"unknown scenario keys {sorted(unknown)}{_did_you_mean(unknown, allowed)}; "
                f"allowed: {sorted(allowed)}"
            )
        if "legs" in data:
            from gnc.sim.mission import legs_from_dicts  # sim.mission imports this module

            data["legs"] = legs_from_dicts(data["legs"])
        try:
            data["goals"] = tuple(Goal(**g) for g in data.get("goals", ()))
            data["segments"] = tuple(VelocitySegment(**g) for g in data.get("segments", ()))
            if "thruster_failures" in data:
                data["thruster_failures"] = tuple(tuple(f) for f in data["thruster_failures"])
            if "disturbance" in data:
                data["disturbance"] = Disturbance(**data["disturbance"])
            if "mocap" in data:
                data["mocap"] = MocapConfig(**data["mocap"])
            if "basin" in data:
                data["basin"] = Basin(**data["basin"])
        except TypeError as exc:
            raise ArgumentError(f"bad scenario field: {exc}") from exc
        return cls(**data)

    @classmethod
    def file_schema(cls) -> Spec:
        """The strict schema of a scenario file (`gnc.rt.configfile`), typed from the fields;
        ``[[legs]]`` tables are checked per ``kind`` against `Goal`, `VelocitySegment` or
        `PathLeg`."""
        from gnc.sim.mission import LegsSpec  # sim.mission imports this module

        return configfile.schema_from_dataclass(cls, overrides={"legs": LegsSpec()})

    @classmethod
    def from_toml(cls, path: str | Path) -> Scenario:
        """Read a scenario file (the fields of `Scenario`; goals as ``[[goals]]`` tables,
        velocity segments as ``[[segments]]``, mission legs as ``[[legs]]``).

        Read safely and checked against `file_schema` by the strict loader
        (`gnc.rt.configfile`); every error is one line naming the file (and the key, with the
        nearest valid one for a typo).

        Raises
        ------
        gnc.errors.ArgumentError
            A `ConfigError` for an unreadable file or a key or type outside the schema; an
            ``ArgumentError`` naming the file for a value the fields refuse.
        """
        from gnc.errors import GncError
        from gnc.rt import configfile

        data = configfile.read_toml(path, what="scenario file")
        configfile.validate(data, cls.file_schema(), source=f"scenario file {path}")
        try:
            return cls.from_dict(data)
        except GncError as exc:
            raise ArgumentError(f"scenario file {path}: {exc}") from None
        except (TypeError, ValueError, KeyError, IndexError, AttributeError, OverflowError) as exc:
            raise ArgumentError(
                f"scenario file {path}: invalid value ({type(exc).__name__}: {exc})"
            ) from None


def _did_you_mean(unknown: set[str], allowed: set[str]) -> str:
    """`` (did you mean x?)`` for the first unknown key with a close allowed one."""
    for key in sorted(unknown):
        close = difflib.get_close_matches(str(key), sorted(allowed), 1, 0.6)
        if close:
            return f" (did you mean {close[0]} for {key}?)"
    return ""


#: The lab's 4-corner sequence: corners of a 3 m square centred on the basin origin.
LAB_FOUR_CORNER = (
    (-1.5, -1.5, 0.0),
    (1.5, -1.5, 0.0),
    (1.5, 1.5, 0.0),
    (1.5, 1.5, math.radians(45.0)),
    (-1.5, 1.5, math.radians(45.0)),
    (-1.5, -1.5, 0.0),
)
#: A variant with a distinct heading at every corner.
DISTINCT_HEADINGS = (
    (-1.5, -1.5, 0.0),
    (1.5, -1.5, math.radians(90.0)),
    (1.5, 1.5, math.radians(180.0)),
    (-1.5, 1.5, math.radians(-90.0)),
    (-1.5, -1.5, 0.0),
)


def _corners(
    name: str, poses: tuple, vessel: str, *, timeout_s: float, **kwargs: object
) -> Scenario:
    goals = tuple(Goal(eta=p, timeout_s=timeout_s) for p in poses)
    x0 = (*poses[0], 0.0, 0.0, 0.0)
    return Scenario(name=name, vessel=vessel, goals=goals, x0=x0, **kwargs)  # type: ignore[arg-type]


def four_corner(vessel: str = "voyager", *, timeout_s: float = 60.0, **kwargs: object) -> Scenario:
    """The lab's 4-corner DP test (each corner within 0.25 m and 0.1 rad, held 1 s).

    Examples
    --------
    >>> s = four_corner("voyager")
    >>> len(s.goals), s.goals[3].eta[2] > 0.78, s.steps_per_control
    (6, True, 2)
    """
    return _corners("four_corner", LAB_FOUR_CORNER, vessel, timeout_s=timeout_s, **kwargs)


def four_corner_distinct_headings(
    vessel: str = "voyager", *, timeout_s: float = 60.0, **kwargs: object
) -> Scenario:
    """The 4-corner test with a distinct heading at every corner (0, 90, 180, -90 deg)."""
    return _corners(
        "four_corner_distinct_headings", DISTINCT_HEADINGS, vessel, timeout_s=timeout_s, **kwargs
    )


#: A velocity-tracking test: surge, a steady turn, a sideways crab, stop (body frame).
VELOCITY_PROFILE = (
    ((0.2, 0.0, 0.0), 15.0),
    ((0.15, 0.0, 0.1), 20.0),
    ((0.0, 0.05, 0.0), 15.0),
    ((0.0, 0.0, 0.0), 10.0),
)


def velocity_profile(vessel: str = "voyager", *, ramp_s: float = 2.0, **kwargs: object) -> Scenario:
    """A PI-RFF velocity-tracking test: surge at 0.2 m/s, turn at 0.1 rad/s with 0.15 m/s,
    crab sideways at 0.05 m/s, stop; each segment ramps in ``ramp_s`` and is judged after 3 s
    more (0.02 m/s and 0.02 rad/s tolerances). Starts at rest at (-8, -1) m heading north.

    The 2 s default ramp asks the C/S Drillship (111 kg with added mass, 6 x 1 N thrusters)
    for more surge force than it has; give it ``ramp_s = 6``.

    Examples
    --------
    >>> s = velocity_profile("voyager")
    >>> s.mode, len(s.segments), s.duration_s
    ('velocity', 4, 60.0)
    """
    segments = tuple(
        VelocitySegment(nu=nu, duration_s=d, ramp_s=ramp_s) for nu, d in VELOCITY_PROFILE
    )
    opts = {"x0": (-8.0, -1.0, 0.0, 0.0, 0.0, 0.0), **kwargs}
    return Scenario(name="velocity_profile", vessel=vessel, segments=segments, **opts)  # type: ignore[arg-type]


def as_array(goals: tuple[Goal, ...]) -> np.ndarray:
    """Goal poses as an array, shape (n_goals, 3)."""
    return np.array([g.eta for g in goals])
