"""Actuator dynamics of one thruster: what stands between a commanded force and the hull.

The controllers and allocators see a thruster as a force with limits (`gnc.models.Thruster`);
the plant of a verification run (`gnc.plant`) also integrates what a real actuator chain does
to that force before it reaches the hull::

    commanded force --(PWM chain: 12-bit counts of the ESC pulse, ESC deadband)--> quantised
    thrust --(first-order lag, separate up/down time constants; spin-up / spin-down rate
    limits)--> produced thrust;   commanded azimuth angle --(servo range with thrust reversal,
    slew rate [rad/s], `Thruster.slew_rate_rad_s`)--> servo angle

and the hull gets ``T [cos alpha, sin alpha]`` from the *produced* thrust ``T`` and the *actual*
servo angle ``alpha`` (fixed thrusters: ``T`` along their direction; Voith-Schneider propellers
(``vectored``): each force component through the lag and the rate limit, a blade pitch-rate
limit being a force-rate limit).

Every field defaults to the ideal actuator (no lag, no limit, no deadband, no quantisation), so
a fleet file without ``[thrusters.actuator]`` tables describes instantaneous actuators. Each
value of the shipped fleet states its provenance (data sheet, measurement or assumption) in
``provenance``.

Units: seconds, newtons, microseconds, hertz, radians (body frame, angle of the force measured
from body x towards body y).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields

import numpy as np

from gnc.errors import ParameterError

__all__ = ["ACTUATOR_LAYOUT", "UNLIMITED", "ActuatorDynamics", "actuator_parameter_vector"]


def _nonneg(owner: str, name: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(f"{owner}: {name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v) or v < 0.0:
        raise ParameterError(f"{owner}: {name} must be finite and >= 0, got {value!r}")
    return v


@dataclass(frozen=True)
class ActuatorDynamics:
    """Dynamics of one thruster's actuator chain (the plant's view; ideal by default).

    Parameters
    ----------
    time_constant_up_s, time_constant_down_s : float
        First-order lag of the produced thrust towards the commanded one [s], while its
        magnitude grows (spin-up) and while it shrinks or reverses (spin-down); 0: none.
    spin_rate_up_N_s, spin_rate_down_N_s : float or None
        Rate limit of the produced thrust [N/s] while its magnitude grows / shrinks; ``None``:
        unlimited.
    deadband_N : float
        Commanded thrust magnitudes below this give no thrust [N] (ESC deadband).
    pulse_us : (float, float, float) or None
        ESC pulse width [us] at normalised command -1, 0, 1 (the vessel's calibration); with
        ``pwm_bits`` and ``pwm_frequency_hz`` it sets the quantisation: the thrust the hull gets
        is the thrust of the pulse rounded to whole PWM counts of ``1e6 / (f 2^bits)`` us.
        ``None``: no quantisation.
    pwm_frequency_hz : float
        PWM frame rate [Hz] (PCA9685: 50 Hz for ESCs and servos).
    pwm_bits : int
        PWM counter resolution (PCA9685: 12).
    servo_range_rad : (float, float) or None
        Azimuths: mechanical servo range ``(lo, hi)`` [rad], ``lo < 0 < hi``; a direction outside
        it is reached by reversing the thrust (angle + pi, thrust -T, bidirectional ESC), as the
        vessel's calibration does. ``None``: continuous rotation.
    provenance : str
        Where the numbers come from ("data sheet ...", "measured ...", "assumption: ...").
    """

    time_constant_up_s: float = 0.0
    time_constant_down_s: float = 0.0
    spin_rate_up_N_s: float | None = None
    spin_rate_down_N_s: float | None = None
    deadband_N: float = 0.0
    pulse_us: tuple[float, float, float] | None = None
    pwm_frequency_hz: float = 50.0
    pwm_bits: int = 12
    servo_range_rad: tuple[float, float] | None = None
    provenance: str = ""

    def __post_init__(self) -> None:
        owner = "actuator"
        sets = object.__setattr__
        for name in ("time_constant_up_s", "time_constant_down_s", "deadband_N"):
            sets(self, name, _nonneg(owner, name, getattr(self, name)))
        for name in ("spin_rate_up_N_s", "spin_rate_down_N_s"):
            v = getattr(self, name)
            if v is not None:
                v = _nonneg(owner, name, v)
                if v == 0.0:
                    raise ParameterError(f"{owner}: {name} must be positive or None, got 0")
                sets(self, name, v)
        if self.pulse_us is not None:
            p = tuple(_nonneg(owner, "pulse_us", v) for v in self.pulse_us)
            if len(p) != 3 or not (p[0] < p[1] < p[2]):
                raise ParameterError(
                    f"{owner}: pulse_us must be 3 increasing widths [us] at -1, 0, 1, got "
                    f"{self.pulse_us!r}"
                )
            sets(self, "pulse_us", p)
        f = _nonneg(owner, "pwm_frequency_hz", self.pwm_frequency_hz)
        if f == 0.0:
            raise ParameterError(f"{owner}: pwm_frequency_hz must be positive")
        sets(self, "pwm_frequency_hz", f)
        if isinstance(self.pwm_bits, bool) or not isinstance(self.pwm_bits, int):
            raise ParameterError(f"{owner}: pwm_bits must be an integer, got {self.pwm_bits!r}")
        if not 1 <= self.pwm_bits <= 24:
            raise ParameterError(f"{owner}: pwm_bits must be in [1, 24], got {self.pwm_bits}")
        if self.servo_range_rad is not None:
            r = tuple(float(v) for v in self.servo_range_rad)
            if len(r) != 2 or not (-math.pi <= r[0] < 0.0 < r[1] <= math.pi):
                raise ParameterError(
                    f"{owner}: servo_range_rad must be (lo, hi) with -pi <= lo < 0 < hi <= pi, "
                    f"got {self.servo_range_rad!r}"
                )
            sets(self, "servo_range_rad", r)
        if not isinstance(self.provenance, str):
            raise ParameterError(f"{owner}: provenance must be text, got {self.provenance!r}")

    @classmethod
    def from_dict(cls, data: Mapping[str, object], *, owner: str = "actuator") -> ActuatorDynamics:
        """Build from a ``[thrusters.actuator]`` table; unknown keys are errors."""
        if isinstance(data, ActuatorDynamics):
            return data
        if not isinstance(data, Mapping):
            raise ParameterError(f"{owner}: the actuator table must be a table, got {data!r}")
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            import difflib

            hints = [difflib.get_close_matches(k, sorted(known), n=1) for k in unknown]
            said = ", ".join(
                f"{k!r}" + (f" (did you mean {h[0]!r}?)" if h else "")
                for k, h in zip(unknown, hints, strict=True)
            )
            raise ParameterError(f"{owner}: unknown actuator keys {said}")
        args = dict(data)
        for key in ("pulse_us", "servo_range_rad"):
            if args.get(key) is not None:
                args[key] = tuple(args[key])  # type: ignore[arg-type]
        try:
            return cls(**args)  # type: ignore[arg-type]
        except ParameterError as exc:
            raise ParameterError(f"{owner}: {exc}") from None

    @property
    def is_ideal(self) -> bool:
        """True if this chain passes the commanded force through unchanged."""
        return (
            self.time_constant_up_s == 0.0
            and self.time_constant_down_s == 0.0
            and self.spin_rate_up_N_s is None
            and self.spin_rate_down_N_s is None
            and self.deadband_N == 0.0
            and self.pulse_us is None
            and self.servo_range_rad is None
        )

    @property
    def count_us(self) -> float:
        """One PWM count [us]: ``1e6 / (pwm_frequency_hz 2^pwm_bits)``."""
        return 1e6 / (self.pwm_frequency_hz * 2**self.pwm_bits)


#: Entries per thruster of the plant's actuator parameter vector ``p_act``, in order (all per
#: plant step of ``dt`` seconds; "unlimited" is `UNLIMITED`, a finite stand-in for inf).
ACTUATOR_LAYOUT: tuple[str, ...] = (
    "slew_step_rad",  # servo slew per step [rad]
    "has_range",  # 1: servo range with thrust reversal; 0: continuous rotation
    "range_lo_rad",
    "range_hi_rad",
    "lag_up",  # 1 - exp(-dt / time_constant_up_s) (1: no lag)
    "lag_down",
    "step_up_N",  # spin-up rate limit x dt [N]
    "step_down_N",
    "deadband_N",
    "f_min_N",  # signed thrust (or component) limits [N]
    "f_max_N",
    "count_us",  # one PWM count [us]; 0: no quantisation
    "centre_us",  # ESC pulse at command 0, and its spans to commands -1 and +1 [us]
    "span_neg_us",
    "span_pos_us",
    "max_force_N",  # force at normalised command 1 [N]
)

#: Stand-in for an unlimited rate in ``p_act`` (finite, so every port stays finite).
UNLIMITED = 1e9


def actuator_parameter_vector(thrusters: tuple, plant_dt: float) -> np.ndarray:
    """The plant's ``p_act``: `ACTUATOR_LAYOUT` for each thruster, in layout order (NumPy only).

    Parameters
    ----------
    thrusters : tuple of Thruster
        The plant's thrusters (their ``actuator``, ``slew_rate_rad_s`` and limits).
    plant_dt : float
        Plant step [s] the rates and lags are discretised for (exactly: a first-order lag
        over a zero-order-hold step, ``1 - exp(-dt / T)``).

    Returns
    -------
    numpy.ndarray, shape (len(ACTUATOR_LAYOUT) * len(thrusters),)
    """
    if not (isinstance(plant_dt, (int, float)) and math.isfinite(plant_dt) and plant_dt > 0):
        raise ParameterError(f"plant_dt must be a positive number of seconds, got {plant_dt!r}")
    rows = []
    for t in thrusters:
        a: ActuatorDynamics = t.actuator

        def lag(tc: float) -> float:
            return 1.0 if tc == 0.0 else -math.expm1(-plant_dt / tc)

        def step(rate: float | None) -> float:
            return UNLIMITED if rate is None else rate * plant_dt

        slew = UNLIMITED if t.slew_rate_rad_s is None else t.slew_rate_rad_s * plant_dt
        lo, hi = a.servo_range_rad if a.servo_range_rad is not None else (-math.pi, math.pi)
        if t.kind == "azimuth":
            # A ranged servo reaches the far half-plane by reversing the thrust; a
            # continuous-rotation one turns there and pushes forward only.
            f_max = t.force_max_N
            f_min = -f_max if a.servo_range_rad is not None else 0.0
        else:
            f_min, f_max = t.force_min_N, t.force_max_N
        if a.pulse_us is None:
            count, centre, neg, pos = 0.0, 0.0, 1.0, 1.0
        else:
            count = a.count_us
            centre = a.pulse_us[1]
            neg, pos = a.pulse_us[1] - a.pulse_us[0], a.pulse_us[2] - a.pulse_us[1]
        row = {
            "slew_step_rad": slew,
            "has_range": 0.0 if a.servo_range_rad is None else 1.0,
            "range_lo_rad": lo,
            "range_hi_rad": hi,
            "lag_up": lag(a.time_constant_up_s),
            "lag_down": lag(a.time_constant_down_s),
            "step_up_N": step(a.spin_rate_up_N_s),
            "step_down_N": step(a.spin_rate_down_N_s),
            "deadband_N": a.deadband_N,
            "f_min_N": f_min,
            "f_max_N": f_max,
            "count_us": count,
            "centre_us": centre,
            "span_neg_us": neg,
            "span_pos_us": pos,
            "max_force_N": t.max_force_N,
        }
        rows.append([row[k] for k in ACTUATOR_LAYOUT])
    return np.asarray(rows, dtype=float).reshape(-1)
