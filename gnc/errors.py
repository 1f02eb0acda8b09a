"""The typed errors of gnc and the one shape-checking helper every module uses.

Every message names the offending argument and value so that a user can act on it,
e.g. ``"Q must be (6, 6), got (3, 3)"``.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

__all__ = [
    "ArgumentError",
    "BudgetError",
    "CodegenError",
    "ConcurrencyError",
    "ConfigError",
    "DependencyError",
    "DimensionError",
    "GncError",
    "ParameterError",
    "SafetyError",
    "SingularityError",
    "check_choice",
    "check_finite",
    "check_positive",
    "check_shape",
]


class GncError(Exception):
    """Base class of every error raised by gnc."""


class ArgumentError(GncError, ValueError):
    """An argument has a wrong value (out of range, unknown option, NaN, ...)."""


class DimensionError(ArgumentError):
    """An array has the wrong shape."""


class ParameterError(ArgumentError):
    """A vessel or design parameter is physically inadmissible (names the field)."""


class ConfigError(ParameterError):
    """A configuration file is unreadable or breaks its schema (names the file and the key)."""


class SingularityError(ArgumentError):
    """A state lies at (or too close to) a singularity of the representation."""


class CodegenError(GncError, RuntimeError):
    """Code generation, compilation or loading of a compiled library failed."""


class SafetyError(GncError, RuntimeError):
    """A safety condition of the hardware loop was violated."""


class ConcurrencyError(GncError, RuntimeError):
    """A compiled function was called from a thread other than the one that owns it."""


class DependencyError(GncError, ImportError):
    """An optional package a feature needs is missing (the message says how to get it)."""


class BudgetError(ArgumentError):
    """A request would exceed a stated resource budget (memory of a run log, run length)."""


def _fmt_shape(shape: Sequence[int | None]) -> str:
    return (
        "("
        + ", ".join("n" if s is None else str(s) for s in shape)
        + ("," if len(shape) == 1 else "")
        + ")"
    )


def check_shape(name: str, value: object, shape: Sequence[int | None]) -> np.ndarray:
    """Return ``value`` as a float array of the given shape, or raise `DimensionError`.

    Parameters
    ----------
    name : str
        Argument name used in the message.
    value : array_like
        The value to check.
    shape : sequence of int or None
        Expected shape; ``None`` accepts any length along that axis.

    Returns
    -------
    numpy.ndarray
        ``value`` converted to ``float64``.

    Examples
    --------
    >>> check_shape("tau", [1.0, 0.0, 0.5], (3,)).shape
    (3,)
    >>> check_shape("Q", np.eye(3), (6, 6))
    Traceback (most recent call last):
    ...
    gnc.errors.DimensionError: Q must be (6, 6), got (3, 3)
    """
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ArgumentError(f"{name} must be a numeric array, got {value!r}") from exc
    ok = arr.ndim == len(shape) and all(
        e is None or e == a for e, a in zip(shape, arr.shape, strict=True)
    )
    if not ok:
        raise DimensionError(f"{name} must be {_fmt_shape(shape)}, got {_fmt_shape(arr.shape)}")
    return arr


def check_finite(name: str, value: object) -> np.ndarray:
    """Return ``value`` as a float array, or raise `ArgumentError` if it holds NaN or inf.

    Examples
    --------
    >>> check_finite("tau", [1.0, float("nan")])
    Traceback (most recent call last):
    ...
    gnc.errors.ArgumentError: tau must be finite, got nan at index 1
    """
    arr = np.asarray(value, dtype=float)
    bad = np.flatnonzero(~np.isfinite(arr))
    if bad.size:
        idx = np.unravel_index(bad[0], arr.shape) if arr.ndim > 1 else int(bad[0])
        raise ArgumentError(f"{name} must be finite, got {arr.flat[bad[0]]} at index {idx}")
    return arr


def check_positive(name: str, value: float, *, strict: bool = True) -> float:
    """Return ``value`` as float if it is positive (or non-negative), else raise `ArgumentError`."""
    v = float(value)
    if not np.isfinite(v) or (v <= 0.0 if strict else v < 0.0):
        raise ArgumentError(
            f"{name} must be {'positive' if strict else 'non-negative'}, got {value!r}"
        )
    return v


def check_choice(name: str, value: object, allowed: Iterable[object]) -> object:
    """Return ``value`` if it is one of ``allowed``, else raise `ArgumentError` listing them.

    Examples
    --------
    >>> check_choice("target", "arm", ("native", "aarch64"))
    Traceback (most recent call last):
    ...
    gnc.errors.ArgumentError: target must be one of 'native', 'aarch64', got 'arm'
    """
    allowed = tuple(allowed)
    if value not in allowed:
        listed = ", ".join(repr(a) for a in allowed)
        raise ArgumentError(f"{name} must be one of {listed}, got {value!r}")
    return value
