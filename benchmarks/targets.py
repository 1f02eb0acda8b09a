"""One format for every benchmark target: ``TARGET <name>: <value> <op> <goal> MET|MISSED``.

`make bench` runs every ``bench_*.py`` and ends with the list of the ``MISSED`` lines, so a
missed target is never lost in the output. The values are measured in the same run.
"""

from __future__ import annotations

import operator

__all__ = ["target"]

_OPS = {">=": operator.ge, "<=": operator.le, ">": operator.gt, "<": operator.lt}


def target(name: str, value: float, op: str, goal: float, unit: str = "") -> bool:
    """Print one target line and return whether it is met."""
    ok = bool(_OPS[op](value, goal))
    u = f" {unit}" if unit else ""
    print(f"TARGET {name}: {value:.4g}{u} {op} {goal:g}{u} {'MET' if ok else 'MISSED'}")
    return ok
