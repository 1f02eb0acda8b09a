"""The channel registry of the run logs: unit, frame and description of every logged channel.

One table (`REGISTRY`) covers every channel the simulation harness (`gnc.sim.loop`), the
hardware loop (`gnc.hardware.loop`, with the `gnc.hardware.gnc_stack` extras), the virtual
vessel (`gnc.hardware.virtual_vessel`) and the HIL merge (`gnc.hardware.hil`) write. Each
entry gives, per component of the sample, its name, unit and frame; `gnc.rt.runlog` attaches it
to a channel of that name when the log is written, so the header of a log is self-describing
and the exporters (`gnc log export`) carry the units into MCAP, Parquet and CSV.

**Units** are strings of the grammar `parse_unit` reads: products of the symbols ``s``, ``m``,
``kg``, ``N``, ``rad``, ``us`` with integer powers (``m/s^2``, ``N m``, ``rad/s``); ``1`` is a
dimensionless number (counts, codes, flags, normalised commands). A channel's ``unit`` is one
unit for every component or a ``", "``-separated list with one unit per component.

**Frames** (`gnc/codegen/conventions.md`): ``NED`` (earth-fixed north-east-down, the basin's
motion-capture frame), ``body`` (x forward, y starboard, z down), ``path`` (the LOS path's
tangential frame), ``none`` (no direction: time, counters, flags, pulse widths). Like
``unit``, a channel's ``frame`` is one frame or one per component.

Only the standard library is used (vessel side).

Examples
--------
>>> d = lookup("tau_cmd", (3,))
>>> d.unit, d.frame, d.components
('N, N, N m', 'body', ('X', 'Y', 'N'))
>>> parse_unit("N m") == parse_unit("kg m^2/s^2")
True
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

from gnc.errors import ArgumentError

__all__ = [
    "FRAMES",
    "REGISTRY",
    "ChannelEntry",
    "Described",
    "lookup",
    "parse_unit",
    "split_list",
    "unit_is_valid",
]

#: The frames a component may be given in (`gnc/codegen/conventions.md`).
FRAMES = ("NED", "body", "path", "none")

#: Unit symbols: (scale to SI, exponents of m, kg, s, rad).
_SYMBOLS: Mapping[str, tuple[float, tuple[int, int, int, int]]] = MappingProxyType(
    {
        "1": (1.0, (0, 0, 0, 0)),
        "m": (1.0, (1, 0, 0, 0)),
        "kg": (1.0, (0, 1, 0, 0)),
        "s": (1.0, (0, 0, 1, 0)),
        "us": (1e-6, (0, 0, 1, 0)),
        "rad": (1.0, (0, 0, 0, 1)),
        "N": (1.0, (1, 1, -2, 0)),
    }
)
_BASES = ("m", "kg", "s", "rad")
_TERM = re.compile(r"^([A-Za-z]+|1)(?:\^(-?\d+))?$")


def parse_unit(text: str) -> tuple[float, dict[str, int]]:
    """Scale to SI and base exponents of a unit string.

    Parameters
    ----------
    text : str
        ``numerator[/denominator]``, each a space-separated product of symbols ``s``, ``m``,
        ``kg``, ``N``, ``rad``, ``us`` (or ``1``) with an optional integer power ``^k``.

    Returns
    -------
    scale : float
        Factor to SI (``us``: 1e-6).
    dims : dict of str to int
        Non-zero exponents of ``m``, ``kg``, ``s``, ``rad``.

    Raises
    ------
    ArgumentError
        The string does not follow the grammar.
    """
    if not isinstance(text, str) or not text.strip():
        raise ArgumentError(f"unit must be a non-empty string, got {text!r}")
    num, sep, den = text.partition("/")
    if sep and (not den.strip() or "/" in den):
        raise ArgumentError(f"unit {text!r}: one '/' with a denominator")
    scale, exps = 1.0, [0, 0, 0, 0]
    for part, sign in ((num, 1), (den, -1)):
        terms = part.split()
        if not terms and sign == 1:
            raise ArgumentError(f"unit {text!r} has no numerator")
        for term in terms:
            m = _TERM.match(term)
            if m is None or m.group(1) not in _SYMBOLS:
                raise ArgumentError(
                    f"unit {text!r}: unknown term {term!r} (symbols: {', '.join(_SYMBOLS)})"
                )
            power = sign * int(m.group(2) or 1)
            s, e = _SYMBOLS[m.group(1)]
            scale *= s**power
            exps = [a + power * b for a, b in zip(exps, e, strict=True)]
    return scale, {b: e for b, e in zip(_BASES, exps, strict=True) if e}


def unit_is_valid(text: str) -> bool:
    """True if `parse_unit` reads ``text``."""
    try:
        parse_unit(text)
    except ArgumentError:
        return False
    return True


def split_list(text: str, n: int) -> tuple[str, ...] | None:
    """``text`` as ``n`` items: one item repeated, or exactly ``n`` ``", "``-separated items
    (None if the count does not fit)."""
    items = tuple(s.strip() for s in text.split(","))
    if len(items) == 1:
        return items * n
    return items if len(items) == n else None


@dataclass(frozen=True)
class Described:
    """Structured metadata of one channel of a given sample shape."""

    unit: str
    frame: str
    description: str
    components: tuple[str, ...]


@dataclass(frozen=True)
class ChannelEntry:
    """A registry entry: per component ``(name, unit, frame)`` for each sample size it comes in
    (``layouts``), or one ``(unit, frame)`` for every component (``each``) whose names come
    from the run metadata key ``labels`` when that list fits (else indices).

    A scalar channel has ``each`` and no components.
    """

    description: str
    each: tuple[str, str] | None = None
    layouts: Mapping[int, tuple[tuple[str, str, str], ...]] | None = None
    labels: str | None = None

    def describe(self, shape: tuple[int, ...], meta: Mapping[str, Any]) -> Described | None:
        """The metadata for a sample of ``shape`` (None if no layout has that size)."""
        n = 1
        for s in shape:
            n *= int(s)
        if self.layouts is not None:
            comps = self.layouts.get(n) if len(shape) == 1 else None
            if comps is None:
                return None
            return Described(
                _join([c[1] for c in comps]),
                _join([c[2] for c in comps]),
                self.description,
                tuple(c[0] for c in comps),
            )
        assert self.each is not None
        names: tuple[str, ...] = ()
        labels = meta.get(self.labels) if self.labels else None
        if len(shape) == 1 and isinstance(labels, Sequence) and not isinstance(labels, str):
            cand = tuple(_identifier(str(s)) for s in labels)
            if len(cand) == n and len(set(cand)) == n:
                names = cand
        return Described(self.each[0], self.each[1], self.description, names)


def _join(items: Sequence[str]) -> str:
    return items[0] if len(set(items)) == 1 else ", ".join(items)


def _identifier(label: str) -> str:
    s = re.sub(r"\W+", "_", label).strip("_")
    return s if s and not s[0].isdigit() else f"c_{s}"


# -- the components of the conventions (gnc/codegen/conventions.md) ------------------------------
_ETA3 = (("north", "m", "NED"), ("east", "m", "NED"), ("psi", "rad", "NED"))
_ETA6 = (
    ("north", "m", "NED"),
    ("east", "m", "NED"),
    ("down", "m", "NED"),
    ("phi", "rad", "NED"),
    ("theta", "rad", "NED"),
    ("psi", "rad", "NED"),
)
_NU3 = (("u", "m/s", "body"), ("v", "m/s", "body"), ("r", "rad/s", "body"))
_NU6 = (
    ("u", "m/s", "body"),
    ("v", "m/s", "body"),
    ("w", "m/s", "body"),
    ("p", "rad/s", "body"),
    ("q", "rad/s", "body"),
    ("r", "rad/s", "body"),
)
_ACC3 = (("u_dot", "m/s^2", "body"), ("v_dot", "m/s^2", "body"), ("r_dot", "rad/s^2", "body"))
_TAU3 = (("X", "N", "body"), ("Y", "N", "body"), ("N", "N m", "body"))
_TAU6 = (
    ("X", "N", "body"),
    ("Y", "N", "body"),
    ("Z", "N", "body"),
    ("K", "N m", "body"),
    ("M", "N m", "body"),
    ("N", "N m", "body"),
)
_NE = (("north", "m", "NED"), ("east", "m", "NED"))
_EULER = (("phi", "rad", "NED"), ("theta", "rad", "NED"), ("psi", "rad", "NED"))
_GYRO = (("p", "rad/s", "body"), ("q", "rad/s", "body"), ("r", "rad/s", "body"))
_TIME = ("s", "none")
_COUNT = ("1", "none")


def _e(description: str, **kw: Any) -> ChannelEntry:
    return ChannelEntry(description, **kw)


#: Every logged channel: name -> entry (data; `lookup` reads it).
REGISTRY: Mapping[str, ChannelEntry] = MappingProxyType(
    {
        # time and loop timing
        "t": _e("run time since the start (simulated or loop tick time k dt)", each=_TIME),
        "t_clock": _e("loop clock reading at the tick's wake-up", each=_TIME),
        "jitter_s": _e("wake-up jitter of the tick (actual - due)", each=_TIME),
        "compute_s": _e("wall time the tick took to compute", each=_TIME),
        "overrun": _e("1: the previous tick ended after its deadline", each=_COUNT),
        "armed": _e("1: the watchdog was armed (thrust allowed)", each=_COUNT),
        "safe_mask": _e("SAFE reasons, bitmask of gnc.hardware.watchdog.SafetyReason", each=_COUNT),
        "mode_id": _e("controller mode as an index into meta.modes (-1 unknown)", each=_COUNT),
        "mode": _e("multiplexer mode code set this tick (gnc.rt.modes.Mode)", each=_COUNT),
        "leg": _e("index of the active goal, segment or mission leg", each=_COUNT),
        # vessel state and estimate
        "x": _e("true state [eta; nu] of the plant", layouts={6: _ETA3 + _NU3, 12: _ETA6 + _NU6}),
        "x_hat": _e("observer estimate [eta; nu]", layouts={6: _ETA3 + _NU3, 12: _ETA6 + _NU6}),
        "pose": _e("newest motion-capture pose received", layouts={3: _ETA3, 6: _ETA6}),
        "pose_meas": _e(
            "motion-capture pose the tick received (NaN: no sample)", layouts={3: _ETA3}
        ),
        "pose_new": _e("1: a new pose sample arrived this tick", each=_COUNT),
        "pose_accepted": _e("1: a new pose entered the estimate (the gate passed)", each=_COUNT),
        "pose_age_s": _e("age of the newest pose the stack accepted", each=_TIME),
        "nis": _e("normalised innovation squared of the pose (0: no sample)", each=_COUNT),
        "imu_gyro": _e("IMU angular rate", layouts={3: _GYRO}),
        "imu_euler": _e("IMU attitude (Euler angles)", layouts={3: _EULER}),
        "state_fault": _e("1: the tick found a corrupted state port and reset it", each=_COUNT),
        # the MPC tick (gnc.tick_mpc)
        "mpc_status": _e(
            "MPC solve: 0 converged, 1 iteration cap, 2 non-finite or infeasible", each=_COUNT
        ),
        "mpc_fallback": _e("1: the MPC mode ran the DP PID's command instead", each=_COUNT),
        "mpc_cost": _e("MPC objective of the tick's solve (weighted, dimensionless)", each=_COUNT),
        "mpc_iters": _e("MPC solver iterations of the tick", each=_COUNT),
        "mpc_fallbacks": _e("ticks of mode mpc run on the DP PID fallback so far", each=_COUNT),
        # references
        "eta_d": _e("reference-filter pose", layouts={3: _ETA3}),
        "nu_d": _e("velocity reference (reference filter or segment)", layouts={3: _NU3}),
        "nu_d_dot": _e("acceleration reference", layouts={3: _ACC3}),
        "goal": _e("target pose of the active DP goal", layouts={3: _ETA3}),
        "eta_ref": _e("commanded target pose (operator command)", layouts={3: _ETA3}),
        "nu_ref": _e("commanded velocity (operator command)", layouts={3: _NU3}),
        "e_y": _e(
            "LOS cross-track error of the estimate, + starboard (0 off path mode)",
            each=("m", "path"),
        ),
        "psi_d": _e("LOS heading reference (0 off path mode)", each=("rad", "NED")),
        "wp_from": _e("start of the active path segment (NaN off path legs)", layouts={2: _NE}),
        "wp_to": _e("end of the active path segment (NaN off path legs)", layouts={2: _NE}),
        "U_d": _e("path surge speed reference (NaN off path legs)", each=("m/s", "body")),
        # loads, allocation and actuators
        "tau": _e("load on the hull from the thrusters", layouts={3: _TAU3, 6: _TAU6}),
        "tau_cmd": _e("load commanded by the controller", layouts={3: _TAU3}),
        "tau_ach": _e("load achieved by the allocated forces", layouts={3: _TAU3}),
        "f": _e(
            "thruster force components in layout order (commanded; the virtual vessel's: "
            "decoded from the pulses)",
            each=("N", "body"),
            labels="force_labels",
        ),
        "f_act": _e(
            "force components the hull got (actual angles and thrusts), layout order",
            each=("N", "body"),
            labels="force_labels",
        ),
        "alpha": _e(
            "servo angle per azimuth thruster (0 along +x, + towards +y)",
            each=("rad", "body"),
            labels="azimuth_names",
        ),
        "alpha_act": _e(
            "servo angle per azimuth at the tick (basin plant)",
            each=("rad", "body"),
            labels="azimuth_names",
        ),
        "alpha_cmd": _e(
            "servo angle commanded per azimuth", each=("rad", "body"), labels="azimuth_names"
        ),
        "health": _e(
            "1 healthy, 0 failed, per thruster in layout order",
            each=_COUNT,
            labels="thruster_names",
        ),
        "thrust_command": _e(
            "normalised thrust command per thruster (-1..1)", each=_COUNT, labels="thrusters"
        ),
        "thrust_angle": _e(
            "servo angle set-point per thruster", each=("rad", "body"), labels="thrusters"
        ),
        "thrust_N": _e(
            "thrust set-point per thruster after the calibration limits",
            each=("N", "body"),
            labels="thrusters",
        ),
        "saturated": _e("1: the thruster's set-point was limited", each=_COUNT, labels="thrusters"),
        "pulses_us": _e("PWM pulse width per output channel", each=("us", "none")),
    }
)


def lookup(
    name: str, shape: tuple[int, ...], meta: Mapping[str, Any] | None = None
) -> Described | None:
    """Registry metadata of channel ``name`` with per-sample ``shape`` (None if unknown).

    Parameters
    ----------
    name : str
        Channel name.
    shape : tuple of int
        Shape of one sample (``()`` scalar).
    meta : mapping, optional
        Run metadata; supplies component names (``force_labels``, ``thrusters``, ...).
    """
    entry = REGISTRY.get(name)
    if entry is None:
        return None
    return entry.describe(tuple(int(s) for s in shape), meta or {})
