"""What the live view draws: the scene (basin, hulls, thrusters, goals) and one frame row per tick.

The page receives one `Scene` (JSON) and then frame rows: float64 vectors whose entries are
named by `Scene.columns`. Every source (a run log, the simulation harness, the hardware loop)
is turned into the same rows by `frame_rows`, vectorised over ticks, from channels named as in
the run logs (`gnc.sim.loop`, `gnc.hardware.loop`).

Frames and units: NED basin frame (x north, y east) [m], headings [rad] from north toward east,
thrust vectors in the body frame (x forward, y starboard) [N]; the page draws north up and east
right. Errors: ``e_pos`` the horizontal distance to the goal [m] (to the reference where no goal
is set), ``e_yaw`` the wrapped heading error [deg].
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from gnc.models import fleet
from gnc.rt.angles import wrap_angle

__all__ = [
    "BASE_COLUMNS",
    "BasinOutline",
    "GoalMark",
    "Scene",
    "ThrusterMark",
    "VesselMark",
    "frame_rows",
    "vessel_mark",
]

#: Columns every frame row starts with (then four per thruster, `thruster_columns`).
BASE_COLUMNS = (
    "t",  # s
    "x", "y", "psi",  # displayed pose: true (sim, HIL) or measured (hardware) [m, m, rad]
    "x_hat", "y_hat", "psi_hat",  # estimate [m, m, rad]
    "x_ref", "y_ref", "psi_ref",  # reference-filter pose (or the set-point) [m, m, rad]
    "x_goal", "y_goal", "psi_goal",  # goal pose, NaN without one [m, m, rad]
    "leg",  # index of the active leg (NaN: none)
    "e_pos",  # m
    "e_yaw",  # deg
    "armed",  # 1 armed, 0 safe, NaN not applicable (simulation)
)  # fmt: skip


def thruster_columns(names: list[str] | tuple[str, ...]) -> tuple[str, ...]:
    """Per thruster: commanded and actual body-frame force ``(Fx, Fy)`` [N]."""
    return tuple(f"{n}.{q}" for n in names for q in ("fx_cmd", "fy_cmd", "fx_act", "fy_act"))


@dataclass(frozen=True)
class BasinOutline:
    """The basin walls in the NED basin frame [m] (MC-Lab: 32 m x 6.4 m, centred on the
    motion-capture origin)."""

    x_min: float = -16.0
    x_max: float = 16.0
    y_min: float = -3.2
    y_max: float = 3.2


@dataclass(frozen=True)
class ThrusterMark:
    """One thruster: body position ``(x, y)`` [m], kind, unit direction (fixed), force range
    [N], and where its force entries start in the allocated vector ``f``."""

    name: str
    kind: str
    x: float
    y: float
    direction: tuple[float, float]
    max_force_N: float
    index: int


@dataclass(frozen=True)
class VesselMark:
    """A hull as the page draws it: length ``L`` and beam ``B`` [m] of the fleet file."""

    name: str
    display_name: str
    L: float
    B: float
    thrusters: tuple[ThrusterMark, ...]


@dataclass(frozen=True)
class GoalMark:
    """A DP goal pose ``(x, y, psi)`` [m, m, rad] with its position [m] and yaw [rad]
    tolerances, and the index of its leg in the scenario (missions mix leg kinds)."""

    eta: tuple[float, float, float]
    pos_tol_m: float
    yaw_tol_rad: float
    leg: int = 0


@dataclass(frozen=True)
class Scene:
    """Everything drawn once: the page's first message.

    ``n_legs`` counts the scenario's legs (DP goals, velocity segments or mission legs);
    ``source`` is ``"replay"``, ``"sim"`` or ``"hardware"``; ``columns`` names the entries of
    every frame row; ``paths`` are the waypoint polylines of path legs (NED [m]); ``channels``
    maps the source log's channels to their ``unit``, ``frame`` and ``description`` (the run
    log's metadata, `gnc.rt.runlog.ChannelSpec`); ``metrics`` is the panel of
    `gnc.view.panel.metric_panel` (None until known).
    """

    source: str
    title: str
    vessel: VesselMark
    basin: BasinOutline = field(default_factory=BasinOutline)
    goals: tuple[GoalMark, ...] = ()
    n_legs: int = 0
    paths: tuple[tuple[tuple[float, float], ...], ...] = ()
    channels: Mapping[str, Mapping[str, str]] = field(default_factory=dict)
    metrics: Mapping[str, Any] | None = None

    @property
    def columns(self) -> tuple[str, ...]:
        """Names of the entries of a frame row."""
        return BASE_COLUMNS + thruster_columns([t.name for t in self.vessel.thrusters])

    def to_json(self) -> dict[str, Any]:
        """The JSON message (``type: "scene"``)."""
        doc = asdict(self)
        doc["channels"] = {k: dict(v) for k, v in self.channels.items()}
        doc["metrics"] = None if self.metrics is None else dict(self.metrics)
        return {"type": "scene", "columns": list(self.columns), **doc}


def vessel_mark(vessel: str) -> VesselMark:
    """The hull and thruster layout of a fleet vessel (`gnc.models.fleet`)."""
    p = fleet.load(vessel)
    marks, index = [], 0
    for t in p.thrusters:
        d = np.asarray(t.direction, dtype=float)[:2]
        marks.append(
            ThrusterMark(
                name=t.name,
                kind=t.kind,
                x=float(t.position[0]),
                y=float(t.position[1]),
                direction=(float(d[0]), float(d[1])),
                max_force_N=float(t.max_force_N),
                index=index,
            )
        )
        index += 1 if t.kind == "fixed" else 2
    return VesselMark(p.name, p.display_name, float(p.L), float(p.B), tuple(marks))


def scenario_marks(scenario: Mapping[str, Any] | None) -> dict[str, Any]:
    """``basin``, ``goals`` (DP), ``n_legs`` and ``paths`` (waypoint polylines) of a scenario
    dict (``Scenario.to_dict()``): keyword arguments of `Scene`."""
    if not scenario:
        return {}
    b = scenario.get("basin") or {}
    basin = BasinOutline(**{k: float(v) for k, v in b.items() if k in BasinOutline.__annotations__})
    goals = [_goal(g, k) for k, g in enumerate(scenario.get("goals") or ())]
    paths = []
    legs = scenario.get("legs") or ()
    for k, leg in enumerate(legs):
        if leg.get("kind") == "dp":
            goals.append(_goal(leg, k))
        elif leg.get("kind") == "path":
            paths.append(tuple((float(p[0]), float(p[1])) for p in leg["waypoints"]))
    n_legs = len(legs) or len(goals) or len(scenario.get("segments") or ())
    return {"basin": basin, "goals": tuple(goals), "n_legs": n_legs, "paths": tuple(paths)}


def _goal(g: Mapping[str, Any], leg: int) -> GoalMark:
    eta = tuple(float(v) for v in g["eta"])
    tol_p, tol_y = float(g.get("pos_tol_m", 0.25)), float(g.get("yaw_tol_rad", 0.1))
    return GoalMark(eta, tol_p, tol_y, leg)  # type: ignore[arg-type]


def _col(arrays: Mapping[str, np.ndarray], name: str, n: int, width: int) -> np.ndarray | None:
    if name not in arrays:
        return None
    a = np.asarray(arrays[name], dtype=float).reshape(n, -1)
    return a if a.shape[1] >= width else None


def _pose3(a: np.ndarray) -> np.ndarray:
    """``[x, y, psi]`` of a 3 DOF state (6 or 3 entries) or a 6 DOF pose / state (6 or 12)."""
    if a.shape[1] == 12:
        return a[:, [0, 1, 5]]
    return a[:, :3]


def frame_rows(arrays: Mapping[str, np.ndarray], vessel: VesselMark) -> np.ndarray:
    """Frame rows ``(N, len(columns))`` from run-log channels (``(N, ...)`` arrays).

    Pose: ``x`` (true state, sim or HIL) else ``pose`` (measured, hardware); estimate
    ``x_hat``; reference ``eta_d`` else ``eta_ref``; goal ``goal``; commanded forces ``f``
    (allocated vector, layout of ``vessel``); actual forces ``f_act`` (basin plant, same
    layout) else ``thrust_N`` along ``thrust_angle`` (hardware calibration output).
    """
    t = np.asarray(arrays["t"], dtype=float).reshape(-1)
    n = t.size
    nan3 = np.full((n, 3), np.nan)
    out = np.full((n, len(BASE_COLUMNS) + 4 * len(vessel.thrusters)), np.nan)
    out[:, 0] = t
    x = _col(arrays, "x", n, 3)
    if x is None:
        x = _col(arrays, "pose", n, 6)
    pose = nan3 if x is None else _pose3(x)
    x_hat = _col(arrays, "x_hat", n, 3)
    ref = _col(arrays, "eta_d", n, 3)
    if ref is None:
        ref = _col(arrays, "eta_ref", n, 3)
    goal = _col(arrays, "goal", n, 3)
    out[:, 1:4] = pose
    out[:, 4:7] = nan3 if x_hat is None else x_hat[:, :3]
    out[:, 7:10] = nan3 if ref is None else ref[:, :3]
    out[:, 10:13] = nan3 if goal is None else goal[:, :3]
    if "leg" in arrays:
        out[:, 13] = np.asarray(arrays["leg"], dtype=float).reshape(n)
    target = out[:, 10:13].copy()
    missing = ~np.isfinite(target[:, 0])
    target[missing] = out[missing, 7:10]
    out[:, 14] = np.hypot(pose[:, 0] - target[:, 0], pose[:, 1] - target[:, 1])
    out[:, 15] = np.degrees(wrap_angle(pose[:, 2] - target[:, 2]))
    if "armed" in arrays:
        out[:, 16] = np.asarray(arrays["armed"], dtype=float).reshape(n)
    f = _col(arrays, "f", n, 1)
    f_act = _col(arrays, "f_act", n, 1)
    thrust_n, thrust_a = _col(arrays, "thrust_N", n, 1), _col(arrays, "thrust_angle", n, 1)
    base = len(BASE_COLUMNS)
    for k, th in enumerate(vessel.thrusters):
        c = base + 4 * k
        if f is not None:
            out[:, c : c + 2] = _body_force(f, th)
        if f_act is not None:
            out[:, c + 2 : c + 4] = _body_force(f_act, th)
        elif thrust_n is not None and k < thrust_n.shape[1]:
            mag = thrust_n[:, k]
            if th.kind == "fixed":
                out[:, c + 2] = mag * th.direction[0]
                out[:, c + 3] = mag * th.direction[1]
            else:
                ang = thrust_a[:, k] if thrust_a is not None else np.zeros(n)
                out[:, c + 2] = mag * np.cos(ang)
                out[:, c + 3] = mag * np.sin(ang)
    return out


def _body_force(f: np.ndarray, th: ThrusterMark) -> np.ndarray:
    """Body-frame ``(Fx, Fy)`` [N] of one thruster from an allocated force vector ``f``."""
    i = th.index
    if th.kind == "fixed":
        if f.shape[1] <= i:
            return np.full((f.shape[0], 2), np.nan)
        return f[:, i : i + 1] * np.asarray(th.direction)
    if f.shape[1] <= i + 1:
        return np.full((f.shape[0], 2), np.nan)
    return f[:, i : i + 2]


def title_of(meta: Mapping[str, Any], vessel: VesselMark) -> str:
    """``"C/S Voyager · four_corner"``-like title of a run."""
    sc = meta.get("scenario") or {}
    name = sc.get("name") if isinstance(sc, Mapping) else None
    parts = [str(meta.get("vessel_display_name") or vessel.display_name)]
    if name:
        parts.append(str(name))
    return " · ".join(parts)


def finite_or_none(v: float) -> float | None:
    """JSON-safe number: None for NaN and infinities."""
    return float(v) if math.isfinite(v) else None
