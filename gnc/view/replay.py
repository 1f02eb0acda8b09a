"""A run log as a replay: its scene, every frame row and its metrics panel.

Any log of the package (`gnc.rt.runlog`: a simulation run saved by ``gnc verify --out``, a
hardware-loop or HIL log directory) is read through `gnc.rt.runlog.RunLog.load`; the vessel is
the scenario's (simulation) or the loop meta's ``vessel`` (hardware).
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import replace
from typing import Any

import numpy as np

from gnc.errors import ArgumentError
from gnc.rt.runlog import RunLog
from gnc.view.panel import panel_from_log
from gnc.view.scene import Scene, frame_rows, scenario_marks, title_of, vessel_mark

__all__ = ["channel_notes", "log_vessel", "replay_of", "scene_of_log"]


def log_vessel(meta: Mapping[str, Any]) -> str:
    """The fleet vessel a log was recorded on."""
    sc = meta.get("scenario")
    if isinstance(sc, Mapping) and sc.get("vessel"):
        return str(sc["vessel"])
    if meta.get("vessel"):
        return str(meta["vessel"])
    raise ArgumentError("the log's meta names no vessel (neither scenario.vessel nor vessel)")


def channel_notes(log: RunLog) -> dict[str, dict[str, str]]:
    """Unit, frame and description of every channel of a log (`ChannelSpec` metadata)."""
    return {
        n: {k: str(getattr(c, k, "") or "") for k in ("unit", "frame", "description")}
        for n, c in log.channels.items()
    }


def scene_of_log(log: RunLog, *, source: str = "replay") -> tuple[Scene, np.ndarray]:
    """The scene (metrics included) and frame rows of a loaded log."""
    vessel = vessel_mark(log_vessel(log.meta))
    marks = scenario_marks(log.meta.get("scenario"))
    rows = frame_rows({n: np.asarray(log[n]) for n in log.channels}, vessel)
    scene = Scene(
        source=source, title=title_of(log.meta, vessel), vessel=vessel,
        channels=channel_notes(log), **marks,
    )  # fmt: skip
    panel = panel_from_log(log, rows, scene.columns, vessel.name)
    return replace(scene, metrics=panel), rows


def replay_of(path: str | os.PathLike[str]) -> tuple[Scene, np.ndarray]:
    """Load the run log at ``path`` (`RunLog.load`) as a replay."""
    log = RunLog.load(path)
    if not len(log):
        raise ArgumentError(f"{path}: the log holds no samples")
    return scene_of_log(log)
