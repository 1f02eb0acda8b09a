"""Per-thruster views of a run log: layout and limits, commanded and actual forces and angles.

Shared by the thruster plots (`sim.plots`) and the actuator table (`sim.report`). Works on any
log of `sim.loop.run`: the ideal plant's (``f``, ``alpha``: commanded only) and the basin
plant's (also ``f_act``, the force the hull got, and ``alpha_cmd`` / ``alpha_act``, the
commanded and actual servo angles per azimuth).

Force components are in the body frame [N], in the layout order of ``meta["force_labels"]``;
angles [rad] are measured from body x towards body y (starboard).

The layout and its limits come from, in this order: ``meta["layout"]`` (a manifest layout,
`gnc.allocation.layout.layout_meta`), the vessel's fleet entry (``meta["scenario"]["vessel"]``),
or the force labels alone (no limits). ``meta["thruster_limits"]``, where present, overrides the
limits per thruster: ``{name: {"force_min_N": lo, "force_max_N": hi}}`` or ``{name: (lo, hi)}``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gnc.errors import ArgumentError, DimensionError, GncError
from gnc.rt.angles import wrap_angle

__all__ = [
    "NEAR_ZERO_FORCE_FRACTION",
    "AzimuthMotion",
    "ThrusterInfo",
    "ThrusterSeries",
    "azimuth_motion",
    "masked_angles",
    "servo_target",
    "thruster_layout",
    "thruster_series",
]

#: Angles are not drawn where the force is below this fraction of the thruster's maximum.
NEAR_ZERO_FORCE_FRACTION = 0.02

_KINDS = ("fixed", "azimuth", "vectored")


@dataclass(frozen=True)
class ThrusterInfo:
    """One thruster of the layout, as the plots need it.

    Parameters
    ----------
    name : str
        Thruster name (layout order).
    kind : {'fixed', 'azimuth', 'vectored'}
    index : int
        First entry of the thruster in the force vector ``f``.
    force_min_N, force_max_N : float or None
        Limits [N]: fixed: signed force range; azimuth: ``force_max_N`` bounds the magnitude;
        vectored: each component in ``[force_min_N, force_max_N]``. ``None``: unknown.
    servo_range_rad : (float, float) or None
        Mechanical servo range of an azimuth [rad]; ``None``: continuous or unknown.
    """

    name: str
    kind: str
    index: int
    force_min_N: float | None = None
    force_max_N: float | None = None
    servo_range_rad: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.kind not in _KINDS:
            raise ArgumentError(
                f"thruster {self.name}: kind must be one of {', '.join(_KINDS)}, got {self.kind!r}"
            )

    @property
    def n_forces(self) -> int:
        """Entries of ``f``: 1 for a fixed thruster, 2 (Fx, Fy) otherwise."""
        return 1 if self.kind == "fixed" else 2


def _from_layout_dicts(thrusters: list[Mapping[str, Any]]) -> list[ThrusterInfo]:
    return [
        ThrusterInfo(
            name=str(t["name"]),
            kind=str(t["kind"]),
            index=int(t["index"]),
            force_min_N=float(t["force_min_N"]) if t.get("force_min_N") is not None else None,
            force_max_N=float(t["force_max_N"]) if t.get("force_max_N") is not None else None,
            servo_range_rad=tuple(t["servo_range_rad"]) if t.get("servo_range_rad") else None,
        )
        for t in thrusters
    ]


def _from_fleet(vessel: str) -> list[ThrusterInfo] | None:
    from gnc.models import fleet

    try:
        params = fleet.load(vessel)
    except GncError:
        return None
    out, index = [], 0
    for t in params.thrusters:
        actuator = getattr(t, "actuator", None)
        servo = getattr(actuator, "servo_range_rad", None)
        out.append(
            ThrusterInfo(
                name=t.name,
                kind=t.kind,
                index=index,
                force_min_N=float(t.force_min_N),
                force_max_N=float(t.force_max_N),
                servo_range_rad=None if servo is None else (float(servo[0]), float(servo[1])),
            )
        )
        index += t.n_forces
    return out


def _from_labels(meta: Mapping[str, Any]) -> list[ThrusterInfo]:
    labels = list(meta.get("force_labels") or [])
    azimuths = set(meta.get("azimuth_names") or [])
    out, i = [], 0
    while i < len(labels):
        name = labels[i]
        if name.endswith("_Fx") and i + 1 < len(labels) and labels[i + 1] == name[:-3] + "_Fy":
            base = name[:-3]
            out.append(ThrusterInfo(base, "azimuth" if base in azimuths else "vectored", i))
            i += 2
        else:
            out.append(ThrusterInfo(name, "fixed", i))
            i += 1
    return out


def _limits_override(layout: list[ThrusterInfo], limits: Mapping[str, Any]) -> list[ThrusterInfo]:
    out = []
    for t in layout:
        lim = limits.get(t.name)
        if lim is None:
            out.append(t)
            continue
        if isinstance(lim, Mapping):
            lo, hi = lim.get("force_min_N", t.force_min_N), lim.get("force_max_N", t.force_max_N)
        else:
            try:
                lo, hi = (float(v) for v in lim)
            except (TypeError, ValueError):
                raise ArgumentError(
                    f"thruster_limits[{t.name!r}] must be (min, max) [N] or a mapping with "
                    f"force_min_N / force_max_N, got {lim!r}"
                ) from None
        out.append(
            ThrusterInfo(
                t.name,
                t.kind,
                t.index,
                None if lo is None else float(lo),
                None if hi is None else float(hi),
                t.servo_range_rad,
            )
        )
    return out


def thruster_layout(meta: Mapping[str, Any]) -> tuple[ThrusterInfo, ...]:
    """The thrusters of a run, in layout order, with their limits (see the module docstring).

    Parameters
    ----------
    meta : mapping
        The log's meta (``RunLog.meta``): ``scenario``, ``force_labels``, ``azimuth_names``,
        optionally ``layout`` and ``thruster_limits``.

    Returns
    -------
    tuple of ThrusterInfo

    Examples
    --------
    >>> [(t.name, t.kind, t.index) for t in thruster_layout({"force_labels": ["tunnel",
    ...     "port_Fx", "port_Fy"], "azimuth_names": ["port"]})]
    [('tunnel', 'fixed', 0), ('port', 'azimuth', 1)]
    """
    layout: list[ThrusterInfo] | None = None
    if isinstance(meta.get("layout"), Mapping) and meta["layout"].get("thrusters"):
        layout = _from_layout_dicts(list(meta["layout"]["thrusters"]))
    if layout is None:
        vessel = (meta.get("scenario") or {}).get("vessel")
        layout = _from_fleet(vessel) if vessel else None
        labels = meta.get("force_labels")
        if layout is not None and labels:
            n = sum(t.n_forces for t in layout)
            if n != len(labels):  # the log is not of the fleet's current layout
                layout = None
    if layout is None:
        layout = _from_labels(meta)
    limits = meta.get("thruster_limits")
    if isinstance(limits, Mapping):
        layout = _limits_override(layout, limits)
    return tuple(layout)


@dataclass(frozen=True)
class ThrusterSeries:
    """Commanded and actual force of one thruster over a run.

    Parameters
    ----------
    info : ThrusterInfo
    cmd : numpy.ndarray, shape (N, n_forces)
        Commanded (allocated) force components [N], body frame.
    act : numpy.ndarray or None, shape (N, n_forces)
        Force the hull got [N] (``f_act``); ``None`` for an ideal-plant log.
    alpha_cmd, alpha_act : numpy.ndarray or None, shape (N,)
        Azimuths: commanded and actual servo angle [rad] (``alpha_cmd`` falls back to the
        ``alpha`` channel); ``None`` otherwise or when not logged.
    """

    info: ThrusterInfo
    cmd: np.ndarray
    act: np.ndarray | None
    alpha_cmd: np.ndarray | None = None
    alpha_act: np.ndarray | None = None

    @staticmethod
    def _thrust(f: np.ndarray, kind: str) -> np.ndarray:
        return f[:, 0] if kind == "fixed" else np.hypot(f[:, 0], f[:, 1])

    @property
    def thrust_cmd(self) -> np.ndarray:
        """Commanded thrust [N]: signed for a fixed thruster, the magnitude otherwise."""
        return self._thrust(self.cmd, self.info.kind)

    @property
    def alpha_target(self) -> np.ndarray | None:
        """Commanded angle [rad] comparable with `alpha_act`: where the servo is modelled (the
        log has ``alpha_act``) the `servo_target` of ``alpha_cmd``, else ``alpha_cmd``
        wrapped."""
        if self.alpha_cmd is None:
            return None
        servo = self.info.servo_range_rad if self.alpha_act is not None else None
        return servo_target(self.alpha_cmd, servo)

    @property
    def thrust_act(self) -> np.ndarray | None:
        """Actual thrust [N] like `thrust_cmd`; ``None`` without ``f_act``."""
        return None if self.act is None else self._thrust(self.act, self.info.kind)


def _channel(log: Mapping[str, Any], name: str) -> np.ndarray | None:
    if name not in log:
        return None
    a = np.asarray(log[name], dtype=float)
    return a if a.size else None


def thruster_series(
    log: Mapping[str, Any], layout: tuple[ThrusterInfo, ...]
) -> list[ThrusterSeries]:
    """Split a log's ``f`` / ``f_act`` / ``alpha*`` channels per thruster.

    Parameters
    ----------
    log : mapping
        Channels ``f`` (N, n_f) [N]; optionally ``f_act`` (N, n_f) [N], ``alpha`` /
        ``alpha_cmd`` / ``alpha_act`` (N, n_azimuth) [rad], azimuths in layout order.
    layout : tuple of ThrusterInfo
        From `thruster_layout`.

    Returns
    -------
    list of ThrusterSeries
        One per thruster, in layout order.
    """
    f = np.asarray(log["f"], dtype=float)
    n_f = sum(t.n_forces for t in layout)
    if f.ndim != 2 or f.shape[1] != n_f:
        raise DimensionError(f"f must be (N, {n_f}) for this layout, got {f.shape}")
    f_act = _channel(log, "f_act")
    if f_act is not None and f_act.shape != f.shape:
        raise DimensionError(f"f_act must be {f.shape} like f, got {f_act.shape}")
    a_cmd = _channel(log, "alpha_cmd")
    if a_cmd is None:
        a_cmd = _channel(log, "alpha")
    a_act = _channel(log, "alpha_act")
    n_az = sum(t.kind == "azimuth" for t in layout)
    for name, a in (("alpha_cmd", a_cmd), ("alpha_act", a_act)):
        if a is not None and a.reshape(f.shape[0], -1).shape[1] != n_az:
            raise DimensionError(f"{name} must be (N, {n_az}) (one per azimuth), got {a.shape}")
    out, j = [], 0
    for t in layout:
        sl = slice(t.index, t.index + t.n_forces)
        angles: dict[str, np.ndarray | None] = {"alpha_cmd": None, "alpha_act": None}
        if t.kind == "azimuth":
            for key, a in (("alpha_cmd", a_cmd), ("alpha_act", a_act)):
                angles[key] = None if a is None else a.reshape(f.shape[0], -1)[:, j]
            j += 1
        out.append(ThrusterSeries(t, f[:, sl], None if f_act is None else f_act[:, sl], **angles))
    return out


def masked_angles(
    alpha: np.ndarray,
    thrust: np.ndarray,
    force_max_N: float | None,
    *,
    fraction: float = NEAR_ZERO_FORCE_FRACTION,
) -> np.ndarray:
    """Angles with NaN where the thrust is near zero (its direction means nothing there).

    Parameters
    ----------
    alpha : array_like, shape (N,)
        Angles (any unit).
    thrust : array_like, shape (N,)
        Thrust magnitude [N] at the same samples.
    force_max_N : float or None
        The thruster's maximum [N]; ``None``: the largest ``|thrust|`` of the series.
    fraction : float
        Threshold as a fraction of ``force_max_N``.

    Returns
    -------
    numpy.ndarray, shape (N,)
        ``alpha`` where ``|thrust| >= fraction * force_max_N``, NaN elsewhere.

    Examples
    --------
    >>> masked_angles(np.array([0.1, 0.2, 0.3]), np.array([1.0, 0.01, 0.5]), 1.0).tolist()
    [0.1, nan, 0.3]
    """
    alpha = np.asarray(alpha, dtype=float)
    thrust = np.abs(np.asarray(thrust, dtype=float))
    if alpha.shape != thrust.shape:
        raise DimensionError(
            f"alpha and thrust must have one shape, got {alpha.shape}, {thrust.shape}"
        )
    ref = force_max_N if force_max_N is not None else (float(thrust.max()) if thrust.size else 0.0)
    return np.where(thrust >= fraction * ref, alpha, np.nan)


def servo_target(alpha: np.ndarray, servo_range_rad: tuple[float, float] | None) -> np.ndarray:
    """Servo angle [rad] that realises a commanded force direction within a servo range.

    The rule of the basin plant (`gnc.plant`): a direction outside ``(lo, hi)`` is reached by
    reversing the thrust, i.e. the servo turns to the opposite angle (``alpha + pi``, wrapped),
    clipped to the range. Without a range the direction itself (wrapped) is the target.

    Parameters
    ----------
    alpha : array_like, shape (N,)
        Commanded force directions [rad] (body x towards body y).
    servo_range_rad : (float, float) or None
        ``(lo, hi)`` [rad], ``lo < 0 < hi``.

    Returns
    -------
    numpy.ndarray, shape (N,)
        Servo angles [rad]; NaN stays NaN.

    Examples
    --------
    >>> np.degrees(servo_target(np.radians([30.0, 150.0, -120.0]), (-np.pi / 2, np.pi / 2)))
    array([ 30., -30.,  60.])
    """
    w = np.asarray(wrap_angle(np.asarray(alpha, dtype=float)), dtype=float)
    if servo_range_rad is None:
        return w
    lo, hi = servo_range_rad
    out = (w > hi) | (w < lo)
    return np.clip(np.where(out, wrap_angle(w + np.pi), w), lo, hi)


@dataclass(frozen=True)
class AzimuthMotion:
    """How far an azimuth angle series moved.

    Parameters
    ----------
    travel_deg : float
        Total rotation, the sum of the wrapped sample-to-sample changes' magnitudes [deg].
    max_step_deg : float
        Largest change between two samples [deg].
    max_rate_deg_s : float
        ``max_step_deg`` over the sample period [deg/s].
    n_jumps : int
        Samples whose change exceeds the threshold.
    """

    travel_deg: float
    max_step_deg: float
    max_rate_deg_s: float
    n_jumps: int


def azimuth_motion(alpha: np.ndarray, dt: float, *, jump_deg: float = 10.0) -> AzimuthMotion:
    """Travel, largest step and count of jumps of an angle series [rad] sampled every ``dt``.

    Parameters
    ----------
    alpha : array_like, shape (N,)
        Angles [rad].
    dt : float
        Sample period [s]; positive.
    jump_deg : float
        A change larger than this between two samples counts as a jump [deg].

    Returns
    -------
    AzimuthMotion

    Examples
    --------
    >>> m = azimuth_motion(np.radians([170.0, -170.0, -170.0, 0.0]), 0.02)
    >>> round(m.travel_deg, 6), round(m.max_step_deg, 6), m.n_jumps
    (190.0, 170.0, 2)
    """
    if not (math.isfinite(dt) and dt > 0.0):
        raise ArgumentError(f"dt must be positive, got {dt!r}")
    a = np.asarray(alpha, dtype=float)
    step = np.degrees(np.abs(wrap_angle(np.diff(a)))) if a.size > 1 else np.zeros(0)
    max_step = float(step.max()) if step.size else 0.0
    return AzimuthMotion(
        travel_deg=float(step.sum()),
        max_step_deg=max_step,
        max_rate_deg_s=max_step / dt,
        n_jumps=int(np.sum(step > jump_deg)),
    )
