"""Missions: DP goals, velocity segments and LOS path-following legs in one run.

A mission is a scenario's ``legs`` (`sim.scenario.Scenario`): `Goal` (``kind = "dp"``),
`VelocitySegment` (``"velocity"``) and `PathLeg` (``"path"``) in any order. This module
reads and checks them (`legs_from_dicts`, `LegsSpec` for the strict file schema,
`check_mission`: every goal and waypoint inside the basin, the dead-reckoned velocity legs
too) and runs them: `MissionSequencer` sets the fused tick's mode and references each control
tick, outside the compiled call, as `gnc.rt.sequencer.GoalSequencer` does for DP goals (which it
uses for the DP legs). The multiplexer of the tick blends every mode change (bumpless).

File format (one ``[[legs]]`` table per leg, in order)::

    [[legs]]
    kind = "velocity"              # VelocitySegment fields: nu, duration_s, ramp_s, ...
    nu = [0.2, 0.0, 0.0]
    duration_s = 20.0
    [[legs]]
    kind = "path"                  # PathLeg fields: waypoints, speed_m_s, ...
    waypoints = [[-10.0, -2.0], [10.0, -2.0], [10.0, 2.0]]
    [[legs]]
    kind = "dp"                    # Goal fields: eta, pos_tol_m, ...
    eta = [10.0, 2.0, 1.57]

Frames and units: NED basin frame, metres, radians, seconds; body velocities ``[u, v, r]``.
A leg starts at the tick at which the previous one ended. Velocity and path legs ramp their
reference from the velocity the previous leg planned to end with (DP: rest; velocity: its
``nu``; path: its surge speed), the same plan the basin check dead-reckons.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from gnc.errors import ArgumentError
from gnc.rt import configfile
from gnc.rt.configfile import ConfigError, Spec
from gnc.rt.kinematics import dead_reckon
from gnc.rt.sequencer import GoalSequencer
from gnc.sim.scenario import LEG_KINDS, Goal, PathLeg, VelocitySegment, leg_kind

__all__ = [
    "LegPlan",
    "LegsSpec",
    "MissionLegResult",
    "MissionSequencer",
    "check_mission",
    "legs_from_dicts",
    "plan_mission",
    "smoothstep",
]

Leg = Goal | VelocitySegment | PathLeg


def smoothstep(t: float | np.ndarray, ramp_s: float) -> tuple:
    """Quintic smoothstep ``(s, ds/dt)`` of ``t`` [s] over ``[0, ramp_s]`` (0: a step at 0).

    ``s = u^3 (10 - 15 u + 6 u^2)``, ``u = clip(t / ramp_s, 0, 1)``: ``s`` rises from 0 to 1
    with zero first and second derivatives at both ends (the ramp of `VelocitySegment`).
    """
    if ramp_s <= 0:
        return np.ones_like(np.asarray(t, dtype=float)), np.zeros_like(np.asarray(t, float))
    u = np.clip(np.asarray(t, dtype=float) / ramp_s, 0.0, 1.0)
    return u**3 * (10.0 - 15.0 * u + 6.0 * u**2), 30.0 * u**2 * (1.0 - u) ** 2 / ramp_s


# --------------------------------------------------------------------------- reading legs
def _leg_from_dict(item: object, k: int) -> Leg:
    if not isinstance(item, dict):
        raise ArgumentError(f"legs[{k}] must be a table, got {type(item).__name__}")
    kind = item.get("kind")
    if kind not in LEG_KINDS:
        close = difflib.get_close_matches(str(kind), list(LEG_KINDS), 1, 0.5)
        hint = f" (did you mean {close[0]}?)" if close else ""
        raise ArgumentError(
            f"legs[{k}] kind must be one of {', '.join(map(repr, LEG_KINDS))}, got {kind!r}{hint}"
        )
    cls = LEG_KINDS[kind]
    fields = dict(item)
    del fields["kind"]
    allowed = sorted(cls.__dataclass_fields__)
    for key in fields:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), allowed, 1, 0.6)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise ArgumentError(
                f"legs[{k}] ({kind}): unknown key {key!r}{hint}; allowed: kind, "
                f"{', '.join(allowed)}"
            )
    if isinstance(fields.get("waypoints"), list):
        fields["waypoints"] = tuple(
            tuple(p) if isinstance(p, list) else p for p in fields["waypoints"]
        )
    for key in ("eta", "nu"):
        if isinstance(fields.get(key), list):
            fields[key] = tuple(fields[key])
    try:
        return cls(**fields)
    except TypeError as exc:  # a required field missing
        raise ArgumentError(f"legs[{k}] ({kind}): {exc}") from None
    except ArgumentError as exc:
        raise ArgumentError(f"legs[{k}] ({kind}): {exc}") from None


def legs_from_dicts(items: object) -> tuple[Leg, ...]:
    """Mission legs from ``[[legs]]`` tables (``kind`` plus the leg dataclass's fields).

    Raises
    ------
    ArgumentError
        One line naming the leg: not a table, an unknown ``kind`` or key (with the nearest
        valid one), a missing field or a bad value.
    """
    if not isinstance(items, (list, tuple)):
        raise ArgumentError(f"legs must be an array of tables, got {type(items).__name__}")
    return tuple(_leg_from_dict(item, k) for k, item in enumerate(items))


class LegsSpec(Spec):
    """`gnc.rt.configfile` spec of ``[[legs]]``: each table checked against its kind's schema
    (typed from `Goal`, `VelocitySegment` or `PathLeg`, plus the ``kind`` key)."""

    def describe(self) -> str:
        return "an array of leg tables"

    def check(self, value: object, path: tuple[str, ...]) -> list:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{'.'.join(path) or 'legs'} must be an array of leg tables")
        out = []
        for i, item in enumerate(value):
            where = (*path[:-1], f"{path[-1] if path else 'legs'}[{i}]")
            kind = item.get("kind") if isinstance(item, dict) else None
            if kind not in LEG_KINDS:
                close = difflib.get_close_matches(str(kind), list(LEG_KINDS), 1, 0.5)
                hint = f" (did you mean {close[0]}?)" if close else ""
                raise ConfigError(
                    f"[{'.'.join(where)}] kind must be one of "
                    f"{', '.join(map(repr, LEG_KINDS))}, got {configfile._short(kind)}{hint}"
                )
            schema = configfile.schema_from_dataclass(
                LEG_KINDS[kind], overrides={"kind": configfile.Str(choices=(kind,))}
            )
            out.append(schema.check(item, where))
        return out


# --------------------------------------------------------------------------- the plan
@dataclass(frozen=True)
class LegPlan:
    """What a leg is planned to start and end with (dead reckoning of the references).

    ``start_nu`` / ``end_nu``: body velocity ``[u, v, r]`` [m/s, m/s, rad/s];
    ``end_pose``: ``[x, y, psi]`` [m, m, rad] (DP: the goal; path: the last waypoint, heading
    along the last segment; velocity: dead-reckoned).
    """

    kind: str
    start_nu: tuple[float, float, float]
    end_pose: tuple[float, float, float]
    end_nu: tuple[float, float, float]


def _velocity_reference(
    seg: VelocitySegment, nu0: np.ndarray, t: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """``(nu_d, nu_d_dot)`` (len(t), 3) of a segment started with velocity ``nu0`` at t = 0."""
    s, ds = smoothstep(t, seg.ramp_s)
    dnu = np.asarray(seg.nu) - nu0
    return nu0 + np.outer(s, dnu), np.outer(ds, dnu)


def plan_mission(
    legs: Sequence[Leg], x0: Sequence[float], *, control_dt: float, basin: object
) -> list[LegPlan]:
    """Plan the legs from ``x0`` (6) and check every goal, waypoint and dead-reckoned
    velocity leg lies inside ``basin`` (`sim.scenario.Basin`).

    A velocity leg is dead-reckoned like the velocity-segment check of
    `sim.scenario.Scenario` (forward Euler of the reference at ``control_dt``) from the
    previous leg's planned end pose and velocity.

    Raises
    ------
    ArgumentError
        The first leg that leaves the basin, with where and when.
    """
    pose = np.asarray(x0[:3], dtype=float)
    nu = np.asarray(x0[3:6], dtype=float)
    out = []
    for k, leg in enumerate(legs):
        kind = leg_kind(leg)
        start_nu = tuple(float(v) for v in nu)
        if isinstance(leg, Goal):
            if not basin.contains(leg.eta[0], leg.eta[1]):
                raise ArgumentError(
                    f"legs[{k}] (dp): goal at ({leg.eta[0]}, {leg.eta[1]}) m lies outside the "
                    f"basin {_outline(basin)}"
                )
            pose, nu = np.asarray(leg.eta), np.zeros(3)
        elif isinstance(leg, PathLeg):
            for j, (x, y) in enumerate(leg.waypoints):
                if not basin.contains(x, y):
                    raise ArgumentError(
                        f"legs[{k}] (path): waypoint {j} at ({x}, {y}) m lies outside the "
                        f"basin {_outline(basin)}"
                    )
            (xa, ya), (xb, yb) = leg.waypoints[-2], leg.waypoints[-1]
            pose = np.array([xb, yb, math.atan2(yb - ya, xb - xa)])
            nu = np.array([leg.speed_m_s, 0.0, 0.0])
        else:
            pose = _dead_reckon(leg, pose, nu, control_dt, basin, k)
            nu = np.asarray(leg.nu, dtype=float)
        out.append(LegPlan(kind, start_nu, tuple(float(v) for v in pose), tuple(map(float, nu))))
    return out


def _outline(basin: object) -> str:
    b = basin
    return f"x in [{b.x_min}, {b.x_max}], y in [{b.y_min}, {b.y_max}]"  # type: ignore[attr-defined]


def _dead_reckon(
    seg: VelocitySegment,
    pose: np.ndarray,
    nu0: np.ndarray,
    dt: float,
    basin: object,
    k: int,
) -> np.ndarray:
    n = round(seg.duration_s / dt) + 1
    nu = _velocity_reference(seg, nu0, np.arange(n) * dt)[0]
    x, y, psi = dead_reckon(pose, nu, dt).T
    b = basin
    out = (x < b.x_min) | (x > b.x_max) | (y < b.y_min) | (y > b.y_max)  # type: ignore[attr-defined]
    if np.any(out):
        i = int(np.flatnonzero(out)[0])
        raise ArgumentError(
            f"legs[{k}] (velocity) leaves the basin {i * dt:.1f} s after its start "
            f"(dead-reckoned reference at ({x[i]:.2f}, {y[i]:.2f}) m)"
        )
    return np.array([x[-1], y[-1], psi[-1]])


def check_mission(scenario: object) -> list[LegPlan]:
    """`plan_mission` of a scenario's legs (called by `Scenario` at construction)."""
    return plan_mission(
        scenario.legs,  # type: ignore[attr-defined]
        scenario.x0,  # type: ignore[attr-defined]
        control_dt=scenario.control_dt,  # type: ignore[attr-defined]
        basin=scenario.basin,  # type: ignore[attr-defined]
    )


# --------------------------------------------------------------------------- the sequencer
@dataclass(frozen=True)
class MissionLegResult:
    """Outcome of one leg as the sequencer saw it (on the estimate): index, kind, start and
    end times [s], and whether it completed (DP: held; velocity: ran its duration; path:
    reached the last waypoint) before its timeout."""

    index: int
    kind: str
    t_start: float
    t_end: float
    passed: bool


class MissionSequencer:
    """Step through a mission's legs; each tick it sets the mode and the references.

    Parameters
    ----------
    legs : sequence of Goal, VelocitySegment, PathLeg
    x0 : sequence of 6 float
        Initial state ``[x, y, psi, u, v, r]`` (the plan's start).
    control_dt : float
        Control period [s] (the plan's dead reckoning).
    basin : sim.scenario.Basin
    pos_margin_m, yaw_margin_rad : float
        Confidence margins [m], [rad] of decisions taken on the estimate (DP legs: as
        `GoalSequencer`; path legs: a waypoint counts as reached ``pos_margin_m`` further on).

    Attributes
    ----------
    mode : str
        Mode of the current leg (``dp``, ``velocity``, ``path``).
    eta_r, nu_d, nu_d_dot : numpy.ndarray (3,)
        References of the tick's DP and velocity modes (each held while its mode is off).
    wp_from, wp_to : numpy.ndarray (2,)
        The active path segment (NED [m]); ``U_d`` (1,) its surge speed [m/s].
    segment : int
        Active segment of the current path leg.
    reset_integral : bool
        True on a tick at which a path segment starts (a path leg's first, or a waypoint
        switch): the caller zeroes the tick's ILOS integral state ``y_int`` before the tick,
        so that the integral built up while turning onto one segment (it is meant for the
        cross current, whose path-frame component changes with the path angle) does not
        offset the next one.
    leg : int
        Current leg (``len(legs)`` once `done`).
    results : list of MissionLegResult
    """

    def __init__(
        self,
        legs: Sequence[Leg],
        x0: Sequence[float],
        *,
        control_dt: float,
        basin: object,
        pos_margin_m: float = 0.0,
        yaw_margin_rad: float = 0.0,
    ) -> None:
        if not legs:
            raise ArgumentError("a mission needs at least one leg")
        self.legs = tuple(legs)
        self.plan = plan_mission(self.legs, x0, control_dt=control_dt, basin=basin)
        self.kinds = tuple(p.kind for p in self.plan)
        self.pos_margin_m = float(pos_margin_m)
        self.yaw_margin_rad = float(yaw_margin_rad)
        self.eta_r = np.asarray(x0[:3], dtype=float).copy()
        self.nu_d = np.asarray(x0[3:6], dtype=float).copy()
        self.nu_d_dot = np.zeros(3)
        self.wp_from = np.zeros(2)
        self.wp_to = np.zeros(2)
        self.U_d = np.zeros(1)
        self.leg = 0
        self.segment = 0
        self.reset_integral = False
        self.mode = self.kinds[0]
        self.results: list[MissionLegResult] = []
        self._t0: float | None = None
        self._goal_seq: GoalSequencer | None = None

    @property
    def done(self) -> bool:
        """True when every leg has ended."""
        return self.leg >= len(self.legs)

    def update(self, t: float, x_hat: np.ndarray) -> None:
        """Advance with the estimate ``x_hat`` (6; any float sequence) at time ``t`` [s]; set
        mode and references.

        A leg that ends at ``t`` hands over at once: the next leg's references apply to this
        tick. After the last leg the references are held.
        """
        self.reset_integral = False
        while not self.done:
            if self._t0 is None:
                self._start(t)
            ended, passed = self._step(t, x_hat)
            if not ended:
                return
            self.results.append(
                MissionLegResult(self.leg, self.kinds[self.leg], self._t0, t, passed)
            )
            self.leg += 1
            self._t0 = None

    def _start(self, t: float) -> None:
        self._t0 = t
        leg = self.legs[self.leg]
        self.mode = self.kinds[self.leg]
        self.segment = 0
        self.reset_integral = isinstance(leg, PathLeg)
        if isinstance(leg, Goal):
            self._goal_seq = self.goal_sequencer(self.leg)

    def goal_sequencer(self, k: int) -> GoalSequencer:
        """A fresh `GoalSequencer` of DP leg ``k``: its one goal, the margins capped at half
        its tolerances."""
        leg = self.legs[k]
        if not isinstance(leg, Goal):
            raise ArgumentError(f"legs[{k}] is a {self.kinds[k]} leg, not a DP goal")
        return GoalSequencer(
            np.array([leg.eta]),
            leg.pos_tol_m,
            leg.yaw_tol_rad,
            leg.hold_s,
            leg.timeout_s,
            pos_margin_m=min(self.pos_margin_m, 0.5 * leg.pos_tol_m),
            yaw_margin_rad=min(self.yaw_margin_rad, 0.5 * leg.yaw_tol_rad),
        )

    def _step(self, t: float, x_hat: np.ndarray) -> tuple[bool, bool]:
        """Run the current leg at ``t``: ``(ended, completed)``."""
        leg, t0 = self.legs[self.leg], float(self._t0)  # type: ignore[arg-type]
        plan = self.plan[self.leg]
        if isinstance(leg, Goal):
            seq = self._goal_seq
            self.eta_r[:] = seq.update(t, x_hat)  # type: ignore[union-attr]
            if seq.done:  # type: ignore[union-attr]
                return True, seq.results[0].passed  # type: ignore[union-attr]
            return False, False
        if isinstance(leg, VelocitySegment):
            if t - t0 >= leg.duration_s - 1e-9:
                return True, True
            nu, nu_dot = _velocity_reference(leg, np.asarray(plan.start_nu), np.array([t - t0]))
            self.nu_d[:], self.nu_d_dot[:] = nu[0], nu_dot[0]
            return False, False
        wp = leg.waypoints
        last = len(wp) - 2
        reach = leg.acceptance_radius_m - self.pos_margin_m
        while True:
            a, b = np.asarray(wp[self.segment]), np.asarray(wp[self.segment + 1])
            d = b - a
            length = float(np.hypot(*d))
            # scalar operations (no BLAS dot, whose kernels may fuse multiply-adds): the
            # whole runs (gnc.whole_run_mission) repeat them bit for bit
            dx, dy = float(x_hat[0]) - float(a[0]), float(x_hat[1]) - float(a[1])
            along = (dx * float(d[0]) + dy * float(d[1])) / length
            if along < length - reach:
                break
            if self.segment == last:
                return True, True
            self.segment += 1
            self.reset_integral = True
        if t - t0 >= leg.timeout_s - 1e-9:
            return True, False
        s, _ = smoothstep(t - t0, leg.ramp_s)
        u0 = plan.start_nu[0]
        self.U_d[0] = u0 + float(s) * (leg.speed_m_s - u0)
        self.wp_from[:], self.wp_to[:] = a, b
        return False, False
