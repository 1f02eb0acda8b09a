"""Sampling designs of a campaign: grids, and uniform / normal / choice distributions sampled
by Latin hypercube, Sobol or plain random points (`scipy.stats.qmc`), and the run seeds.

A design maps points of the unit cube ``[0, 1)^d`` (one coordinate per parameter) through each
parameter's inverse CDF: ``uniform`` ``low + u (high - low)``, ``normal`` the (optionally
truncated) normal quantile, ``choice`` ``values[floor(u n)]``. A ``grid`` is the Cartesian
product of every parameter's ``values`` (or ``n`` levels from ``low`` to ``high``).
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from gnc.errors import ArgumentError

__all__ = ["DISTRIBUTIONS", "METHODS", "Parameter", "design", "run_seed"]

Distribution = Literal["uniform", "normal", "choice"]
Method = Literal["grid", "lhs", "sobol", "random"]
DISTRIBUTIONS: tuple[str, ...] = ("uniform", "normal", "choice")
METHODS: tuple[str, ...] = ("grid", "lhs", "sobol", "random")


def _num(owner: str, key: str, value: object) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ArgumentError(f"parameter {owner}: {key} must be a finite number, got {value!r}")
    return float(value)


@dataclass(frozen=True)
class Parameter:
    """One varied parameter of a campaign.

    Parameters
    ----------
    name : str
        Scenario parameter (`gnc.campaign.spec.parameter_names`), e.g.
        ``plant.hull.mass_scale``, in that field's unit.
    distribution : {'uniform', 'normal', 'choice'}
        ``uniform`` on ``[low, high)``; ``normal`` of ``mean`` and ``std``, truncated to
        ``[low, high]`` where given; ``choice``: one of ``values`` with equal probability.
    low, high, mean, std : float or None
    values : tuple
        ``choice`` values (numbers or strings); on a grid the levels of this parameter.
    n : int or None
        Grid levels from ``low`` to ``high`` (``uniform`` on a grid without ``values``).
    """

    name: str
    distribution: Distribution = "uniform"
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    values: tuple = ()
    n: int | None = None

    def __post_init__(self) -> None:
        d, name = self.distribution, self.name
        if d not in DISTRIBUTIONS:
            raise ArgumentError(
                f"parameter {name}: distribution must be one of {', '.join(DISTRIBUTIONS)}, "
                f"got {d!r}"
            )
        for key in ("low", "high", "mean", "std"):
            v = getattr(self, key)
            if v is not None:
                object.__setattr__(self, key, _num(name, key, v))
        object.__setattr__(self, "values", tuple(self.values))
        if d == "uniform" and not self.values:
            if self.low is None or self.high is None or not self.low < self.high:
                raise ArgumentError(f"parameter {name}: uniform needs low < high")
        if d == "normal":
            if self.mean is None or self.std is None or not self.std > 0:
                raise ArgumentError(f"parameter {name}: normal needs mean and std > 0")
            if self.low is not None and self.high is not None and not self.low < self.high:
                raise ArgumentError(f"parameter {name}: normal truncation needs low < high")
        if d == "choice" and not self.values:
            raise ArgumentError(f"parameter {name}: choice needs a non-empty values list")
        if self.n is not None and (isinstance(self.n, bool) or int(self.n) != self.n or self.n < 2):
            raise ArgumentError(f"parameter {name}: n must be an integer >= 2, got {self.n!r}")

    def from_unit(self, u: np.ndarray) -> list:
        """Values at unit-cube coordinates ``u`` in ``[0, 1)`` (the inverse CDF)."""
        u = np.clip(np.asarray(u, dtype=float), 0.0, np.nextafter(1.0, 0.0))
        if self.distribution == "choice" or (self.distribution == "uniform" and self.values):
            idx = np.minimum((u * len(self.values)).astype(int), len(self.values) - 1)
            return [self.values[i] for i in idx]
        if self.distribution == "uniform":
            return (self.low + u * (self.high - self.low)).tolist()
        from scipy.stats import truncnorm

        lo = -np.inf if self.low is None else (self.low - self.mean) / self.std
        hi = np.inf if self.high is None else (self.high - self.mean) / self.std
        return np.asarray(truncnorm.ppf(u, lo, hi, loc=self.mean, scale=self.std)).tolist()

    def levels(self) -> tuple:
        """The grid levels: ``values``, or ``n`` (default 3) points from ``low`` to ``high``."""
        if self.values:
            return self.values
        if self.distribution != "uniform":
            raise ArgumentError(
                f"parameter {self.name}: on a grid give values (or a uniform low, high, n)"
            )
        return tuple(np.linspace(self.low, self.high, self.n or 3).tolist())


def _unit_points(method: str, d: int, n: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc

    if method == "lhs":
        return qmc.LatinHypercube(d=d, seed=seed).random(n)
    if method == "sobol":
        m = max(0, math.ceil(math.log2(n)))  # a power of two keeps the balance; the first n
        return qmc.Sobol(d=d, scramble=True, seed=seed).random_base2(m)[:n]
    return np.random.default_rng(seed).random((n, d))


def design(
    parameters: tuple[Parameter, ...], *, method: Method, samples: int | None, seed: int
) -> list[dict[str, object]]:
    """The parameter values of every sample, in sample order.

    Parameters
    ----------
    parameters : tuple of Parameter
    method : {'grid', 'lhs', 'sobol', 'random'}
        ``grid``: the Cartesian product of the levels (``samples`` must be None or equal to
        its size); otherwise ``samples`` points of a Latin hypercube, a scrambled Sobol
        sequence (the first ``samples`` of the next power of two) or independent uniform
        points, all seeded by ``seed``.
    samples : int or None
    seed : int

    Returns
    -------
    list of dict
        One ``{name: value}`` per sample (an empty dict per sample without parameters).
    """
    if method not in METHODS:
        raise ArgumentError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
    if method == "grid":
        names = [p.name for p in parameters]
        combos = itertools.product(*(p.levels() for p in parameters))
        grid = [dict(zip(names, combo, strict=True)) for combo in combos]
        if samples is not None and samples != len(grid):
            raise ArgumentError(f"a grid has {len(grid)} points; samples = {samples} differs")
        return grid
    if samples is None or samples < 1:
        raise ArgumentError(f"method {method!r} needs samples >= 1, got {samples!r}")
    if not parameters:
        return [{} for _ in range(samples)]
    u = _unit_points(method, len(parameters), samples, seed)
    columns = {p.name: p.from_unit(u[:, j]) for j, p in enumerate(parameters)}
    return [{name: col[i] for name, col in columns.items()} for i in range(samples)]


def run_seed(campaign_seed: int, run_id: int) -> int:
    """The seed of run ``run_id`` (its noise, disturbance and sea streams): independent
    streams by `numpy.random.SeedSequence` of ``(campaign_seed, run_id)``, below 2**31."""
    state = np.random.SeedSequence([int(campaign_seed), int(run_id)]).generate_state(1)
    return int(state[0] >> 1)
