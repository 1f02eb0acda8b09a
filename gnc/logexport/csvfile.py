"""Run logs as CSV: a line of column names, a line of units, then one row per sample.

Columns as `gnc.logexport.columns` names them. Floats are written with Python's ``repr``
(read back bit-identical; ``nan``, ``inf``, ``-inf`` as such), integers as integers and
booleans as 0 / 1, so ``numpy.loadtxt(path, delimiter=",", skiprows=2)`` reads the data and
``pandas.read_csv(path, header=[0, 1])`` the names with their units. Standard library only.
"""

from __future__ import annotations

import csv
import os
from pathlib import Path

import numpy as np

from gnc.logexport.columns import column_data, columns
from gnc.rt.runlog import RunLog

__all__ = ["write_csv"]


def write_csv(log: RunLog, path: str | os.PathLike[str]) -> Path:
    """Write ``log`` as CSV (module docstring); returns the path."""
    cols = columns(log)
    data = []
    for c in cols:
        a = column_data(log, c)
        if a.dtype.kind == "b":
            data.append(a.astype(np.int8).tolist())
        elif a.dtype.kind in "iu":
            data.append(a.tolist())
        else:
            data.append([repr(v) for v in a.astype(float).tolist()])
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    with open(p, "w", newline="", encoding="utf-8") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow([c.name for c in cols])
        w.writerow([c.unit for c in cols])
        w.writerows(zip(*data, strict=True))
    return p
