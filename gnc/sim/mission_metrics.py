"""Per-leg metrics of a mission run, recomputed from its log alone (true state).

DP legs are judged as DP goals are (`sim.metrics.legs_from_log`), velocity legs as velocity
segments (`sim.metrics.velocity_metrics`), each on its own span of the log. A path leg: the
true cross-track error ``e_y = -(x - x_a) sin(pi_p) + (y - y_a) cos(pi_p)`` [m] of the true
position against the segment ``a -> b`` that was active at each tick (``pi_p`` its NED
angle; the log's ``wp_from``, ``wp_to``), its RMSE and maximum; it reached the last waypoint
when the true along-track distance on the last segment came within ``acceptance_radius_m``
of its end, and passes when that happened before ``timeout_s`` and ``|e_y|`` stayed within
``cross_track_tol_m`` wherever ``settle_s`` had passed since the leg's start and since the
last waypoint switch (right after a switch ``|e_y|`` is about the acceptance radius by
construction: the vessel turns onto the next segment from that far before the corner).
Mode switches: the largest change of any ``tau_cmd`` entry from one tick to the next over
the tick at which the mode changed and the `SWITCH_WINDOW_S` after it (the multiplexer holds
the output at the switch and lets the captured offset decay over its blend time, so a bump
would show in that window).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace

import numpy as np

from gnc.rt.modes import Mode
from gnc.sim.metrics import (
    AllLegsPass,
    LegMetrics,
    SegmentMetrics,
    _thrust,
    legs_from_log,
    velocity_metrics,
)

__all__ = [
    "SWITCH_WINDOW_S",
    "MissionMetrics",
    "ModeSwitch",
    "PathLegMetrics",
    "mission_metrics",
    "mission_summary",
    "mission_table",
    "path_cross_track",
]


#: Window after a mode switch over which its bump is measured [s] (the multiplexer's blend
#: time, `gnc.control.mux.mux_function`).
SWITCH_WINDOW_S = 2.0


@dataclass(frozen=True)
class PathLegMetrics:
    """One path leg: span [s], time to the last waypoint [s] (None: not reached), true
    cross-track RMSE and maximum [m] over the judged part (after ``settle_s``), pass flag."""

    index: int
    waypoints: tuple[tuple[float, float], ...]
    t_start: float
    t_end: float
    time_to_last_s: float | None
    cross_track_rmse_m: float
    cross_track_max_m: float
    passed: bool


@dataclass(frozen=True)
class ModeSwitch:
    """A mode change at tick time ``t`` [s] into leg ``leg``, and the largest change of a
    ``tau_cmd`` entry from one tick to the next within `SWITCH_WINDOW_S` of it [N or N m]."""

    t: float
    leg: int
    mode_from: str
    mode_to: str
    tau_jump: float


@dataclass(frozen=True)
class MissionMetrics(AllLegsPass):
    """Everything `mission_metrics` derives from a mission log."""

    legs: tuple[LegMetrics | SegmentMetrics | PathLegMetrics, ...]
    kinds: tuple[str, ...]
    switches: tuple[ModeSwitch, ...]
    thrust_impulse_N_s: float
    mean_total_thrust_N: float
    duration_s: float


def path_cross_track(
    xy: np.ndarray, wp_from: np.ndarray, wp_to: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cross-track ``e_y`` [m] (+ starboard), along-track ``s`` [m] and segment length [m] of
    NED positions ``xy`` (N, 2) against segments ``wp_from -> wp_to`` (N, 2 each)."""
    d = np.asarray(wp_to, float) - np.asarray(wp_from, float)
    length = np.hypot(d[:, 0], d[:, 1])
    c, s = d[:, 0] / length, d[:, 1] / length
    dx, dy = xy[:, 0] - wp_from[:, 0], xy[:, 1] - wp_from[:, 1]
    return -dx * s + dy * c, dx * c + dy * s, length


def _path_leg(
    k: int, leg: Mapping, t: np.ndarray, x: np.ndarray, log: Mapping, idx: np.ndarray
) -> PathLegMetrics:
    wp = np.asarray(leg["waypoints"], dtype=float)
    if idx.size == 0:
        return PathLegMetrics(k, tuple(map(tuple, wp)), np.nan, np.nan, None, np.nan, np.nan, False)
    own = idx[np.isfinite(np.asarray(log["wp_from"])[idx, 0])]  # the leg's own ticks
    t0 = float(t[idx[0]])
    wf, wt = np.asarray(log["wp_from"])[own], np.asarray(log["wp_to"])[own]
    e_y = path_cross_track(x[own, :2], wf, wt)[0]
    # judged once settle_s has passed since the leg started or the segment last changed
    new = np.r_[
        True, np.any(np.diff(wf, axis=0) != 0, axis=1) | np.any(np.diff(wt, axis=0) != 0, axis=1)
    ]
    t_seg = np.maximum.accumulate(np.where(new, t[own], -np.inf))
    judged = t[own] >= np.maximum(t_seg, t0) + float(leg["settle_s"]) - 1e-9
    # reached: on the last segment (active at the tick, or the tick that ended the leg)
    a, b = wp[-2], wp[-1]
    on_last = np.all(np.abs(wt - b) < 1e-12, axis=1) & np.all(np.abs(wf - a) < 1e-12, axis=1)
    cand = np.concatenate([own[on_last], idx[-1:] if idx[-1] not in own else []]).astype(int)
    _e, along, length = path_cross_track(
        x[cand, :2], np.tile(a, (cand.size, 1)), np.tile(b, (cand.size, 1))
    )
    hit = np.flatnonzero(along >= length - float(leg["acceptance_radius_m"]) - 1e-12)
    t_last = float(t[cand[hit[0]]] - t0) if hit.size else None
    e_j = np.abs(e_y[judged])
    rmse = float(np.sqrt(np.mean(e_j**2))) if e_j.size else float("nan")
    e_max = float(e_j.max()) if e_j.size else float("nan")
    passed = bool(
        t_last is not None
        and t_last <= float(leg["timeout_s"]) + 1e-9
        and e_j.size > 0
        and e_max <= float(leg["cross_track_tol_m"])
    )
    wps = tuple(tuple(float(v) for v in p) for p in wp)
    return PathLegMetrics(k, wps, t0, float(t[idx[-1]]), t_last, rmse, e_max, passed)


def mission_metrics(log: Mapping[str, np.ndarray], legs: Sequence[Mapping]) -> MissionMetrics:
    """Per-leg metrics of a mission run from its log channels.

    Parameters
    ----------
    log : mapping
        Channels ``t`` (N,), ``x`` (N, 6) true 3 DOF state, ``leg`` (N,), ``mode`` (N,),
        ``nu_d`` (N, 3), ``tau_cmd`` (N, 3), ``f`` (N, n_f), ``wp_from``, ``wp_to`` (N, 2).
    legs : sequence of dict
        The scenario's legs (``Scenario.to_dict()["legs"]``, each with its ``kind``).
    """
    t = np.asarray(log["t"])
    x = np.asarray(log["x"])
    leg = np.asarray(log["leg"])
    out: list = []
    for k, g in enumerate(legs):
        idx = np.flatnonzero(leg == k)
        if idx.size and idx[-1] + 1 < t.size:
            idx = np.append(idx, idx[-1] + 1)  # the tick that ended the leg judged it
        sub = {name: np.asarray(log[name])[idx] for name in ("t", "x", "nu_d", "f")}
        if g["kind"] == "dp":
            sub["leg"] = np.zeros(idx.size)
            fields = {n: v for n, v in g.items() if n != "kind"}
            out.append(replace(legs_from_log(sub, [fields])[0], index=k))
        elif g["kind"] == "velocity":
            if idx.size == 0:
                out.append(
                    SegmentMetrics(k, tuple(g["nu"]), np.nan, np.nan, None, *[np.nan] * 2, False)
                )
                continue
            out.append(replace(velocity_metrics(sub, [g]).legs[0], index=k))
        else:
            out.append(_path_leg(k, g, t, x, log, idx))
    names = {float(m): m.label for m in Mode}
    mode = np.asarray(log["mode"])
    tau = np.asarray(log["tau_cmd"])
    step = np.r_[0.0, np.abs(np.diff(tau, axis=0)).max(axis=1)] if t.size else np.zeros(0)
    switches = tuple(
        ModeSwitch(
            float(t[n]),
            int(leg[n]),
            names.get(float(mode[n - 1]), "?"),
            names.get(float(mode[n]), "?"),
            float(step[(t >= t[n] - 1e-9) & (t <= t[n] + SWITCH_WINDOW_S + 1e-9)].max()),
        )
        for n in np.flatnonzero(np.diff(mode) != 0) + 1
    )
    impulse, mean_thrust = _thrust(t, np.asarray(log["f"]))
    return MissionMetrics(
        legs=tuple(out),
        kinds=tuple(str(g["kind"]) for g in legs),
        switches=switches,
        thrust_impulse_N_s=impulse,
        mean_total_thrust_N=mean_thrust,
        duration_s=float(t[-1] - t[0]) if t.size else 0.0,
    )


def _figures(leg: object) -> str:
    if isinstance(leg, PathLegMetrics):
        reach = "-" if leg.time_to_last_s is None else f"{leg.time_to_last_s:.1f} s"
        return (
            f"cross-track RMSE {leg.cross_track_rmse_m:.3f} m, max {leg.cross_track_max_m:.3f} m,"
            f" last waypoint after {reach}"
        )
    if isinstance(leg, SegmentMetrics):
        return (
            f"max speed error {leg.speed_max_m_s:.4f} m/s, "
            f"max yaw-rate error {np.degrees(leg.yaw_rate_max_rad_s):.3f} deg/s"
        )
    settle = "-" if leg.settling_time_s is None else f"{leg.settling_time_s:.1f} s"  # type: ignore[attr-defined]
    goal = ", ".join(f"{float(v):.3g}" for v in leg.goal)  # type: ignore[attr-defined]
    return f"goal ({goal}), settled after {settle}"  # type: ignore[attr-defined]


def mission_table(m: MissionMetrics) -> str:
    """The legs of a mission (kind, span, key figures, pass) and its mode switches."""
    head = f"{'leg':>3} {'kind':<9}{'start [s]':>10}{'end [s]':>10}  {'pass':<5} figures"
    lines = [head, "-" * 100]
    for kind, leg in zip(m.kinds, m.legs, strict=True):
        lines.append(
            f"{leg.index:>3} {kind:<9}{leg.t_start:>10.2f}{leg.t_end:>10.2f}  "
            f"{'yes' if leg.passed else 'NO':<5} {_figures(leg)}"
        )
    lines.append("")
    lines.append(f"mode switches: {len(m.switches)}")
    for s in m.switches:
        lines.append(
            f"  t = {s.t:8.2f} s  leg {s.leg}: {s.mode_from} -> {s.mode_to}, "
            f"max |d tau_cmd| per tick within {SWITCH_WINDOW_S:g} s {s.tau_jump:.4f}"
        )
    lines.append(
        f"thrust impulse {m.thrust_impulse_N_s:.2f} N s, mean total thrust "
        f"{m.mean_total_thrust_N:.3f} N, duration {m.duration_s:.2f} s"
    )
    return "\n".join(lines)


def mission_summary(runs: Sequence[MissionMetrics]) -> str:
    """Pass count per leg and overall over seeded runs."""
    n = len(runs)
    lines = [f"{'leg':>3} {'kind':<9}{'passed':>10}", "-" * 22]
    for k, kind in enumerate(runs[0].kinds):
        lines.append(f"{k:>3} {kind:<9}{sum(r.legs[k].passed for r in runs):>6} / {n}")
    lines.append(f"runs passed: {sum(r.passed for r in runs)} / {n}")
    return "\n".join(lines)
