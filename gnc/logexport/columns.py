"""A run log as flat columns: one column per scalar entry of every channel.

A scalar channel is one column of its own name; a vector channel gives one column per
component, ``<channel>_<component>`` (``x_north``, ``x_east``, ``x_psi``, ..., or
``f_0``, ``f_1`` where the components have no names), each with its own unit and frame. The
Parquet and CSV exports (`gnc.logexport.parquet`, `gnc.logexport.csvfile`) both use it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from gnc.errors import ArgumentError
from gnc.rt.runlog import RunLog

__all__ = ["Column", "column_data", "columns"]


@dataclass(frozen=True)
class Column:
    """One flat column: its channel, the entry's index in a sample and its metadata."""

    name: str
    channel: str
    index: tuple[int, ...]
    component: str
    unit: str
    frame: str
    description: str
    dtype: str


def columns(log: RunLog) -> list[Column]:
    """The columns of ``log`` in channel order (C order inside a sample).

    Raises
    ------
    ArgumentError
        Two columns would have the same name (e.g. a channel ``x_north`` beside ``x``'s
        component ``north``).
    """
    out: list[Column] = []
    for name, spec in log.channels.items():
        comps = spec.component_names()
        idx = list(np.ndindex(*spec.shape)) if spec.shape else [()]
        for i, unit, frame, comp in zip(
            idx,
            spec.component_units(),
            spec.component_frames(),
            comps or ("",),
            strict=True,
        ):
            out.append(
                Column(
                    name=f"{name}_{comp}" if comp else name,
                    channel=name,
                    index=tuple(int(k) for k in i),
                    component=comp,
                    unit=unit,
                    frame=frame,
                    description=spec.description or "",
                    dtype=spec.dtype,
                )
            )
    seen: dict[str, str] = {}
    for c in out:
        if c.name in seen:
            raise ArgumentError(
                f"column {c.name} comes from channel {c.channel} and from {seen[c.name]}"
            )
        seen[c.name] = c.channel
    return out


def column_data(log: RunLog, col: Column) -> np.ndarray:
    """The ``(N,)`` samples of one column (a view of the channel's array)."""
    a = log[col.channel]
    return a[(slice(None), *col.index)]
