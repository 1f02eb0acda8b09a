"""Whole DP runs and batches of them, each one compiled call (`gnc.whole_run`).

The run-time side of `gnc.whole_run`: it draws every input series of a run with the same
random streams, in the same order, as the Python harness (`gnc.sim.loop.run`: the
disturbance series from the scenario seed's first child stream, the motion-capture plan from
the second), packs them, calls the compiled whole run (or its ``map`` over a batch), and
turns the output columns into the harness's `RunLog` and metrics. For one scenario and seed
the log channels equal the harness's (the same compiled period inside), and so do the
metrics and the verdict.

Entry points (the campaign runner's, `gnc.campaign`)::

    from gnc.sim.batch import run_whole, run_whole_batch
    results = run_whole(scenario, seeds=range(100))     # list[RunResult], one per seed
    results = run_whole_batch([s1, s2, ...])            # scenarios of one vessel and length
    path = build_whole_run_library(scenario)            # in a pool's parent, then per worker:
    results = run_whole_batch(chunk, library=path)      # loads it, no CasADi needed

Each `RunResult` (`gnc.sim.loop.RunResult`) holds the run's log (the harness's channels
and meta) and its metrics (`gnc.sim.metrics.RunMetrics`, ``.passed``), exactly what
`gnc.sim.verify.run_one` returns. Supported: DP goal scenarios (``[[goals]]``) on the ideal
(6 or 3 DOF) or basin plant, any observer, thruster failures, disturbances and motion-capture
noise, latency and dropouts; missions, velocity profiles and the hifi plant still run in the
harness (`ArgumentError` says so).

The compiled library (``<vessel>_whole``) is built through `gnc.codegen.build` (content-hash
cache) on the first call for a (vessel, rates, gains, observer, plant, run length) and kept
for the process. Memory: about ``8 (n_series + n_out) n_ticks`` bytes per run (4-corner on
the basin plant: 25 + 53 doubles x 18,001 periods, 11 MB), so batches run in chunks of
``batch`` runs per call. NumPy only at import; building needs the design extra.
"""

from __future__ import annotations

import logging
import math
import threading
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from gnc.errors import ArgumentError
from gnc.models import fleet
from gnc.models.params import STATE3_INDEX
from gnc.rt import runtime
from gnc.rt.modes import Mode
from gnc.rt.runlog import RunLog
from gnc.rt.stack import ControlStack
from gnc.sim.loop import (
    _UNITS,
    RunResult,
    _draw_inputs,
    _goal_sequencer,
    _log_arrays,
    _MocapFeed,
)
from gnc.sim.metrics import scenario_metrics
from gnc.sim.plant import plant_vector
from gnc.sim.scenario import Scenario

__all__ = [
    "WholeRunLibrary",
    "build_whole_run_library",
    "check_supported",
    "prepare",
    "run_whole",
    "run_whole_batch",
    "whole_run_library",
]

_log = logging.getLogger(__name__)

#: Default plant steps of true-pose history (motion-capture latency plus a period).
HISTORY = 16
#: Goal columns of the padded goal matrix: a multiple of this (one library for most tests).
GOAL_BLOCK = 8
#: Default runs per batched call.
BATCH = 8


@dataclass(frozen=True)
class WholeRunLibrary:
    """A loaded whole-run library: the runtime and its ``extra["whole_run"]`` record."""

    rt: Any
    record: dict

    @property
    def n_ticks(self) -> int:
        """Control periods of one run."""
        return int(self.record["n_ticks"])

    def offsets(self, key: str) -> dict[str, slice]:
        """Slices of the blocks of ``state``, ``series`` or ``outputs``."""
        out, off = {}, 0
        for name, size in self.record["layout"][key]:
            out[name] = slice(off, off + int(size))
            off += int(size)
        return out


_LIBS: dict[tuple, WholeRunLibrary] = {}
_LIBS_LOCK = threading.Lock()


def _plant_key(scenario: Scenario) -> str:
    kind = scenario.plant.kind
    if kind == "hifi":
        raise ArgumentError(
            "whole runs support the ideal and basin plants; run hifi in the harness"
        )
    return "basin" if kind == "basin" else str(scenario.plant_dof)


def check_supported(scenario: Scenario) -> None:
    """Raise `ArgumentError` (one line, saying why) if whole runs cannot run ``scenario``."""
    if scenario.is_mission or scenario.mode != "dp":
        raise ArgumentError(
            f"{scenario.name}: whole runs support DP goal scenarios; run missions and velocity "
            "profiles in the harness (gnc.sim.loop.run)"
        )
    _plant_key(scenario)


_check_supported = check_supported  # the name the campaign runner first used


def _n_ticks(scenario: Scenario) -> int:
    return round(scenario.duration_s / scenario.control_dt) + 1


def _spec(scenario: Scenario, batch: int, parallel: str, history: int) -> dict:
    """What a whole-run library must be for ``scenario`` (its ``extra["whole_run"]``)."""
    check_supported(scenario)
    return {
        "tick": f"{scenario.vessel}_3dof_tick_{scenario.observer}",
        "plant": _plant_key(scenario),
        "n_ticks": _n_ticks(scenario),
        "steps": scenario.steps_per_control,
        "history": int(history),
        "n_goals_max": GOAL_BLOCK * math.ceil(len(scenario.goals) / GOAL_BLOCK),
        "batch": int(batch),
        "parallel": parallel,
    }


def build_whole_run_library(
    scenario: Scenario,
    *,
    batch: int = BATCH,
    parallel: Literal["serial", "thread"] = "serial",
    history: int = HISTORY,
    gains: Path | None = None,
) -> Path:
    """Build (or find in the cache, `gnc.codegen.build`) the whole-run library; its path.

    The library depends on the vessel, rates, gains, observer, plant tier, run length
    (``round(duration / control_dt) + 1`` periods), ``history``, the padded goal count and
    ``batch``; scenarios equal in those share it (any seed, noise, disturbance, goals,
    failures, plant parameters). Needs the design extra; a process pool builds it once in
    the parent and hands the path to its workers (``library=`` of `run_whole_batch`).
    """
    from gnc.codegen import build
    from gnc.sim.verify import _vessel_bundle
    from gnc.whole_run import whole_run_bundle

    spec = _spec(scenario, batch, parallel, history)
    vb = _vessel_bundle(scenario.vessel, scenario.plant_dt, scenario.control_dt, gains)
    wb = whole_run_bundle(
        vb,
        observer=scenario.observer,
        plant=spec["plant"],
        n_ticks=spec["n_ticks"],
        history=spec["history"],
        n_goals_max=spec["n_goals_max"],
        batch=spec["batch"],
        parallel=parallel,
    )
    return Path(build(wb).path)


def whole_run_library(
    scenario: Scenario,
    *,
    batch: int = BATCH,
    parallel: Literal["serial", "thread"] = "serial",
    history: int = HISTORY,
    gains: Path | None = None,
    library: Path | None = None,
) -> WholeRunLibrary:
    """The loaded whole-run library for this scenario (built on first use, then kept for the
    process); ``library``: load that built library instead, checked against the scenario."""
    spec = _spec(scenario, batch, parallel, history)
    key = (
        scenario.vessel, scenario.plant_dt, scenario.control_dt, gains and str(gains),
        None if library is None else str(library), *spec.values(),
    )  # fmt: skip
    with _LIBS_LOCK:
        lib = _LIBS.get(key)
        if lib is None:
            if library is None:
                library = build_whole_run_library(
                    scenario, batch=batch, parallel=parallel, history=history, gains=gains
                )
            rt = runtime.load(Path(library))
            record = dict(rt.manifest.extra.get("whole_run") or {})
            wrong = [k for k, v in spec.items() if record.get(k) != v]
            if wrong:
                raise ArgumentError(
                    f"{library} is not the whole-run library of {scenario.name}: its "
                    + ", ".join(f"{k} is {record.get(k)!r}, not {spec[k]!r}" for k in wrong)
                )
            lib = WholeRunLibrary(rt, record)
            _LIBS[key] = lib
    return lib


@dataclass(frozen=True)
class _Prepared:
    """One run's packed inputs and what its log needs afterwards."""

    scenario: Scenario
    X0: np.ndarray
    series: np.ndarray
    feed: _MocapFeed
    stack: ControlStack
    health: np.ndarray
    goal_poses: np.ndarray


def prepare(scenario: Scenario, lib: WholeRunLibrary) -> _Prepared:
    """Pack one run's initial state, constants and input series (as `gnc.sim.loop.run`)."""
    rt, rec = lib.rt, lib.record
    manifest = rt.manifest.require_vessel("a whole run")
    if manifest.vessel != scenario.vessel:
        raise ArgumentError(
            f"the library is for {manifest.vessel!r}, the scenario for {scenario.vessel!r}"
        )
    k = scenario.steps_per_control
    n_ticks = _n_ticks(scenario)
    if n_ticks != lib.n_ticks or k != int(rec["steps"]):
        raise ArgumentError(
            f"{scenario.name}: needs {n_ticks} periods of {k} steps, the library runs "
            f"{lib.n_ticks} of {rec['steps']}"
        )
    env, feed = _draw_inputs(scenario, n_ticks)
    stack = ControlStack(rt, observer=scenario.observer, mode=scenario.mode)
    x0 = np.asarray(scenario.x0, dtype=float)
    stack.reset(x0[:3], x0[3:])
    so, co = lib.offsets("state"), lib.offsets("series")
    X0 = np.zeros(max(block.stop for block in so.values()))
    if scenario.plant_dof == 6:
        X0[so["x"]][list(STATE3_INDEX)] = x0
    else:
        X0[so["x"]] = x0
    if "p_plant" in so:
        p_plant = plant_vector(fleet.load(scenario.vessel), scenario.plant, scenario.plant_dt)
        if p_plant.size != so["p_plant"].stop - so["p_plant"].start:
            raise ArgumentError("the library's basin plant parameters differ: rebuild it")
        X0[so["p_plant"]] = p_plant
    X0[so["s"]] = stack.state
    history = int(rec["history"])
    X0[so["hist"]] = np.tile(x0[:3], history + 1)
    X0[so["x_hat"]] = x0
    ref = np.zeros(so["ref"].stop - so["ref"].start)
    off = 0
    for name, size in stack.tick_layout.ref:
        part = ref[off : off + int(size)]
        if name == "mode":
            part[0] = Mode.parse(scenario.mode)
        elif name == "eta_r":
            part[:] = x0[:3]
        elif name == "nu_d":
            part[:] = x0[3:]
        off += int(size)
    X0[so["ref"]] = ref
    seq = _goal_sequencer(scenario)
    n_goals = seq.poses.shape[0]
    G = int(rec["n_goals_max"])
    goals = np.zeros((7, G))
    goals[0:3, :n_goals] = seq.poses.T
    goals[3:, :n_goals] = [seq.pos_inside, seq.yaw_inside, seq.hold, seq.timeout]
    X0[so["goals"]] = goals.ravel(order="F")
    X0[so["n_goals"]] = n_goals
    series = np.zeros((co["mask"].stop, n_ticks))
    series[co["t"]] = np.arange(n_ticks) * k * scenario.plant_dt
    has = feed.step >= 0
    lag = np.arange(n_ticks) * k - feed.step
    if np.any(lag[has] > history):
        raise ArgumentError(
            f"{scenario.name}: a pose sample is {int(lag[has].max())} plant steps old, the "
            f"library keeps {history}: build it with a longer history"
        )
    series[co["pose_col"]] = np.where(has, history - lag, 0)
    series[co["pose_valid"]] = has
    series[co["noise"]] = feed.noise.T
    series[co["env"]] = env.reshape(n_ticks, -1).T
    health = scenario.health_mask(n_ticks, list(manifest.layout.names))
    series[co["mask"]] = health.T
    return _Prepared(scenario, X0, series, feed, stack, health, seq.poses)


def _result(p: _Prepared, out: np.ndarray, lib: WholeRunLibrary, rt_hash: object) -> RunResult:
    """The harness's `RunResult` from one run's output columns (n_out, n_ticks)."""
    sc, stack = p.scenario, p.stack
    oo = lib.offsets("outputs")
    k = sc.steps_per_control
    n_goals = p.goal_poses.shape[0]
    leg_after = out[oo["seq"]][0]
    held = out[oo["seq"]][1]
    done = np.flatnonzero(leg_after > n_goals - 0.5)
    n_used = int(done[0]) + 1 if done.size else out.shape[1]
    rows = out[oo["row"], :n_used].T
    if not np.all(np.isfinite(rows)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(rows), axis=1))[0])
        raise ArgumentError(f"the closed loop became non-finite at t = {bad * sc.control_dt:.2f} s")
    x0 = np.asarray(sc.x0, dtype=float)
    poses = np.concatenate([x0[:3], out[oo["poses"], :n_used].T.ravel()])
    row_layout = stack.tick_layout.row
    arrays = _log_arrays(rows, row_layout, stack, sc, p.feed, poses, n_used, k)
    legs = leg_after[:n_used]
    arrays["goal"] = p.goal_poses[np.minimum(legs.astype(int), n_goals - 1)]
    arrays["leg"] = legs.copy()
    arrays["health"] = p.health[:n_used]
    if "act" in oo:
        acts = out[oo["act"], :n_used].T
        nf, n_az = arrays["f"].shape[1], len(stack.azimuth_names)
        arrays["f_act"] = acts[:, :nf]
        arrays["alpha_act"] = acts[:, nf : nf + n_az]
        arrays.setdefault("alpha_cmd", acts[:, nf + n_az :])
    t = arrays["t"]
    legs_meta, before, t_start = [], 0.0, 0.0
    for n in range(n_used):
        if legs[n] > before + 0.5:
            legs_meta.append(
                {"index": int(before), "t_start": t_start, "t_end": float(t[n]),
                 "passed": bool(held[n] > 0.5)}
            )  # fmt: skip
            before, t_start = float(legs[n]), float(t[n])
    units = {name: _UNITS[name] for name in arrays}
    pose_valid = p.feed.sample[:n_used] >= 0
    gated = int(np.sum(pose_valid & (arrays["pose_accepted"] < 0.5)))
    manifest = lib.rt.manifest
    scenario_dict = sc.to_dict()
    meta = {
        "scenario": scenario_dict,
        "bundle_hash": rt_hash,
        "vessel_display_name": manifest.display_name,
        "force_labels": list(manifest.layout.labels),
        "thruster_names": list(manifest.layout.names),
        "azimuth_names": stack.azimuth_names,
        "sequencer_legs": legs_meta,
        "pose_gated": gated if sc.observer == "ekf" else 0,
        "pose_invalid": 0,
        "mocap_dropped": p.feed.n_dropped(n_used),
        "whole_run": lib.record["function"],
    }
    log = RunLog.from_arrays(arrays, units, meta=meta)
    return RunResult(log=log, metrics=scenario_metrics(log, scenario_dict))


def run_whole_batch(
    scenarios: Sequence[Scenario],
    *,
    batch: int = BATCH,
    parallel: Literal["serial", "thread"] = "serial",
    history: int = HISTORY,
    gains: Path | None = None,
    library: Path | None = None,
) -> list[RunResult]:
    """Run scenarios of one kind (vessel, rates, observer, plant, length), ``batch`` per call.

    Parameters
    ----------
    scenarios : sequence of Scenario
        DP goal scenarios sharing one whole-run library (`whole_run_library`).
    batch : int
        Runs per compiled call (``<whole>_map<batch>``); a last partial chunk is padded with
        copies of its last run. 1: one call per run.
    parallel : {'serial', 'thread'}
        Parallelisation of the batched map.
    history : int
        Plant steps of pose history in the library (the motion-capture latency bound).
    gains : Path, optional
        A gains file for the vessel bundle.
    library : Path, optional
        A built whole-run library (`build_whole_run_library`) to load instead of building.

    Returns
    -------
    list of RunResult
        In the order of ``scenarios``; as `gnc.sim.loop.run` would return them.
    """
    if not scenarios:
        return []
    lib = whole_run_library(
        scenarios[0], batch=batch, parallel=parallel, history=history, gains=gains,
        library=library,
    )  # fmt: skip
    rec, rt = lib.record, lib.rt
    rt_hash = getattr(rt, "hash", None)
    single = rt[rec["function"]]
    mapped = rt[rec["batch_function"]] if rec["batch_function"] else None
    B = int(rec["batch"])
    results: list[RunResult] = []
    for i in range(0, len(scenarios), B if mapped is not None else 1):
        chunk = [prepare(s, lib) for s in scenarios[i : i + (B if mapped is not None else 1)]]
        if mapped is None or len(chunk) == 1:
            outs = [np.array(single(X0=c.X0, series=c.series)["out"]) for c in chunk]
        else:
            pad = chunk + [chunk[-1]] * (B - len(chunk))
            r = mapped(
                X0=np.stack([c.X0 for c in pad], axis=1),
                series=np.concatenate([c.series for c in pad], axis=1),
            )
            outs = np.split(np.array(r["out"]), B, axis=1)[: len(chunk)]
        results.extend(_result(c, o, lib, rt_hash) for c, o in zip(chunk, outs, strict=True))
    return results


def run_whole(
    scenario: Scenario,
    seeds: Iterable[int] | None = None,
    **options: Any,
) -> list[RunResult]:
    """Run one scenario for each seed (default: its own), each a whole compiled run.

    ``options`` go to `run_whole_batch` (``batch``, ``parallel``, ``history``, ``gains``,
    ``library``).
    Returns one `RunResult` per seed, in order.
    """
    seeds = [scenario.seed] if seeds is None else [int(s) for s in seeds]
    return run_whole_batch([scenario.with_(seed=s) for s in seeds], **options)
