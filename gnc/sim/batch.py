"""Whole runs and batches of them, each one compiled call (`gnc.whole_run`).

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
`gnc.sim.verify.run_one` returns. Supported: DP goal scenarios (``[[goals]]``), velocity
profiles (``[[segments]]``) and missions (``[[legs]]``: DP goals, velocity segments and LOS
path legs, `gnc.whole_run_mission`) on the ideal (6 or 3 DOF) or basin plant, any observer,
thruster failures, disturbances and motion-capture noise, latency and dropouts, with the PID
controller; the hifi plant and MPC bundles still run in the harness (`ArgumentError` says
so for hifi).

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
from gnc.rt.runlog import RunLog
from gnc.rt.stack import ControlStack
from gnc.rt.whole_run_layout import (
    LEG_KIND_CODE,
    LEG_ROWS_FIXED,
    MISSION_OUTPUTS,
    MSTATE,
    block_offsets,
)
from gnc.sim.loop import (
    MocapFeed,
    RunResult,
    channel_units,
    draw_inputs,
    goal_sequencer,
    initial_reference,
    log_arrays,
    mission_arrays,
    mission_sequencer,
    mode_codes,
    run_meta,
    start_mode,
)
from gnc.sim.metrics import scenario_metrics
from gnc.sim.plant import plant_vector
from gnc.sim.scenario import Goal, PathLeg, Scenario, VelocitySegment

__all__ = [
    "Prepared",
    "WholeRunLibrary",
    "build_whole_run_library",
    "check_supported",
    "prepare",
    "run_whole",
    "run_whole_batch",
    "sequencer_kind",
    "whole_run_library",
]

_log = logging.getLogger(__name__)

#: Default plant steps of true-pose history (motion-capture latency plus a period).
HISTORY = 16
#: Goal columns of the padded goal matrix: a multiple of this (one library for most tests).
GOAL_BLOCK = 8
#: Leg columns of a mission's padded leg table: a multiple of this.
LEG_BLOCK = 4
#: Waypoints per path leg in a mission's leg table: a multiple of this.
WAYPOINT_BLOCK = 6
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
        return block_offsets(self.record["layout"][key])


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
    _plant_key(scenario)


def sequencer_kind(scenario: Scenario) -> str:
    """What sets a scenario's references in a whole run (`gnc.whole_run.SEQUENCERS`):
    ``mission`` (legs), ``goals`` (DP goals) or ``profile`` (velocity segments)."""
    if scenario.is_mission:
        return "mission"
    return "goals" if scenario.mode == "dp" else "profile"


def _blocks(n: int, block: int) -> int:
    return block * max(1, math.ceil(n / block))


def _n_ticks(scenario: Scenario) -> int:
    return round(scenario.duration_s / scenario.control_dt) + 1


def _spec(scenario: Scenario, batch: int, parallel: str, history: int) -> dict:
    """What a whole-run library must be for ``scenario`` (its ``extra["whole_run"]``)."""
    check_supported(scenario)
    kind = sequencer_kind(scenario)
    n_wp = max([len(leg.waypoints) for leg in scenario.legs if isinstance(leg, PathLeg)] + [2])
    return {
        "tick": f"{scenario.vessel}_3dof_tick_{scenario.observer}",
        "plant": _plant_key(scenario),
        "n_ticks": _n_ticks(scenario),
        "steps": scenario.steps_per_control,
        "history": int(history),
        "sequencer": kind,
        "n_goals_max": _blocks(len(scenario.goals), GOAL_BLOCK) if kind == "goals" else 1,
        "n_legs_max": _blocks(len(scenario.legs), LEG_BLOCK) if kind == "mission" else 1,
        "n_wp_max": _blocks(n_wp, WAYPOINT_BLOCK) if kind == "mission" else 2,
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
    from gnc.sim.verify import fleet_vessel_bundle
    from gnc.whole_run import whole_run_bundle

    spec = _spec(scenario, batch, parallel, history)
    vb = fleet_vessel_bundle(scenario.vessel, scenario.plant_dt, scenario.control_dt, gains)
    wb = whole_run_bundle(
        vb,
        observer=scenario.observer,
        plant=spec["plant"],
        n_ticks=spec["n_ticks"],
        history=spec["history"],
        n_goals_max=spec["n_goals_max"],
        batch=spec["batch"],
        parallel=parallel,
        sequencer=spec["sequencer"],
        n_legs_max=spec["n_legs_max"],
        n_wp_max=spec["n_wp_max"],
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
class Prepared:
    """One run's packed inputs and what its log needs afterwards (`prepare`)."""

    scenario: Scenario
    X0: np.ndarray
    series: np.ndarray
    feed: MocapFeed
    stack: ControlStack
    health: np.ndarray
    goal_poses: np.ndarray | None
    ref_series: np.ndarray | None


def _leg_table(scenario: Scenario, n_rows: int, L: int, W: int) -> np.ndarray:
    """The mission's leg table (`gnc.whole_run_mission`), columns ``(n_rows, L)``."""
    mission = mission_sequencer(scenario)
    codes = mode_codes("pid")
    table = np.zeros((n_rows, L))
    for j, (leg, plan) in enumerate(zip(mission.legs, mission.plan, strict=True)):
        col = table[:, j]
        col[0], col[1] = LEG_KIND_CODE[plan.kind], codes[plan.kind]
        if isinstance(leg, Goal):
            seq = mission.goal_sequencer(j)
            col[2:5] = seq.poses[0]
            col[5:9] = [seq.pos_inside[0], seq.yaw_inside[0], seq.hold[0], seq.timeout[0]]
        elif isinstance(leg, VelocitySegment):
            col[2:5], col[5], col[6], col[7:10] = leg.nu, leg.duration_s, leg.ramp_s, plan.start_nu
        else:
            wp = np.asarray(leg.waypoints, dtype=float)
            if wp.shape[0] > W:
                raise ArgumentError(f"legs[{j}] has {wp.shape[0]} waypoints, the library {W}")
            col[2:8] = [
                wp.shape[0], leg.speed_m_s, leg.ramp_s,
                leg.acceptance_radius_m - mission.pos_margin_m, leg.timeout_s, plan.start_nu[0],
            ]  # fmt: skip
            col[LEG_ROWS_FIXED : LEG_ROWS_FIXED + 2 * wp.shape[0]] = wp.ravel()
    return table


def prepare(scenario: Scenario, lib: WholeRunLibrary) -> Prepared:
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
    kind = rec.get("sequencer", "goals")
    env, feed = draw_inputs(scenario, n_ticks)
    mode0 = start_mode(scenario, "pid")
    stack = ControlStack(rt, observer=scenario.observer, mode=mode0)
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
    X0[so["ref"]] = initial_reference(stack, scenario, mode0)
    goal_poses = ref_series = None
    if kind == "goals":
        seq = goal_sequencer(scenario)
        goal_poses = seq.poses
        n_goals = seq.poses.shape[0]
        G = int(rec["n_goals_max"])
        goals = np.zeros((7, G))
        goals[0:3, :n_goals] = seq.poses.T
        goals[3:, :n_goals] = [seq.pos_inside, seq.yaw_inside, seq.hold, seq.timeout]
        X0[so["goals"]] = goals.ravel(order="F")
        X0[so["n_goals"]] = n_goals
    elif kind == "mission":
        L, W = int(rec["n_legs_max"]), int(rec["n_wp_max"])
        if len(scenario.legs) > L:
            raise ArgumentError(f"{scenario.name}: {len(scenario.legs)} legs, the library {L}")
        n_rows = (so["legs"].stop - so["legs"].start) // L
        X0[so["legs"]] = _leg_table(scenario, n_rows, L, W).ravel(order="F")
        X0[so["n_legs"]] = len(scenario.legs)
    series = np.zeros((max(block.stop for block in co.values()), n_ticks))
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
    if kind == "profile":
        ref_series = scenario.velocity_reference(n_ticks)
        series[co["nu_ref"]] = ref_series.T
    return Prepared(scenario, X0, series, feed, stack, health, goal_poses, ref_series)


def _finished_legs(
    t: np.ndarray, legs: np.ndarray, passed: np.ndarray, kinds: Sequence[str] | None
) -> list[dict]:
    """The sequencer's finished legs from the leg index after each tick's update (legs
    start where the previous one ended, the first at ``t[0]``)."""
    out, current, t_start = [], 0, float(t[0])
    for n, leg in enumerate(legs):
        while current < leg - 0.5:
            out.append({
                "index": current, "kind": None if kinds is None else kinds[current],
                "t_start": t_start, "t_end": float(t[n]), "passed": bool(passed[n, current]),
            })  # fmt: skip
            current, t_start = current + 1, float(t[n])
    return out


def _result(
    p: Prepared, out: np.ndarray, X_end: np.ndarray, lib: WholeRunLibrary, rt_hash: object
) -> RunResult:
    """The harness's `RunResult` from one run's output columns (n_out, n_ticks) and final
    state."""
    sc, stack = p.scenario, p.stack
    oo, so = lib.offsets("outputs"), lib.offsets("state")
    mio = block_offsets(MISSION_OUTPUTS)
    k = sc.steps_per_control
    kind = lib.record.get("sequencer", "goals")
    n_used = out.shape[1]
    if kind == "goals":
        n_end, leg_after = p.goal_poses.shape[0], out[oo["seq"]][0]  # type: ignore[union-attr]
    elif kind == "mission":
        n_end, leg_after = len(sc.legs), out[oo["mission"]][mio["leg"].start]
    if kind != "profile":
        done = np.flatnonzero(leg_after > n_end - 0.5)
        n_used = int(done[0]) + 1 if done.size else out.shape[1]
    rows = out[oo["row"], :n_used].T
    if not np.all(np.isfinite(rows)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(rows), axis=1))[0])
        raise ArgumentError(f"the closed loop became non-finite at t = {bad * sc.control_dt:.2f} s")
    x0 = np.asarray(sc.x0, dtype=float)
    poses = np.concatenate([x0[:3], out[oo["poses"], :n_used].T.ravel()])
    arrays = log_arrays(rows, stack.tick_layout.row, stack, sc, p.feed, poses, n_used, k)
    t = arrays["t"]
    legs: list[dict] = []
    if kind == "goals":
        leg_n = leg_after[:n_used]
        arrays["goal"] = p.goal_poses[np.minimum(leg_n.astype(int), n_end - 1)]  # type: ignore[index]
        arrays["leg"] = leg_n.copy()
        held = out[oo["seq"]][1][:n_used]
        # the DP sequencer ends at most one leg per tick, the one that just held or timed out
        legs = _finished_legs(t, leg_n, np.repeat(held[:, None] > 0.5, n_end, axis=1), None)
    elif kind == "mission":
        mo = out[oo["mission"], :n_used].T  # MISSION_OUTPUTS per row
        code = mo[:, mio["kind"].start]
        log_rows = np.full((n_used, 13), np.nan)
        log_rows[:, 0:2] = mo[:, mio["mode"].start : mio["leg"].stop]
        is_dp, is_path = code == 0, code == 2
        log_rows[is_dp, 2:5] = mo[is_dp, mio["eta_r"]]
        log_rows[:, 5:8] = np.where((code == 1)[:, None], mo[:, mio["nu_d_dot"]], 0.0)
        log_rows[is_path, 8:13] = mo[is_path, mio["wp_from"].start : mio["U_d"].stop]
        arrays.update(mission_arrays(log_rows))
        passed = X_end[so["mission"]][len(MSTATE) :] > 0.5
        kinds = mission_sequencer(sc).kinds
        legs = _finished_legs(t, mo[:, 2], np.tile(passed, (n_used, 1)), kinds)
    else:
        arrays["nu_d_dot"] = p.ref_series[:n_used, 3:6]  # type: ignore[index]
        arrays["leg"] = sc.segment_index(n_used)
    arrays["health"] = p.health[:n_used]
    if "act" in oo:
        acts = out[oo["act"], :n_used].T
        nf, n_az = arrays["f"].shape[1], len(stack.azimuth_names)
        arrays["f_act"] = acts[:, :nf]
        arrays["alpha_act"] = acts[:, nf : nf + n_az]
        arrays.setdefault("alpha_cmd", acts[:, nf + n_az :])
    meta = run_meta(
        sc, lib.rt.manifest, stack, arrays, p.feed, n_used, bundle_hash=rt_hash, legs=legs,
        mission=kind == "mission", controller="pid",
    )  # fmt: skip
    meta["whole_run"] = lib.record["function"]
    log = RunLog.from_arrays(arrays, channel_units(arrays), meta=meta)
    return RunResult(log=log, metrics=scenario_metrics(log, meta["scenario"]))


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
            calls = [single(X0=c.X0, series=c.series) for c in chunk]
            outs = [np.array(r["out"]) for r in calls]
            ends = [np.asarray(r["X_end"]).ravel() for r in calls]
        else:
            pad = chunk + [chunk[-1]] * (B - len(chunk))
            r = mapped(
                X0=np.stack([c.X0 for c in pad], axis=1),
                series=np.concatenate([c.series for c in pad], axis=1),
            )
            outs = np.split(np.array(r["out"]), B, axis=1)[: len(chunk)]
            ends = list(np.asarray(r["X_end"]).T[: len(chunk)])  # (n_X, B): one column a run
        results.extend(
            _result(c, o, e, lib, rt_hash) for c, o, e in zip(chunk, outs, ends, strict=True)
        )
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
