"""Run logs as Parquet files (pandas, xarray, polars, DuckDB): one column per scalar entry.

Columns as `gnc.logexport.columns` names them, each with the log's dtype (float64 written
bit-exactly, booleans and integers as such) and field metadata ``unit``, ``frame``,
``description``, ``channel``, ``component``. The schema metadata holds ``gnc.units`` and
``gnc.frames`` (JSON objects column -> unit / frame) and ``gnc.runlog``, the run log's header
(channel specs and run metadata), so `read_parquet` gives back the log exactly.

Needs ``pyarrow`` (workstation side; imported when called).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from gnc.errors import ArgumentError, DependencyError
from gnc.logexport.columns import column_data, columns
from gnc.rt.runlog import ChannelSpec, RunLog, header_bytes

__all__ = ["read_parquet", "write_parquet"]

HEADER_KEY = b"gnc.runlog"


def _pyarrow() -> tuple[Any, Any]:
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ModuleNotFoundError as exc:
        raise DependencyError(
            f"the Parquet export needs pyarrow ({exc.name} is missing): pip install pyarrow"
        ) from exc
    return pa, pq


def write_parquet(log: RunLog, path: str | os.PathLike[str]) -> Path:
    """Write ``log`` as one Parquet table (module docstring); returns the path.

    Raises
    ------
    DependencyError
        pyarrow is not installed.
    """
    pa, pq = _pyarrow()
    cols = columns(log)
    fields, arrays = [], []
    for c in cols:
        meta = {
            "unit": c.unit,
            "frame": c.frame,
            "description": c.description,
            "channel": c.channel,
            "component": c.component,
        }
        arr = pa.array(np.ascontiguousarray(column_data(log, c)))
        fields.append(pa.field(c.name, arr.type, nullable=False, metadata=meta))
        arrays.append(arr)
    schema_meta = {
        HEADER_KEY: header_bytes(log.channels, log.meta),
        b"gnc.units": json.dumps({c.name: c.unit for c in cols}).encode(),
        b"gnc.frames": json.dumps({c.name: c.frame for c in cols}).encode(),
    }
    table = pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=schema_meta))
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(table, p)
    return p


def read_parquet(path: str | os.PathLike[str]) -> RunLog:
    """Read a Parquet file of `write_parquet` back into a run log.

    Raises
    ------
    ArgumentError
        The file has no ``gnc.runlog`` header or lacks a column of it.
    """
    _pa, pq = _pyarrow()
    table = pq.read_table(Path(path))
    raw = (table.schema.metadata or {}).get(HEADER_KEY)
    if raw is None:
        raise ArgumentError(f"{path} is not a Parquet export of a gnc run log (no gnc.runlog)")
    doc = json.loads(raw)
    specs = {n: ChannelSpec.from_json(n, c) for n, c in doc["channels"].items()}
    shell = RunLog(
        channels=specs,
        data={n: np.zeros((0, *s.shape), dtype=s.dtype) for n, s in specs.items()},
    )
    n = table.num_rows
    data = {name: np.zeros((n, *s.shape), dtype=s.dtype) for name, s in specs.items()}
    names = set(table.column_names)
    for c in columns(shell):
        if c.name not in names:
            raise ArgumentError(f"{path}: column {c.name} of channel {c.channel} is missing")
        data[c.channel][(slice(None), *c.index)] = table.column(c.name).to_numpy()
    return RunLog(channels=specs, data=data, meta=doc.get("meta", {}), complete=True)
