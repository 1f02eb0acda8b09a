"""The admissible envelope of the control stack's references and manual loads.

Every reference that enters `gnc.rt.stack.ControlStack.tick` (and every set-point of the hardware
command path, `hardware.netproto.UdpCommandSource`) is checked against a
`ReferenceEnvelope` before it touches a compiled state: a value that is not finite or lies
outside the envelope is rejected with a counted reason and the previous valid value is kept,
so no reachable input can drive the reference filter, the integrators or the allocator into
absurd (and, through ``cos``/``sin`` of a huge angle, NaN) states.

Envelope (3 DOF, NED basin frame, body velocities):

- ``eta_r = [x, y, psi]``: ``x`` in ``x_range``, ``y`` in ``y_range`` [m] (default: the
  MC-Lab basin, 32 m x 6.4 m centred on the origin, grown by a 1 m margin), ``|psi| <=
  psi_max`` [rad];
- ``nu_d = [u, v, r]``: ``|nu_d| <= nu_max`` per entry [m/s, m/s, rad/s];
- ``nu_d_dot``: ``|nu_d_dot| <= nu_dot_max`` per entry [m/s^2, m/s^2, rad/s^2];
- ``tau_manual = [X, Y, N]``: inside the per-axis range the thrusters can give,
  ``tau_lo <= tau <= tau_hi`` [N, N, N m] (`attainable_load_box`).

Only NumPy and the standard library are imported (the module runs on the vessel).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from gnc.errors import ArgumentError, DimensionError
from gnc.rt.manifest import ThrusterLayout

__all__ = ["BASIN_X_M", "BASIN_Y_M", "REFERENCE_NAMES", "ReferenceEnvelope", "attainable_load_box"]

#: MC-Lab basin outline in the NED basin frame [m] (32 m x 6.4 m, centred; `sim.scenario.Basin`).
BASIN_X_M = (-16.0, 16.0)
BASIN_Y_M = (-3.2, 3.2)
#: The references the envelope knows.
REFERENCE_NAMES = (
    "eta_r", "nu_d", "nu_d_dot", "tau_manual", "wp_from", "wp_to", "U_d", "omega_wave"
)  # fmt: skip


def attainable_load_box(
    layout: ThrusterLayout | Mapping[str, Any],
) -> tuple[np.ndarray, np.ndarray]:
    """Per-axis range ``(tau_lo, tau_hi)`` (3,) [N, N, N m] of ``tau = B f`` over every force
    vector the thrusters can give.

    For axis ``j`` the bound is the sum over thrusters of the support of the thruster's force
    set in the directions ``+-B[j, sl]``: a fixed thruster ``f in [f_min, f_max]`` gives
    ``[min(b f_min, b f_max), max(...)]``; an azimuth (disc of radius ``R``) ``+-R |b|_2``; a
    vectored thruster (box ``|F_x|, |F_y| <= R``) ``+-R |b|_1``. Any attainable load lies in
    the box (it is the box hull of the attainable set).

    Parameters
    ----------
    layout : mapping
        A bundle's ``manifest.layout`` (`gnc.rt.manifest.ThrusterLayout`) or its JSON form
        (`gnc.allocation.layout_meta`), 3 DOF ``B``.

    Returns
    -------
    tau_lo, tau_hi : numpy.ndarray
        Lower and upper bounds (3,).
    """
    if isinstance(layout, ThrusterLayout):
        B = layout.B
        thrusters = [(t.index, t.n_forces, t.kind, t.force_min_N, t.force_max_N)
                     for t in layout.thrusters]  # fmt: skip
    else:
        B = np.asarray(layout["B"], dtype=float)
        thrusters = [(int(t["index"]), int(t["n_forces"]), t["kind"],
                      float(t["force_min_N"]) if t["kind"] == "fixed" else 0.0,
                      float(t["force_max_N"]))
                     for t in layout["thrusters"]]  # fmt: skip
    if B.ndim != 2 or B.shape[0] != 3:
        raise DimensionError(f"layout B must be (3, n), got {B.shape}")
    lo, hi = np.zeros(3), np.zeros(3)
    for i, n, kind, f_min, f_max in thrusters:
        b = B[:, i : i + n]
        if kind == "fixed":
            a, c = b[:, 0] * f_min, b[:, 0] * f_max
            lo += np.minimum(a, c)
            hi += np.maximum(a, c)
        else:
            norm = np.linalg.norm(b, axis=1) if kind == "azimuth" else np.abs(b).sum(axis=1)
            lo -= f_max * norm
            hi += f_max * norm
    return lo, hi


def _pair(name: str, value: Sequence[float]) -> tuple[float, float]:
    lo, hi = (float(v) for v in value)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ArgumentError(f"{name} must be two finite increasing numbers, got {value!r}")
    return lo, hi


def _triple(name: str, value: Sequence[float] | None) -> tuple[float, float, float] | None:
    if value is None:
        return None
    v = tuple(float(x) for x in value)
    if len(v) != 3 or not all(math.isfinite(x) and x > 0.0 for x in v):
        raise ArgumentError(f"{name} must be 3 positive finite numbers, got {value!r}")
    return v  # type: ignore[return-value]


@dataclass(frozen=True)
class ReferenceEnvelope:
    """Admissible references (module docstring); every field in SI units.

    Parameters
    ----------
    x_range, y_range : (float, float)
        Admissible NED set-point position [m].
    psi_max : float
        Largest ``|psi|`` of a set-point [rad] (an unwrapped heading of up to two turns).
    nu_max : (3,) float
        Largest ``|u|, |v|`` [m/s] and ``|r|`` [rad/s] of a velocity reference.
    nu_dot_max : (3,) float
        Largest ``|u_dot|, |v_dot|`` [m/s^2] and ``|r_dot|`` [rad/s^2].
    tau_lo, tau_hi : (3,) float or None
        Admissible manual load [N, N, N m] (`attainable_load_box`); None: finite only.
    """

    x_range: tuple[float, float] = (BASIN_X_M[0] - 1.0, BASIN_X_M[1] + 1.0)
    y_range: tuple[float, float] = (BASIN_Y_M[0] - 1.0, BASIN_Y_M[1] + 1.0)
    psi_max: float = 4.0 * math.pi
    nu_max: tuple[float, float, float] = (2.0, 2.0, 2.0)
    nu_dot_max: tuple[float, float, float] = (5.0, 5.0, 10.0)
    tau_lo: tuple[float, float, float] | None = None
    tau_hi: tuple[float, float, float] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "x_range", _pair("x_range", self.x_range))
        object.__setattr__(self, "y_range", _pair("y_range", self.y_range))
        if not (math.isfinite(float(self.psi_max)) and float(self.psi_max) > 0.0):
            raise ArgumentError(f"psi_max must be positive and finite, got {self.psi_max!r}")
        object.__setattr__(self, "nu_max", _triple("nu_max", self.nu_max))
        object.__setattr__(self, "nu_dot_max", _triple("nu_dot_max", self.nu_dot_max))
        if (self.tau_lo is None) != (self.tau_hi is None):
            raise ArgumentError("tau_lo and tau_hi must be given together")
        if self.tau_lo is not None:
            lo = tuple(float(v) for v in self.tau_lo)
            hi = tuple(float(v) for v in self.tau_hi)
            if (
                len(lo) != 3
                or len(hi) != 3
                or not all(
                    math.isfinite(a) and math.isfinite(b) and a <= 0.0 <= b
                    for a, b in zip(lo, hi, strict=True)
                )
            ):
                raise ArgumentError(
                    f"tau_lo <= 0 <= tau_hi must be 3 finite numbers each, got {lo}, {hi}"
                )
            object.__setattr__(self, "tau_lo", lo)
            object.__setattr__(self, "tau_hi", hi)

    @classmethod
    def for_layout(
        cls, layout: ThrusterLayout | Mapping[str, Any], **kwargs: Any
    ) -> ReferenceEnvelope:
        """The default envelope with the manual-load range of a thruster layout."""
        lo, hi = attainable_load_box(layout)
        return cls(tau_lo=tuple(lo), tau_hi=tuple(hi), **kwargs)

    def violation(self, name: str, value: np.ndarray) -> str | None:
        """Why the reference ``name`` (3,) is inadmissible (``"non_finite"``,
        ``"envelope"``), or None if it is admissible.

        Raises
        ------
        ArgumentError
            ``name`` is not one of `REFERENCE_NAMES`.
        """
        if name in ("wp_from", "wp_to", "U_d"):
            return self._path_violation(name, value)
        if name == "omega_wave":  # the passive observer's sea peak frequency [rad/s], 0: calm
            w = float(np.ravel(value)[0])
            if not math.isfinite(w):
                return "non_finite"
            return None if w >= 0.0 else "envelope"
        a, b, c = float(value[0]), float(value[1]), float(value[2])
        if not (math.isfinite(a) and math.isfinite(b) and math.isfinite(c)):
            return "non_finite"
        if name == "eta_r":
            ok = (
                self.x_range[0] <= a <= self.x_range[1]
                and self.y_range[0] <= b <= self.y_range[1]
                and abs(c) <= self.psi_max
            )
        elif name in ("nu_d", "nu_d_dot"):
            m = self.nu_max if name == "nu_d" else self.nu_dot_max
            ok = abs(a) <= m[0] and abs(b) <= m[1] and abs(c) <= m[2]
        elif name == "tau_manual":
            lo, hi = self.tau_lo, self.tau_hi
            ok = lo is None or (lo[0] <= a <= hi[0] and lo[1] <= b <= hi[1] and lo[2] <= c <= hi[2])
        else:
            raise ArgumentError(
                f"unknown reference {name!r}; the references are {', '.join(REFERENCE_NAMES)}"
            )
        return None if ok else "envelope"

    def _path_violation(self, name: str, value: np.ndarray) -> str | None:
        """Path-following references: a waypoint ``(x, y)`` [m] inside ``x_range`` x
        ``y_range``; the surge speed ``U_d`` [m/s] within ``nu_max[0]``."""
        v = [float(a) for a in np.ravel(value)]
        if not all(math.isfinite(a) for a in v):
            return "non_finite"
        if name == "U_d":
            ok = abs(v[0]) <= self.nu_max[0]
        else:
            x, y = v[0], v[1]
            ok = self.x_range[0] <= x <= self.x_range[1] and self.y_range[0] <= y <= self.y_range[1]
        return None if ok else "envelope"
