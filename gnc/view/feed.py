"""Live sources of the view: a bounded feed the control loop never waits on, and its adapters.

The loop side only appends a reference to what it already computed (`LiveFeed.offer`, one
``deque.append``); the viewer's thread drains the feed and turns the items into frame rows
(`gnc.view.scene.frame_rows`). When the viewer lags, the oldest items are dropped and counted
(``LiveFeed.n_dropped``), never the loop delayed.

- `SimTap`: the ``on_tick`` hook of `gnc.sim.loop.run` (one period's row, actuator outputs,
  goal, leg), optionally paced to a real-time factor so a person can watch a simulated run;
- `HardwareTap`: a `gnc.hardware.loop.TickHook` (one `TickRecord` per tick).
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Mapping
from typing import Any

import numpy as np

from gnc.errors import ArgumentError, check_positive
from gnc.view.scene import Scene, VesselMark, frame_rows, scenario_marks, title_of, vessel_mark

__all__ = ["HardwareTap", "LiveFeed", "SimTap"]

#: Log channel of a period-row port whose name differs (as `gnc.sim.loop` logs them).
_ROW_CHANNEL = {"accepted": "pose_accepted", "nu_ref": "nu_d", "alpha": "alpha_cmd"}


class LiveFeed:
    """A bounded FIFO between one producer (the loop) and one consumer (the viewer).

    Parameters
    ----------
    maxlen : int
        Items held; an `offer` to a full feed drops the oldest item.

    Notes
    -----
    `offer` never blocks and allocates nothing but the deque slot. ``n_offered`` is written
    by the producer only, ``n_drained`` by the consumer only, so ``n_dropped`` (offered, not
    drained, not queued) is exact once both are quiet.

    Examples
    --------
    >>> feed = LiveFeed(2)
    >>> for tick in range(3):
    ...     feed.offer(tick)
    >>> feed.drain(), feed.n_dropped
    ([1, 2], 1)
    """

    def __init__(self, maxlen: int = 4096) -> None:
        check_positive("maxlen", maxlen)
        self._q: deque[Any] = deque(maxlen=int(maxlen))
        self.n_offered = 0
        self.n_drained = 0

    def offer(self, item: Any) -> None:
        """Append ``item`` (dropping the oldest when full); O(1), never waits."""
        self._q.append(item)
        self.n_offered += 1

    def drain(self) -> list[Any]:
        """Every queued item, oldest first (consumer side)."""
        out, pop = [], self._q.popleft
        try:
            while True:
                out.append(pop())
        except IndexError:
            pass
        self.n_drained += len(out)
        return out

    def __len__(self) -> int:
        return len(self._q)

    @property
    def n_dropped(self) -> int:
        """Items dropped because the consumer lagged."""
        return max(0, self.n_offered - self.n_drained - len(self._q))


class SimTap:
    """The simulation harness's ``on_tick`` hook (`gnc.sim.loop.run`), feeding the view.

    Parameters
    ----------
    rt : runtime
        The runtime the run uses (its manifest gives the period row's layout).
    scenario : gnc.sim.scenario.Scenario
    speed : float
        Real-time factor the run is paced to (1: simulated time runs as fast as a clock;
        ``math.inf``: unpaced, as fast as the loop runs).
    maxlen : int
        Bound of the `LiveFeed`.
    """

    def __init__(self, rt: Any, scenario: Any, *, speed: float = 1.0, maxlen: int = 4096) -> None:
        if not float(speed) > 0.0:
            raise ArgumentError(f"speed must be positive (inf: unpaced), got {speed!r}")
        manifest = rt.manifest.require_vessel("the live view")
        # the tick the stack runs (`gnc.rt.stack.ControlStack`: an MPC bundle runs its MPC tick)
        mpc = "_mpc" if getattr(manifest, "mpc", None) is not None else ""
        tick = f"{manifest.vessel}_3dof_tick_{scenario.observer}{mpc}"
        if tick not in manifest.ticks:
            raise ArgumentError(f"the bundle has no {tick}: rebuild it")
        self._layout = [(str(n), int(s)) for n, s in manifest.ticks[tick].row]
        self._nf = int(manifest.layout.n_forces)
        self.vessel = vessel_mark(scenario.vessel)
        self.feed = LiveFeed(maxlen)
        self.speed = float(speed)
        self._wall0: float | None = None
        sd = scenario.to_dict()
        marks = scenario_marks(sd)
        meta = {"scenario": sd, "vessel_display_name": manifest.display_name}
        self.scene = Scene(
            source="sim", title=title_of(meta, self.vessel), vessel=self.vessel, **marks
        )  # fmt: skip

    def __call__(
        self,
        *,
        t: float,
        row: np.ndarray,
        act: np.ndarray | None,
        goal: np.ndarray,
        leg: float,
    ) -> None:
        """One tick of the loop: queue it (views of the loop's log arrays, written once), then
        sleep until wall time catches up with ``t / speed``."""
        self.feed.offer((t, row, act, goal, leg))
        if math.isfinite(self.speed):
            now = time.perf_counter()
            if self._wall0 is None:
                self._wall0 = now - t / self.speed
            ahead = self._wall0 + t / self.speed - now
            if ahead > 0.0:
                time.sleep(ahead)

    def take(self) -> np.ndarray:
        """Frame rows of the ticks queued since the last call (viewer side)."""
        items = self.feed.drain()
        if not items:
            return np.zeros((0, len(self.scene.columns)))
        rows = np.array([it[1] for it in items], dtype=float)
        arrays: dict[str, np.ndarray] = {"t": np.array([it[0] for it in items], dtype=float)}
        off = 0
        for name, size in self._layout:
            arrays[_ROW_CHANNEL.get(name, name)] = rows[:, off : off + size]
            off += size
        if items[0][2] is not None:
            arrays["f_act"] = np.array([it[2][: self._nf] for it in items], dtype=float)
        arrays["goal"] = np.array([it[3] for it in items], dtype=float)
        arrays["leg"] = np.array([it[4] for it in items], dtype=float)
        return frame_rows(arrays, self.vessel)


class HardwareTap:
    """A `gnc.hardware.loop.TickHook` that feeds the view (`on_tick` only queues the record).

    Parameters
    ----------
    vessel : str
        Fleet vessel (hull outline and thruster layout).
    meta : mapping, optional
        Run metadata (a ``scenario`` dict gives the goals and their tolerances).
    maxlen : int
        Bound of the `LiveFeed`.
    """

    def __init__(
        self, vessel: str, *, meta: Mapping[str, Any] | None = None, maxlen: int = 4096
    ) -> None:
        self.vessel: VesselMark = vessel_mark(vessel)
        self.feed = LiveFeed(maxlen)
        meta = dict(meta or {})
        marks = scenario_marks(meta.get("scenario"))
        self.scene = Scene(
            source="hardware", title=title_of(meta, self.vessel), vessel=self.vessel, **marks
        )  # fmt: skip
        self._last_pose = np.full(6, np.nan)

    def on_tick(self, record: Any) -> None:
        """Queue the tick's record (`gnc.hardware.loop.TickRecord`); never waits."""
        self.feed.offer(record)

    def take(self) -> np.ndarray:
        """Frame rows of the records queued since the last call (viewer side)."""
        records = self.feed.drain()
        n = len(records)
        if not n:
            return np.zeros((0, len(self.scene.columns)))
        nan3 = np.full(3, np.nan)
        pose = np.empty((n, 6))
        arrays: dict[str, Any] = {
            "t": np.array([r.t for r in records], dtype=float),
            "armed": np.array([r.armed for r in records], dtype=float),
            "eta_ref": np.array([r.command.eta_ref for r in records], dtype=float),
            "thrust_N": np.array([r.frame.force_N for r in records], dtype=float),
            "thrust_angle": np.array([r.frame.angle_rad for r in records], dtype=float),
        }
        for i, r in enumerate(records):
            if r.pose is not None:
                self._last_pose = np.asarray(r.pose.eta, dtype=float)
            pose[i] = self._last_pose
        arrays["pose"] = pose
        outs = [r.output for r in records]
        nf = next((o.f.size for o in outs if o is not None), 0)
        arrays["x_hat"] = np.array([o.x_hat[:3] if o is not None else nan3 for o in outs])
        arrays["f"] = np.array([o.f if o is not None else np.full(nf, np.nan) for o in outs])
        for name in ("eta_d", "goal"):
            vals = [None if o is None else (o.extras or {}).get(name) for o in outs]
            if any(v is not None for v in vals):
                arrays[name] = np.array([nan3 if v is None else v for v in vals], dtype=float)
        legs = [None if o is None else (o.extras or {}).get("leg") for o in outs]
        if any(v is not None for v in legs):
            arrays["leg"] = np.array([np.nan if v is None else v for v in legs], dtype=float)
        return frame_rows(arrays, self.vessel)
