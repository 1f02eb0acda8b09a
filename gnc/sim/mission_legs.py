"""The path-following leg of a mission (`sim.scenario.Scenario` ``legs``, `sim.mission`).

Frames and units: NED basin frame (x north, y east), metres, seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gnc.errors import ArgumentError

__all__ = ["PathLeg"]


@dataclass(frozen=True)
class PathLeg:
    """A path-following leg: LOS guidance along straight segments between waypoints.

    The fused tick's path mode (`gnc.tick`) steers with the bundle's ILOS along the active
    segment at the surge speed ``U_d``; the mission sequencer (`sim.mission`) switches to the
    next segment once the along-track distance on the current one reaches its length minus
    ``acceptance_radius_m`` (the vessel is abeam of a point that close to the waypoint), and
    the leg ends at the same condition on the last segment (or at ``timeout_s``: fails).

    Parameters
    ----------
    waypoints : tuple of (float, float)
        NED waypoints ``(x [m], y [m])``, at least two; consecutive ones at least
        ``2 acceptance_radius_m`` apart (a shorter segment would be skipped at once).
    speed_m_s : float
        Surge speed reference ``U_d`` [m/s]; positive.
    acceptance_radius_m : float
        Waypoint acceptance distance [m]; positive.
    timeout_s : float
        The leg fails when the last waypoint is not reached within this time [s].
    ramp_s : float
        ``U_d`` goes from the speed the previous leg ended with to ``speed_m_s`` along a
        quintic smoothstep of this length [s] (>= 0; 0: a step).
    settle_s : float
        Time from the leg's start and from each waypoint switch before the cross-track
        tolerance applies [s] (>= 0).
    cross_track_tol_m : float
        The leg passes when it reaches the last waypoint in time and the true cross-track
        error stays within this [m] wherever ``settle_s`` is over; positive.
    """

    waypoints: tuple[tuple[float, float], ...]
    speed_m_s: float = 0.2
    acceptance_radius_m: float = 0.5
    timeout_s: float = 120.0
    ramp_s: float = 2.0
    settle_s: float = 15.0
    cross_track_tol_m: float = 0.25

    def __post_init__(self) -> None:
        try:
            wp = tuple((float(p[0]), float(p[1])) for p in self.waypoints if len(p) == 2)
            ok = len(wp) == len(self.waypoints) >= 2
        except (TypeError, ValueError):
            ok = False
        if not ok or not all(math.isfinite(v) for p in wp for v in p):
            raise ArgumentError(
                f"path waypoints must be at least 2 pairs of finite numbers (x, y), "
                f"got {self.waypoints!r}"
            )
        object.__setattr__(self, "waypoints", wp)
        for name in ("speed_m_s", "acceptance_radius_m", "timeout_s", "cross_track_tol_m"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0.0):
                raise ArgumentError(f"path leg {wp[0]}...: {name} must be positive, got {v!r}")
        for name in ("ramp_s", "settle_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ArgumentError(f"path leg {wp[0]}...: {name} must be non-negative, got {v!r}")
        for k in range(len(wp) - 1):
            d = math.hypot(wp[k + 1][0] - wp[k][0], wp[k + 1][1] - wp[k][1])
            if d < 2.0 * self.acceptance_radius_m:
                raise ArgumentError(
                    f"path leg: waypoints {k} and {k + 1} are {d:.3g} m apart, less than twice "
                    f"acceptance_radius_m = {self.acceptance_radius_m} m"
                )
