"""Argument types and resource budgets shared by the ``gnc`` sub-commands.

argparse calls a ``type=`` function on the text of an option; a `argparse.ArgumentTypeError`
becomes the usual one-line ``gnc <cmd>: error: argument --x: ...`` with exit code 2. NaN and
infinity are refused everywhere a finite number is needed (``float("nan")`` parses).
"""

from __future__ import annotations

import argparse
import math
import os
import tempfile
from collections.abc import Callable
from pathlib import Path

from gnc.errors import ArgumentError, BudgetError

__all__ = [
    "BUDGET_ENV",
    "DEFAULT_BUDGET_MB",
    "add_budget_argument",
    "add_gains_argument",
    "atomic_write_text",
    "check_budget",
    "finite_float",
    "in_path",
    "nonnegative_float",
    "out_path",
    "positive_float",
    "positive_int",
]

#: Environment variable overriding the default memory budget of a run [MB].
BUDGET_ENV = "GNC_MAX_MEMORY_MB"
#: Default memory budget of the arrays a command allocates for a run [MB].
DEFAULT_BUDGET_MB = 1024.0


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}")
    return v


def finite_float(text: str) -> float:
    """A finite number (NaN and infinity refused)."""
    return _number(text)


def positive_float(text: str) -> float:
    """A finite number > 0."""
    v = _number(text)
    if v <= 0.0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return v


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    v = _number(text)
    if v < 0.0:
        raise argparse.ArgumentTypeError(f"must be non-negative, got {text!r}")
    return v


def _integer(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None


def positive_int(text: str) -> int:
    """An integer >= 1."""
    v = _integer(text)
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {text!r}")
    return v


def port_number(text: str) -> int:
    """A TCP port, 0..65535 (0: the system picks a free one)."""
    v = _integer(text)
    if not 0 <= v <= 65535:
        raise argparse.ArgumentTypeError(f"must be in 0..65535, got {text!r}")
    return v


def out_path(text: str) -> Path:
    """An output file path: not empty, not an existing directory."""
    if not text:
        raise argparse.ArgumentTypeError("must not be empty")
    p = Path(text)
    if p.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a directory, not a file")
    return p


def in_path(text: str) -> Path:
    """An input file path: not empty (the file's own loader reports what is wrong with it)."""
    if not text:
        raise argparse.ArgumentTypeError("must not be empty")
    return Path(text)


def add_gains_argument(p: argparse.ArgumentParser, *, what: str) -> None:
    """Add ``--gains FILE`` (a gains file of ``gnc design``; ``what`` it does, for the help)."""
    p.add_argument("--gains", type=in_path, default=None, metavar="FILE", help=what)


def add_budget_argument(p: argparse.ArgumentParser) -> None:
    """Add ``--max-memory-mb`` (default ``$GNC_MAX_MEMORY_MB`` or `DEFAULT_BUDGET_MB`)."""
    p.add_argument(
        "--max-memory-mb",
        type=positive_float,
        default=None,
        help=f"refuse runs whose arrays would exceed this many MB (default ${BUDGET_ENV} "
        f"or {DEFAULT_BUDGET_MB:g})",
    )


def _budget_mb(args: argparse.Namespace) -> float:
    value = getattr(args, "max_memory_mb", None)
    if value is not None:
        return float(value)
    env = os.environ.get(BUDGET_ENV)
    if env:
        try:
            return positive_float(env)
        except argparse.ArgumentTypeError as exc:
            raise ArgumentError(f"${BUDGET_ENV} {exc}") from None
    return DEFAULT_BUDGET_MB


def check_budget(args: argparse.Namespace, what: str, n_bytes: float) -> None:
    """Raise `BudgetError` if a run would allocate more than the memory budget.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed options (``max_memory_mb`` if the command has `add_budget_argument`).
    what : str
        The run, for the message (``"simulate: 1e10 samples of 13 values"``).
    n_bytes : float
        Estimated bytes of the run's arrays.
    """
    budget = _budget_mb(args)
    if not math.isfinite(n_bytes) or n_bytes > budget * 1e6:
        raise BudgetError(
            f"{what} needs about {n_bytes / 1e6:.4g} MB, more than the budget of {budget:g} MB "
            "(shorten the run, raise the step, or pass --max-memory-mb)"
        )


def atomic_write_text(path: Path, text: str, *, what: str = "file") -> Path:
    """Write ``text`` to ``path`` through a unique temporary name in its folder, then rename.

    The folder is created; concurrent writers never leave a half-written file.
    """
    return atomic_write(path, lambda fh: fh.write(text.encode("utf-8")), what=what)


def atomic_write(path: Path, write: Callable, *, what: str = "file") -> Path:
    """Call ``write(binary_file)`` on a unique temporary file beside ``path``, then rename."""
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "wb") as fh:
            write(fh)
        os.replace(tmp, path)
        tmp = None
    except IsADirectoryError:
        raise ArgumentError(f"cannot write {what} {path}: it is a directory") from None
    except OSError as exc:
        raise ArgumentError(f"cannot write {what} {path}: {exc.strerror or exc}") from None
    finally:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
    return path
