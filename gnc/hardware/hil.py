"""Joining the two logs of a hardware-in-the-loop run into one sim-format log.

The loop logs what the vessel computer saw and commanded (``t``, ``x_hat``, ``f``, the
stack's extras such as ``eta_d``, ``nu_d``, ``goal``, ``leg``); the virtual vessel logs the true
state ``x`` before each plant step. `merge_hil_logs` adds the true state at each tick time to
the loop's channels, so `sim.metrics.compute_metrics` runs on a HIL run exactly as on a pure
simulation.
"""

from __future__ import annotations

import numpy as np

from gnc.errors import ArgumentError
from gnc.rt.runlog import RunLog

__all__ = ["merge_hil_logs"]


def merge_hil_logs(loop_log: RunLog, vessel_log: RunLog, *, tol_s: float = 1e-6) -> RunLog:
    """The loop log plus ``x`` (true state at each tick's time, from the vessel log).

    Ticks after the vessel's last sample (e.g. after it was killed) are dropped.

    Raises
    ------
    ArgumentError
        A tick time has no vessel sample within ``tol_s`` (clocks not in lock-step).
    """
    t_loop = np.asarray(loop_log["t"])
    t_vv = np.asarray(vessel_log["t"])
    n = int(np.searchsorted(t_loop, t_vv[-1] + tol_s, side="right")) if t_vv.size else 0
    idx = np.clip(np.searchsorted(t_vv, t_loop[:n] - tol_s), 0, max(t_vv.size - 1, 0))
    if n and np.max(np.abs(t_vv[idx] - t_loop[:n])) > tol_s:
        raise ArgumentError("vessel and loop logs are not on the same time base (lock-step?)")
    if "x" in loop_log:
        raise ArgumentError("the loop log already has a channel 'x'")
    arrays = {k: np.asarray(loop_log[k])[:n] for k in loop_log.channels}
    units = dict(loop_log.units)
    arrays["x"] = np.asarray(vessel_log["x"])[idx]
    units["x"] = vessel_log.units["x"]
    meta = {**dict(loop_log.meta), "vessel_log": dict(vessel_log.meta), "source": "hil"}
    return RunLog.from_arrays(arrays, units, meta=meta)
