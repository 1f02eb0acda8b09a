"""Newtons -> normalised command -> pulse width, per thruster: the ONE place where the
actuator limits are applied (and counted).

For each thruster a calibration table maps force [N] to the normalised command ``c`` (linear,
``c = F / max_force_N``, until bollard-pull data exist; any monotonic table of
``(force_N, command)`` pairs is accepted), ``c`` is clamped to the thruster's limits, and the
ESC pulse width is piecewise linear through ``(-1, min), (0, centre), (1, max)`` [us] (e.g.
Voyager: tunnel 1300/1500/1700 us, azimuths 1475/1575/1675 us). An azimuth's angle [rad]
maps linearly onto its servo pulse through ``(angle_min, servo_min), (0, servo_centre),
(angle_max, servo_max)``; an angle outside the servo's range is reached by reversing the
thrust (angle + pi, force -F) where the ESC is bidirectional, else clamped.

Every clamp (force beyond the table's command range, angle beyond the servo range) sets the
thruster's bit in the frame's ``saturated`` flags and increments `Calibration.saturation_counts`.
"""

from __future__ import annotations

import bisect
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from gnc.errors import ArgumentError, ParameterError
from gnc.hardware.interfaces import ThrusterSetpoint, ThrusterSpec
from gnc.rt.angles import wrap_angle

__all__ = [
    "ActuatorFrame",
    "Calibration",
    "ThrusterCalibration",
    "f_from_setpoints",
    "setpoints_from_f",
]


def _increasing(name: str, values: Sequence[float], n: int | None = None) -> np.ndarray:
    arr = np.array(values, dtype=float)
    if arr.ndim != 1 or (n is not None and arr.size != n) or arr.size < 2:
        raise ParameterError(f"{name} must be {n or '>= 2'} numbers, got {values!r}")
    if not np.all(np.isfinite(arr)) or np.any(np.diff(arr) <= 0.0):
        raise ParameterError(f"{name} must be finite and strictly increasing, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _interp(x: float, xp: Sequence[float], fp: Sequence[float]) -> float:
    """``numpy.interp`` for one scalar (end values held outside ``xp``), ~10x faster."""
    if x <= xp[0]:
        return float(fp[0])
    if x >= xp[-1]:
        return float(fp[-1])
    i = bisect.bisect_right(xp, x)
    x0, x1 = xp[i - 1], xp[i]
    return float(fp[i - 1] + (fp[i] - fp[i - 1]) * (x - x0) / (x1 - x0))


@dataclass(frozen=True)
class ThrusterCalibration:
    """The actuator chain of one thruster.

    Parameters
    ----------
    spec : ThrusterSpec
        Name, kind, force scale and command limits.
    esc_channel : int
        PWM output channel of the ESC.
    pulse_us : sequence of 3 float
        ESC pulse [us] at normalised command -1, 0, 1.
    table_force_N, table_command : sequence of float, optional
        Calibration table (strictly increasing both); default linear
        ``[-max_force_N, max_force_N] -> [-1, 1]``.
    servo_channel : int, optional
        PWM channel of the azimuth servo (azimuth thrusters only).
    servo_pulse_us : sequence of 3 float
        Servo pulse [us] at ``angle_min``, 0, ``angle_max``.
    servo_angle_rad : sequence of 2 float
        Servo range ``(angle_min, angle_max)`` [rad], ``angle_min < 0 < angle_max``.
    """

    spec: ThrusterSpec
    esc_channel: int
    pulse_us: tuple[float, float, float] = (1300.0, 1500.0, 1700.0)
    table_force_N: tuple[float, ...] | None = None
    table_command: tuple[float, ...] | None = None
    servo_channel: int | None = None
    servo_pulse_us: tuple[float, float, float] = (500.0, 1500.0, 2500.0)
    servo_angle_rad: tuple[float, float] = (-np.pi / 2, np.pi / 2)
    _tf: tuple[float, ...] = field(init=False, repr=False)
    _tc: tuple[float, ...] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        name = self.spec.name
        object.__setattr__(
            self, "pulse_us", tuple(_increasing(f"{name}.pulse_us", self.pulse_us, 3))
        )
        if (self.table_force_N is None) != (self.table_command is None):
            raise ParameterError(f"{name}: give both table_force_N and table_command, or neither")
        if self.table_force_N is None:
            tf = (-self.spec.max_force_N, self.spec.max_force_N)
            tc = (-1.0, 1.0)
        else:
            tf = tuple(_increasing(f"{name}.table_force_N", self.table_force_N).tolist())
            tc = tuple(_increasing(f"{name}.table_command", self.table_command, len(tf)).tolist())
        object.__setattr__(self, "_tf", tf)
        object.__setattr__(self, "_tc", tc)
        if self.spec.kind == "fixed":
            if self.servo_channel is not None:
                raise ParameterError(f"{name}: a fixed thruster has no servo_channel")
        else:
            if self.servo_channel is None:
                raise ParameterError(f"{name}: a {self.spec.kind} thruster needs servo_channel")
            object.__setattr__(
                self,
                "servo_pulse_us",
                tuple(_increasing(f"{name}.servo_pulse_us", self.servo_pulse_us, 3).tolist()),
            )
            lo, hi = _increasing(f"{name}.servo_angle_rad", self.servo_angle_rad, 2)
            if not lo < 0.0 < hi:
                raise ParameterError(f"{name}: servo_angle_rad must bracket 0, got {(lo, hi)}")
            object.__setattr__(self, "servo_angle_rad", (float(lo), float(hi)))

    @property
    def command_limits(self) -> tuple[float, float]:
        """Normalised command range after which the command is clamped."""
        if self.spec.kind == "fixed":
            return self.spec.command_min, self.spec.command_max
        return -self.spec.command_max, self.spec.command_max

    def command_from_force(self, force_N: float) -> tuple[float, bool]:
        """Normalised command of a force [N] and whether it was clamped."""
        c = float(_interp(force_N, self._tf, self._tc))
        lo, hi = self.command_limits
        # beyond the table ends np.interp holds the end value: that is a clamp too
        clamped = force_N < self._tf[0] or force_N > self._tf[-1] or c < lo or c > hi
        return min(max(c, lo), hi), bool(clamped)

    def force_from_command(self, command: float) -> float:
        """Inverse of the table: force [N] of a normalised command."""
        return float(_interp(command, self._tc, self._tf))

    def pulse_from_command(self, command: float) -> float:
        """ESC pulse [us], piecewise linear through (-1, min), (0, centre), (1, max)."""
        return float(_interp(command, (-1.0, 0.0, 1.0), self.pulse_us))

    def command_from_pulse(self, pulse_us: float) -> float:
        """Inverse of `pulse_from_command` (clamped to [-1, 1])."""
        return float(_interp(pulse_us, self.pulse_us, (-1.0, 0.0, 1.0)))

    def servo_pulse_from_angle(self, angle_rad: float) -> float:
        lo, hi = self.servo_angle_rad
        return float(_interp(angle_rad, (lo, 0.0, hi), self.servo_pulse_us))

    def angle_from_servo_pulse(self, pulse_us: float) -> float:
        lo, hi = self.servo_angle_rad
        return float(_interp(pulse_us, self.servo_pulse_us, (lo, 0.0, hi)))

    def azimuth_in_range(self, force_N: float, angle_rad: float) -> tuple[float, float, bool]:
        """Bring ``(force, angle)`` into the servo range: reverse if the ESC allows, else
        clamp. Returns ``(force, angle, clamped)``."""
        lo, hi = self.servo_angle_rad
        a = wrap_angle(angle_rad)
        if lo <= a <= hi:
            return force_N, a, False
        b = wrap_angle(a + np.pi)
        if self.command_limits[0] < 0.0 and lo <= b <= hi:
            return -force_N, b, False
        return force_N, min(max(a, lo), hi), True


@dataclass(frozen=True)
class ActuatorFrame:
    """The outputs of one tick.

    ``pulses_us`` (n_channels,) per PWM channel (NaN: channel unused); per thruster (in order):
    ``command`` normalised, ``angle_rad`` servo angle (NaN for fixed), ``force_N`` the force
    the clamped command produces [N], ``saturated`` whether a limit was hit.
    """

    pulses_us: np.ndarray
    command: np.ndarray
    angle_rad: np.ndarray
    force_N: np.ndarray
    saturated: np.ndarray


class Calibration:
    """The actuator chain of a vessel: thruster calibrations and their PWM channels.

    Parameters
    ----------
    thrusters : sequence of ThrusterCalibration
        In the order of the allocation's force vector ``f``.
    n_channels : int, optional
        PWM channels (default 16, one PCA9685).
    """

    def __init__(self, thrusters: Sequence[ThrusterCalibration], *, n_channels: int = 16) -> None:
        self.thrusters = tuple(thrusters)
        if not self.thrusters:
            raise ParameterError("a calibration needs at least one thruster")
        names = [t.spec.name for t in self.thrusters]
        if len(set(names)) != len(names):
            raise ParameterError(f"thruster names must be unique, got {names}")
        used: list[int] = []
        for t in self.thrusters:
            used += [t.esc_channel] + ([t.servo_channel] if t.servo_channel is not None else [])
        if len(set(used)) != len(used) or min(used) < 0 or max(used) >= n_channels:
            raise ParameterError(
                f"PWM channels must be unique and in 0..{n_channels - 1}, got {used}"
            )
        self.n_channels = int(n_channels)
        self.names = tuple(names)
        self.specs = tuple(t.spec for t in self.thrusters)
        self.n_forces = sum(s.n_forces for s in self.specs)
        self.saturation_counts = np.zeros(len(self.thrusters), dtype=np.int64)
        self._last_angle = np.zeros(len(self.thrusters))

    def apply(self, setpoints: Sequence[ThrusterSetpoint]) -> ActuatorFrame:
        """Clamp and convert set-points (thruster order) into a frame; counts saturations."""
        n = len(self.thrusters)
        if len(setpoints) != n:
            raise ArgumentError(
                f"need {n} set-points ({', '.join(self.names)}), got {len(setpoints)}"
            )
        pulses = np.full(self.n_channels, np.nan)
        command = np.zeros(n)
        angle = np.full(n, np.nan)
        force = np.zeros(n)
        sat = np.zeros(n, dtype=bool)
        for i, (cal, sp) in enumerate(zip(self.thrusters, setpoints, strict=True)):
            F = float(sp.force_N)
            if not np.isfinite(F):
                raise ArgumentError(f"{cal.spec.name}: force must be finite, got {F}")
            ang_clamped = False
            if cal.spec.kind != "fixed":
                a = self._last_angle[i] if sp.angle_rad is None else float(sp.angle_rad)
                if not np.isfinite(a):
                    raise ArgumentError(f"{cal.spec.name}: angle must be finite, got {a}")
                if F != 0.0 or sp.angle_rad is not None:
                    F, a, ang_clamped = cal.azimuth_in_range(F, a)
                self._last_angle[i] = a
                angle[i] = a
                pulses[cal.servo_channel] = cal.servo_pulse_from_angle(a)
            c, clamped = cal.command_from_force(F)
            command[i] = c
            force[i] = cal.force_from_command(c)
            sat[i] = clamped or ang_clamped
            pulses[cal.esc_channel] = cal.pulse_from_command(c)
        self.saturation_counts += sat
        return ActuatorFrame(pulses, command, angle, force, sat)

    def neutral(self) -> ActuatorFrame:
        """Zero thrust on every ESC (centre pulse), servos holding their last angle."""
        return self.apply([ThrusterSetpoint(0.0, None) for _ in self.thrusters])

    def decode(self, pulses_us: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Invert a frame of pulses (the virtual vessel's actuator model).

        Returns
        -------
        f : ndarray, shape (n_forces,)
            Allocation-ordered forces [N] (fixed: along direction; azimuth: body Fx, Fy).
        force_N : ndarray, shape (n_thrusters,)
            Signed force per thruster [N].
        angle_rad : ndarray, shape (n_thrusters,)
            Servo angle per thruster (NaN for fixed) [rad].
        """
        pulses_us = np.asarray(pulses_us, dtype=float)
        force = np.zeros(len(self.thrusters))
        angle = np.full(len(self.thrusters), np.nan)
        for i, cal in enumerate(self.thrusters):
            w = pulses_us[cal.esc_channel]
            force[i] = 0.0 if np.isnan(w) else cal.force_from_command(cal.command_from_pulse(w))
            if cal.servo_channel is not None:
                ws = pulses_us[cal.servo_channel]
                angle[i] = 0.0 if np.isnan(ws) else cal.angle_from_servo_pulse(ws)
        setpoints = [
            ThrusterSetpoint(float(F), None if np.isnan(a) else float(a))
            for F, a in zip(force, angle, strict=True)
        ]
        return f_from_setpoints(self.specs, setpoints), force, angle

    @classmethod
    def from_config(
        cls, specs: Sequence[ThrusterSpec], table: Mapping[str, Mapping], *, n_channels: int = 16
    ) -> Calibration:
        """From thruster specs and a per-name mapping of `ThrusterCalibration` fields (the
        ``[thrusters.<name>]`` tables of the hardware config)."""
        cals = []
        for s in specs:
            if s.name not in table:
                raise ParameterError(f"calibration has no entry for thruster {s.name!r}")
            entry = dict(table[s.name])
            for key in ("pulse_us", "servo_pulse_us", "servo_angle_rad"):
                if key in entry:
                    entry[key] = tuple(entry[key])
            for key in ("table_force_N", "table_command"):
                if key in entry:
                    entry[key] = tuple(entry[key])
            allowed = {
                "esc_channel", "pulse_us", "table_force_N", "table_command", "servo_channel",
                "servo_pulse_us", "servo_angle_rad",
            }  # fmt: skip
            unknown = set(entry) - allowed
            if unknown:
                raise ParameterError(
                    f"thruster {s.name}: unknown calibration keys {sorted(unknown)}; "
                    f"allowed {sorted(allowed)}"
                )
            cals.append(ThrusterCalibration(spec=s, **entry))
        return cls(cals, n_channels=n_channels)


def setpoints_from_f(specs: Sequence[ThrusterSpec], f: np.ndarray) -> list[ThrusterSetpoint]:
    """Per-thruster set-points from an allocated force vector ``f`` [N].

    Fixed: the signed force. Azimuth / vectored: magnitude ``|(Fx, Fy)|`` and angle
    ``atan2(Fy, Fx)`` (``None`` at zero force, so the servo holds its angle).
    """
    out = []
    k = 0
    for s in specs:
        if s.kind == "fixed":
            out.append(ThrusterSetpoint(float(f[k])))
            k += 1
        else:
            fx, fy = float(f[k]), float(f[k + 1])
            mag = float(np.hypot(fx, fy))
            out.append(ThrusterSetpoint(mag, float(np.arctan2(fy, fx)) if mag > 0.0 else None))
            k += 2
    if k != len(f):
        raise ArgumentError(f"f must have {k} entries for these thrusters, got {len(f)}")
    return out


def f_from_setpoints(
    specs: Sequence[ThrusterSpec], setpoints: Sequence[ThrusterSetpoint]
) -> np.ndarray:
    """Inverse of `setpoints_from_f`: the allocation-ordered force vector [N]."""
    parts: list[float] = []
    for s, sp in zip(specs, setpoints, strict=True):
        if s.kind == "fixed":
            parts.append(sp.force_N)
        else:
            a = 0.0 if sp.angle_rad is None else sp.angle_rad
            parts += [sp.force_N * np.cos(a), sp.force_N * np.sin(a)]
    return np.array(parts, dtype=float)
