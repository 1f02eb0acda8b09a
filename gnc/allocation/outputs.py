"""Per-actuator hardware commands from an allocated force vector (NumPy only, no CasADi).

Runs from a layout description alone (the bundle contract's `gnc.rt.manifest.ThrusterLayout`,
``rt.manifest.layout``, or its JSON form `gnc.allocation.layout.layout_meta`), so the hardware
loop needs neither CasADi nor the fleet files.

- fixed / tunnel: ``{"force": f, "command": f / max_force_N}`` ([N] and the lab's normalised
  command in ``[command_min, command_max]``);
- azimuth: ``{"angle": alpha, "force": F, "rotation": d_alpha}``: ``alpha`` in ``(-pi, pi]``
  [rad] from the body x axis toward starboard, ``F = |(Fx, Fy)|`` [N]; among the angles that
  realise the force (and, with ``allow_reverse``, the reversed angle with a negative force) the
  one nearest the previous angle is chosen, so the thruster takes the shorter rotation
  ``d_alpha`` in ``[-pi, pi]``; a zero force keeps the previous angle;
- vectored (VSP): ``{"Fx": Fx, "Fy": Fy}`` [N].

With ``angles`` (the allocator's output ``alpha``: its servo angle after the step, one per
azimuth in layout order) the azimuth's ``angle`` is that angle, also at zero force, and its
``force`` the component of ``(Fx, Fy)`` along it: ``F`` whenever the force points along the
servo, ``-F`` when it points against it (thrust reversal of a servo with a limited range);
the allocators guarantee one of the two above `ZERO_FORCE_N`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np

from gnc.errors import ArgumentError, check_finite, check_shape
from gnc.rt.angles import wrap_angle
from gnc.rt.manifest import ThrusterLayout

__all__ = ["CommandMapper", "azimuth_angle_series", "commands_from_forces"]

#: A planar force below this magnitude [N] keeps the previous azimuth angle.
ZERO_FORCE_N = 1e-9


def _azimuth(fx: float, fy: float, prev: float, allow_reverse: bool) -> tuple[float, float, float]:
    prev = float(prev)
    if fx * fx + fy * fy < ZERO_FORCE_N**2:  # the test `azimuth_angle_series` repeats
        return wrap_angle(prev, upper=True), 0.0, 0.0
    mag = math.hypot(fx, fy)
    alpha = math.atan2(fy, fx)
    d = wrap_angle(alpha - prev, upper=True)
    force = mag
    if allow_reverse:
        d_rev = wrap_angle(alpha + math.pi - prev, upper=True)
        if abs(d_rev) < abs(d):
            d, force = d_rev, -mag
    return wrap_angle(prev + d, upper=True), force, d


def _servo_angles(angles: Any, shape: tuple[int, ...], allow_reverse: bool) -> np.ndarray:
    """The allocator's servo angles, checked (finite, ``shape``)."""
    if allow_reverse:
        raise ArgumentError(
            "allow_reverse cannot be combined with the allocator's angles (its servo model "
            "does not reverse)"
        )
    return check_finite("angles", check_shape("angles", angles, shape))


class _Thruster(NamedTuple):
    name: str
    kind: str
    index: int
    max_force_N: float


def _thrusters(
    layout: ThrusterLayout | Mapping[str, Any] | tuple[int, tuple[_Thruster, ...]],
) -> tuple[int, tuple[_Thruster, ...]]:
    """``(n_forces, thrusters)`` of a layout: typed, its JSON form, or already read."""
    if isinstance(layout, tuple):
        return layout
    if isinstance(layout, ThrusterLayout):
        return layout.n_forces, tuple(
            _Thruster(t.name, t.kind, t.index, t.max_force_N) for t in layout.thrusters
        )
    return int(layout["n_forces"]), tuple(
        _Thruster(str(t["name"]), str(t["kind"]), int(t["index"]),
                  float(t.get("max_force_N", t.get("force_max_N"))))
        for t in layout["thrusters"]
    )  # fmt: skip


def commands_from_forces(
    f: np.ndarray,
    meta: ThrusterLayout | Mapping[str, Any],
    previous_angles: Mapping[str, float] | None = None,
    *,
    allow_reverse: bool = False,
    angles: np.ndarray | None = None,
) -> dict[str, dict[str, float]]:
    """Convert the force vector ``f`` into one command dict per actuator.

    Parameters
    ----------
    f : array_like, shape (n_forces,)
        Allocated forces [N], ordered as in ``meta["labels"]``.
    meta : dict
        The layout: ``rt.manifest.layout`` (`gnc.rt.manifest.ThrusterLayout`) or its JSON
        form (`layout_meta`; only ``n_forces`` and the thrusters' ``name``, ``kind``,
        ``index`` and ``max_force_N`` are read).
    previous_angles : dict, optional
        Last commanded angle [rad] per azimuth name (default 0).
    allow_reverse : bool
        Allow an azimuth to reverse its thrust (negative ``force``) when that is the shorter
        rotation (not with ``angles``).
    angles : array_like, shape (n_azimuth,), optional
        The allocator's servo angles [rad] (its ``alpha`` output, azimuths in layout order):
        commanded as they are instead of being derived from the force.

    Returns
    -------
    dict
        ``{name: command}`` with the command dicts described in the module docstring.
    """
    n, thrusters = _thrusters(meta)
    f = check_finite("f", check_shape("f", f, (n,)))
    prev = previous_angles or {}
    fl = f.tolist()
    n_az = sum(t.kind == "azimuth" for t in thrusters)
    servo = None
    if angles is not None:
        servo = _servo_angles(angles, (n_az,), allow_reverse).tolist()
    out: dict[str, dict[str, float]] = {}
    k_az = 0
    for t in thrusters:
        i, kind, name = t.index, t.kind, t.name
        if kind == "fixed":
            out[name] = {"force": fl[i], "command": fl[i] / t.max_force_N}
        elif kind == "azimuth":
            if servo is None:
                angle, force, rot = _azimuth(fl[i], fl[i + 1], prev.get(name, 0.0), allow_reverse)
            else:
                angle = wrap_angle(servo[k_az], upper=True)
                force = fl[i] * math.cos(angle) + fl[i + 1] * math.sin(angle)
                rot = wrap_angle(angle - float(prev.get(name, 0.0)), upper=True)
            k_az += 1
            out[name] = {"angle": angle, "force": force, "rotation": rot}
        elif kind == "vectored":
            out[name] = {"Fx": fl[i], "Fy": fl[i + 1]}
        else:
            raise ArgumentError(f"thruster {name}: unknown kind {kind!r} in the layout")
    return out


@dataclass
class CommandMapper:
    """Stateful mapper keeping each azimuth's last angle for continuity.

    Parameters
    ----------
    meta : dict
        The layout (``rt.manifest.layout`` or `layout_meta`, see `commands_from_forces`).
    allow_reverse : bool
        See `commands_from_forces`.

    Examples
    --------
    >>> meta = {"n_forces": 2, "thrusters": [{"name": "a", "kind": "azimuth", "index": 0,
    ...         "force_max_N": 1.0}]}
    >>> m = CommandMapper(meta)
    >>> round(m([0.0, 0.5])["a"]["angle"], 6)
    1.570796
    """

    meta: ThrusterLayout | Mapping[str, Any]
    allow_reverse: bool = False
    angles: dict[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self._layout = _thrusters(self.meta)  # read once, not every tick

    def __call__(
        self, f: np.ndarray, angles: np.ndarray | None = None
    ) -> dict[str, dict[str, float]]:
        """Commands for ``f`` (with ``angles``: the allocator's servo angles [rad], see
        `commands_from_forces`); remembers the azimuth angles for the next call."""
        cmds = commands_from_forces(
            f, self._layout, self.angles, allow_reverse=self.allow_reverse, angles=angles
        )
        for name, c in cmds.items():
            if "angle" in c:
                self.angles[name] = c["angle"]
        return cmds


def azimuth_angle_series(
    f: np.ndarray,
    meta: ThrusterLayout | Mapping[str, Any],
    *,
    allow_reverse: bool = False,
    previous_angles: Mapping[str, float] | None = None,
    angles: np.ndarray | None = None,
) -> np.ndarray:
    """Azimuth angles a `CommandMapper` would command for a series of force vectors.

    Parameters
    ----------
    f : array_like, shape (n, n_forces)
        Allocated forces [N] per sample, ordered as in ``meta["labels"]``.
    meta : dict
        The layout (``rt.manifest.layout`` or `layout_meta`, see `commands_from_forces`).
    allow_reverse : bool
        See `commands_from_forces` (the angles then depend on the path: computed sample by
        sample; otherwise vectorised).
    previous_angles : dict, optional
        Angle [rad] per azimuth before the first sample (default 0).
    angles : array_like, shape (n, n_azimuth), optional
        The allocator's servo angles [rad] per sample (its ``alpha`` output): the commanded
        angles are these, wrapped, also at zero force (not with ``allow_reverse``).

    Returns
    -------
    numpy.ndarray, shape (n, n_azimuth)
        Angles [rad] in ``(-pi, pi]``, azimuths in layout order; equal to calling one
        `CommandMapper` on every row (to rounding).
    """
    n_f, thrusters = _thrusters(meta)
    f = check_finite("f", check_shape("f", f, (None, n_f)))
    azimuths = [t for t in thrusters if t.kind == "azimuth"]
    if angles is not None:
        a = _servo_angles(angles, (f.shape[0], len(azimuths)), allow_reverse)
        a = np.asarray(wrap_angle(a, upper=True), dtype=float)
        return a.reshape(f.shape[0], len(azimuths))
    prev = previous_angles or {}
    out = np.empty((f.shape[0], len(azimuths)))
    for j, t in enumerate(azimuths):
        i, name = t.index, t.name
        fx, fy = f[:, i], f[:, i + 1]
        if allow_reverse:
            a = float(prev.get(name, 0.0))
            for n in range(f.shape[0]):
                a = _azimuth(float(fx[n]), float(fy[n]), a, True)[0]
                out[n, j] = a
            continue
        # Without reversal the nearest realising angle is atan2 itself; a zero force keeps
        # the previous angle (forward fill from the initial one).
        alpha = np.asarray(wrap_angle(np.arctan2(fy, fx), upper=True), dtype=float).reshape(-1)
        zero = fx * fx + fy * fy < ZERO_FORCE_N**2
        last = np.where(zero, -1, np.arange(f.shape[0]))
        np.maximum.accumulate(last, out=last)
        init = wrap_angle(float(prev.get(name, 0.0)), upper=True)
        out[:, j] = np.where(last >= 0, alpha[np.maximum(last, 0)], init)
    return out
