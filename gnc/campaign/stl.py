"""Requirements in Signal Temporal Logic over a run's signals, monitored by rtamt.

A requirement is an STL formula (rtamt's discrete-time syntax: ``always``, ``eventually``,
``historically``, ``once``, ``since``, ``until``, ``implies``, ``and``, ``or``, ``not``; time
bounds in seconds, ``always[0:2](...)``) over the signals of `SIGNALS`, computed from a run
log. Its robustness (rtamt's offline discrete-time monitor, standard quantitative semantics:
``x < c`` has robustness ``c - x``, ``always`` the minimum over its window, ``eventually`` /
``once`` the maximum, ``and`` the minimum, ``or`` and ``implies`` the maximum of their sides,
``a implies b`` being ``not a or b``) at the first sample is the run's: positive satisfied,
negative violated, its magnitude in the unit of the signal that decides it.

Examples of the issue, written over these signals:

- "always, after 20 s in each leg, position error < 0.25 m":
  ``always((leg_time >= 20) implies (pos_err < 0.25))`` (where the guard holds, the robustness
  is the larger of ``20 - leg_time`` [s] and ``0.25 - pos_err`` [m]: its sign is exact, its
  magnitude mixes the two units near the guard's edge);
- "never closer than 0.5 m to a basin wall": ``always(wall_dist >= 0.5)``;
- "thrust never saturated for more than 2 s": ``always(once[0:2](sat < 0.99))`` (in every
  2 s window up to now some sample is below 99 % of the thruster's limit).

The log is decimated to ``rate_hz`` before monitoring (every k-th control period): rtamt's
monitor is pure Python (measured: 0.09 s for one requirement on a 6,650-sample 4-corner log at
the 50 Hz control rate, 0.013 s at 10 Hz), and a peak between kept samples is not seen.
"""

from __future__ import annotations

import functools
import math
import re
import threading
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from gnc.errors import ArgumentError
from gnc.rt.angles import wrap_angle

__all__ = ["SIGNALS", "Requirement", "robustness", "signals"]

#: Words of rtamt's STL grammar (not signal names).
_KEYWORDS = frozenset(
    """always eventually historically once since until implies iff xor and or not next prev
    unless rise fall abs sqrt exp pow true false s ms us ns ps G F H O S U X""".split()
)
_IDENT = re.compile(r"[A-Za-z_]\w*")


def _goal_error(log: Mapping[str, np.ndarray], _meta: Mapping[str, Any]) -> np.ndarray:
    x, g = np.asarray(log["x"]), np.asarray(log["goal"])
    e = np.hypot(x[:, 0] - g[:, 0], x[:, 1] - g[:, 1])
    return np.where(np.isfinite(e), e, 0.0)


def _yaw_error(log: Mapping[str, np.ndarray], _meta: Mapping[str, Any]) -> np.ndarray:
    x, g = np.asarray(log["x"]), np.asarray(log["goal"])
    e = np.abs(wrap_angle(x[:, 2] - g[:, 2]))
    return np.where(np.isfinite(e), e, 0.0)


def _ref_error(log: Mapping[str, np.ndarray], _meta: Mapping[str, Any]) -> np.ndarray:
    x, d = np.asarray(log["x"]), np.asarray(log["eta_d"])
    e = np.hypot(x[:, 0] - d[:, 0], x[:, 1] - d[:, 1])
    return np.where(np.isfinite(e), e, 0.0)


def _leg_time(log: Mapping[str, np.ndarray], _meta: Mapping[str, Any]) -> np.ndarray:
    t, leg = np.asarray(log["t"], dtype=float), np.asarray(log["leg"], dtype=float)
    start = np.ones(t.size, dtype=bool)
    start[1:] = leg[1:] != leg[:-1]
    first = np.maximum.accumulate(np.where(start, np.arange(t.size), 0))
    return t - t[first]


def _wall_distance(log: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> np.ndarray:
    b = {"x_min": -16.0, "x_max": 16.0, "y_min": -3.2, "y_max": 3.2}
    b.update((meta.get("scenario") or {}).get("basin") or {})
    x = np.asarray(log["x"])
    return np.minimum.reduce(
        [x[:, 0] - b["x_min"], b["x_max"] - x[:, 0], x[:, 1] - b["y_min"], b["y_max"] - x[:, 1]]
    )


def _saturation(log: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> np.ndarray:
    """Largest fraction of its limit any thruster is commanded (1: at the limit)."""
    from gnc.sim.thruster_series import thruster_layout, thruster_series

    f = np.asarray(log["f"], dtype=float)
    frac = np.zeros(f.shape[0])
    for s in thruster_series(log, thruster_layout(meta)):
        hi, lo = s.info.force_max_N, s.info.force_min_N
        if not hi:
            continue
        if s.info.kind == "vectored":
            r = np.max(np.abs(s.cmd), axis=1) / hi
        elif s.info.kind == "azimuth":
            r = s.thrust_cmd / hi
        else:
            r = np.where(s.thrust_cmd >= 0, s.thrust_cmd / hi, s.thrust_cmd / (lo or -hi))
        frac = np.maximum(frac, r)
    return frac


def _column(name: str, j: int) -> Callable[[Mapping[str, np.ndarray], Mapping], np.ndarray]:
    return lambda log, _meta: np.asarray(log[name], dtype=float)[:, j]


#: Signal name -> (unit and meaning, function of (log, meta) giving one value per log sample).
SIGNALS: dict[str, tuple[str, Callable[[Mapping[str, np.ndarray], Mapping], np.ndarray]]] = {
    "t": ("s, time", lambda log, _m: np.asarray(log["t"], dtype=float)),
    "pos_err": ("m, true horizontal distance to the DP goal (0 off DP legs)", _goal_error),
    "yaw_err": ("rad, |true heading - goal heading| (0 off DP legs)", _yaw_error),
    "pos_err_ref": ("m, true horizontal distance to the reference filter's pose", _ref_error),
    "leg_time": ("s, time since the current leg began", _leg_time),
    "leg": ("-, leg index", lambda log, _m: np.asarray(log["leg"], dtype=float)),
    "wall_dist": ("m, true distance to the nearest basin wall", _wall_distance),
    "sat": ("-, largest commanded thrust / limit over the thrusters", _saturation),
    "speed": ("m/s, |(u, v)| true", lambda log, _m: np.hypot(log["x"][:, 3], log["x"][:, 4])),
    "x": ("m, true north position", _column("x", 0)),
    "y": ("m, true east position", _column("x", 1)),
    "psi": ("rad, true heading", _column("x", 2)),
    "r": ("rad/s, true yaw rate", _column("x", 5)),
    "e_y": (
        "m, LOS cross-track error (0 off path mode)",
        lambda log, _m: np.nan_to_num(np.asarray(log["e_y"], dtype=float)),
    ),
}


def _signal_list() -> str:
    return ", ".join(f"{k} [{v[0]}]" for k, v in SIGNALS.items())


@dataclass(frozen=True)
class Requirement:
    """A named STL requirement (module docstring for the syntax and the signals)."""

    name: str
    formula: str

    def __post_init__(self) -> None:
        if not (isinstance(self.name, str) and self.name.isidentifier()):
            raise ArgumentError(f"requirement name must be an identifier, got {self.name!r}")
        unknown = [v for v in self.variables if v not in SIGNALS]
        if unknown:
            raise ArgumentError(
                f"requirement {self.name}: unknown signal {unknown[0]!r}; signals: {_signal_list()}"
            )
        if not self.variables:
            raise ArgumentError(f"requirement {self.name}: the formula uses no signal")
        _monitor(self.formula, self.variables, 1.0)  # a syntax error fails here, not per run

    @property
    def variables(self) -> tuple[str, ...]:
        """The signals the formula uses, in order of appearance."""
        words = [w for w in _IDENT.findall(self.formula) if w not in _KEYWORDS]
        return tuple(dict.fromkeys(words))


@functools.lru_cache(maxsize=256)
def _monitor(formula: str, variables: tuple[str, ...], period_s: float, thread: int = 0) -> Any:
    """A parsed rtamt offline discrete-time monitor, cached per process and ``thread`` (a
    monitor object is not shared between threads, e.g. Dask's threaded workers)."""
    import rtamt

    spec = rtamt.StlDiscreteTimeOfflineSpecification()
    for v in variables:
        spec.declare_var(v, "float")
    spec.set_sampling_period(period_s, "s", 0.1)
    spec.spec = formula
    try:
        spec.parse()
    except Exception as exc:  # rtamt raises its own and ANTLR's exception types
        raise ArgumentError(f"STL formula {formula!r} does not parse: {exc}") from None
    return spec


def signals(
    log: Mapping[str, np.ndarray], meta: Mapping[str, Any], names: tuple[str, ...]
) -> dict[str, np.ndarray]:
    """The named `SIGNALS` of a run log, one value per log sample."""
    return {n: np.asarray(SIGNALS[n][1](log, meta), dtype=float) for n in names}


def robustness(
    requirement: Requirement,
    sig: Mapping[str, np.ndarray],
    t: np.ndarray,
    *,
    rate_hz: float = 0.0,
) -> float:
    """Robustness of ``requirement`` on signals sampled at times ``t`` [s].

    Parameters
    ----------
    requirement : Requirement
    sig : mapping
        At least the requirement's `variables`, each shape ``(N,)`` like ``t``.
    t : numpy.ndarray, shape (N,)
        Uniformly spaced sample times [s].
    rate_hz : float
        Monitor at this rate (every k-th sample, ``k = round(1 / (dt rate_hz))``); 0: all.

    Returns
    -------
    float
        rtamt's robustness at the first sample (positive: satisfied).
    """
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        raise ArgumentError("a requirement needs at least two samples")
    dt = float(t[1] - t[0])
    k = max(1, round(1.0 / (dt * rate_hz))) if rate_hz > 0 else 1
    idx = slice(0, None, k)
    period = dt * k
    spec = _monitor(
        requirement.formula, requirement.variables, round(period, 12), threading.get_ident()
    )
    data: dict[str, list] = {"time": (t[idx] - t[0]).tolist()}
    for v in requirement.variables:
        s = np.asarray(sig[v], dtype=float)[idx]
        if not np.all(np.isfinite(s)):
            raise ArgumentError(f"requirement {requirement.name}: signal {v} is not finite")
        data[v] = s.tolist()
    out = spec.evaluate(data)
    value = float(out[0][1])
    return value if math.isfinite(value) else math.copysign(1e300, value)
