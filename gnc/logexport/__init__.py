"""Run logs in the formats the field's tools open: MCAP, Parquet, CSV.

`export_log` writes a run log (`gnc.rt.runlog`: a log directory or a single ``.npz``) as

- ``mcap``: one JSON topic per channel with a JSON Schema naming each component's unit and
  frame, log time in ns (`gnc.rt.log_mcap`; Foxglove, PlotJuggler); with ``ros2=True`` also
  ROS 2 odometry, TF and wrench topics in CDR (`gnc.logexport.ros2`);
- ``parquet``: one column per scalar entry with units in the schema metadata
  (`gnc.logexport.parquet`; pandas, xarray, polars; needs pyarrow);
- ``csv``: a line of column names and a line of units (`gnc.logexport.csvfile`).

`load_log` reads any of the log directory, ``.npz``, ``.mcap`` and ``.parquet`` back into a
`gnc.rt.runlog.RunLog` (CSV keeps no shapes or run metadata and is export-only). The command
line is ``gnc log export LOG --to mcap|parquet|csv [--out FILE] [--ros2]``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

from gnc.errors import ArgumentError, check_choice
from gnc.rt.runlog import RunLog

__all__ = ["FORMATS", "default_output", "export_log", "load_log"]

Format = Literal["mcap", "parquet", "csv"]
#: Export formats and their file suffixes.
FORMATS: dict[str, str] = {"mcap": ".mcap", "parquet": ".parquet", "csv": ".csv"}


def default_output(path: str | os.PathLike[str], to: Format) -> Path:
    """``path`` with the format's suffix (``run.npz`` -> ``run.parquet``; a log directory
    ``run`` -> ``run.parquet`` beside it)."""
    check_choice("to", to, tuple(FORMATS))
    p = Path(path)
    base = p.with_suffix("") if p.suffix == ".npz" else p
    return base.with_name(base.name + FORMATS[to])


def load_log(path: str | os.PathLike[str]) -> RunLog:
    """A run log from a log directory, a single ``.npz``, an ``.mcap`` or a ``.parquet`` file.

    Raises
    ------
    ArgumentError
        The file is not a run log (or an export of one).
    """
    p = Path(path)
    if p.suffix == ".mcap":
        from gnc.rt.log_mcap import read_mcap

        return read_mcap(p)
    if p.suffix == ".parquet":
        from gnc.logexport.parquet import read_parquet

        return read_parquet(p)
    return RunLog.load(p)


def export_log(log: RunLog, to: Format, out: str | os.PathLike[str], *, ros2: bool = False) -> Path:
    """Write ``log`` to ``out`` in format ``to`` (``"mcap"``, ``"parquet"`` or ``"csv"``;
    ``ros2``: the MCAP file also gets the ROS 2 topics of `gnc.logexport.ros2`).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    ArgumentError
        Unknown format, ``ros2`` for a format other than MCAP, or (MCAP) no scalar time
        channel ``t``.
    DependencyError
        The format's package (mcap, pyarrow; cyclonedds for ``ros2``) is not installed.
    """
    check_choice("to", to, tuple(FORMATS))
    if ros2 and to != "mcap":
        raise ArgumentError(f"ROS 2 topics go into an MCAP file, not {to}")
    if to == "mcap":
        from gnc.rt.log_mcap import write_mcap

        if not ros2:
            return write_mcap(log, out)
        from gnc.logexport.ros2 import add_ros2_topics

        return write_mcap(log, out, extra=lambda w, epoch: add_ros2_topics(w, log, epoch))
    if to == "parquet":
        from gnc.logexport.parquet import write_parquet

        return write_parquet(log, out)
    from gnc.logexport.csvfile import write_csv

    return write_csv(log, out)
