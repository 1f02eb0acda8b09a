"""Running a campaign: one run's row, a local process pool or a Dask cluster, resumable.

Every run is `execute`: the run's scenario through the campaign's executor (`EXECUTORS`:
``harness``, the Python harness `gnc.sim.loop.run` on the compiled bundle, the function behind
``gnc verify``; ``whole``, the whole run in one compiled call, `gnc.sim.batch.run_whole_batch`,
for the scenarios it supports; ``auto``, the first of whole and harness that supports the
scenario), its metrics flattened (`flatten_metrics`), the robustness of each requirement
(`gnc.campaign.stl`), one row. Each worker process (or Dask worker thread) loads the compiled
bundle once and keeps it (a worker without the library file, e.g. on another machine, builds
it through the content-hash cache first).

`run_campaign` skips the runs the folder's journal already holds (`gnc.campaign.store`),
journals each run as it finishes, then keeps the logs of the worst k runs (re-run
deterministically from their seeds: the row must come out the same) and writes the Parquet
table. A campaign killed at any point and started again loses no finished run and runs none
twice.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import os
import socket
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np

from gnc.campaign.spec import CampaignSpec, RunPlan
from gnc.campaign.stl import Requirement, robustness, signals
from gnc.campaign.store import CampaignStore
from gnc.errors import ArgumentError, GncError
from gnc.sim.scenario import Scenario

__all__ = [
    "EXECUTORS",
    "CampaignSummary",
    "Job",
    "execute",
    "flatten_metrics",
    "run_campaign",
    "score",
    "worst_runs",
]

_log = logging.getLogger(__name__)
LogPolicy = Literal["worst", "all", "none"]


@dataclass(frozen=True)
class Job:
    """What every run of a campaign shares (sent once to each worker).

    Parameters
    ----------
    vessel : str
    plant_dt, control_dt : float
        The bundle's rates [s].
    hydro : str or None
        The hifi tier's database (``None``: no hifi tier).
    library : str
        Path of the compiled bundle on the submitting machine.
    requirements : tuple of Requirement
    stl_rate_hz : float
        Monitoring rate [Hz] (0: the log's).
    executor : {'harness', 'whole', 'auto'}
        How each run is executed (`EXECUTORS`).
    """

    vessel: str
    plant_dt: float
    control_dt: float
    hydro: str | None
    library: str
    requirements: tuple[Requirement, ...] = ()
    stl_rate_hz: float = 10.0
    executor: str = "harness"


_LOCAL = threading.local()


def _runtime(job: Job) -> Any:
    """The compiled bundle of ``job``, loaded once per process and thread."""
    cache = getattr(_LOCAL, "rt", None)
    if cache is None:
        cache = _LOCAL.rt = {}
    key = (job.vessel, job.plant_dt, job.control_dt, job.hydro, job.library)
    if key not in cache:
        from gnc.rt import runtime

        path = Path(job.library)
        if not path.exists():  # another machine: build (or find) it in this one's cache
            from gnc.sim.verify import build_vessel_library

            path = build_vessel_library(
                job.vessel, plant_dt=job.plant_dt, control_dt=job.control_dt, hydro=job.hydro
            )
        cache[key] = runtime.load(path)
    return cache[key]


def _python_harness(scenario: Scenario, rt: Any) -> Any:
    from gnc.sim.loop import run

    return run(scenario, rt)


def _whole_supports(scenario: Scenario) -> bool:
    from gnc.sim.batch import check_supported

    try:
        check_supported(scenario)
    except ArgumentError:
        return False
    return True


def _whole_run(scenario: Scenario, _rt: Any) -> Any:
    from gnc.sim.batch import run_whole_batch

    return run_whole_batch([scenario], batch=1)[0]


#: How a run is executed: name -> ``(supports(scenario) -> bool, run(scenario, rt) ->
#: RunResult)``, both returning what `gnc.sim.verify.run_one` returns.
EXECUTORS: dict[str, tuple[Callable[[Scenario], bool], Callable[[Scenario, Any], Any]]] = {
    "whole": (_whole_supports, _whole_run),
    "harness": (lambda _s: True, _python_harness),
}
#: ``auto``: the first of these that supports the scenario.
AUTO_ORDER = ("whole", "harness")


def _executor(scenario: Scenario, choice: str) -> tuple[str, Callable[[Scenario, Any], Any]]:
    names = AUTO_ORDER if choice == "auto" else (choice,)
    for name in names:
        if name not in EXECUTORS:
            raise ArgumentError(f"executor must be auto or one of {', '.join(EXECUTORS)}")
        supports, fn = EXECUTORS[name]
        if supports(scenario):
            return name, fn
    raise ArgumentError(f"executor {choice!r} does not support scenario {scenario.name!r}")


def flatten_metrics(metrics: Any) -> dict[str, float]:
    """The scalar numbers of a metrics dataclass, ``metric.<path>`` (nested ``a.b``); legs as
    ``metric.legs_passed`` / ``metric.legs_total``; ``None`` becomes NaN."""
    out: dict[str, float] = {}

    def walk(obj: Any, prefix: str) -> None:
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            key = f"{prefix}{f.name}"
            if dataclasses.is_dataclass(v):
                walk(v, key + ".")
            elif isinstance(v, bool):
                out[f"metric.{key}"] = float(v)
            elif isinstance(v, (int, float)) or v is None:
                out[f"metric.{key}"] = math.nan if v is None else float(v)

    walk(metrics, "")
    legs = getattr(metrics, "legs", ())
    out["metric.legs_total"] = float(len(legs))
    out["metric.legs_passed"] = float(sum(bool(getattr(g, "passed", False)) for g in legs))
    return out


def execute(plan: RunPlan, job: Job, *, keep_log: bool = False) -> tuple[dict, Any]:
    """Run one campaign run; return its row and (``keep_log``) its `RunLog`, else ``None``.

    A run that fails (e.g. a plant state gone non-finite) gives a row with ``error`` set and
    ``passed`` false; its metrics and robustness are NaN.
    """
    row: dict[str, Any] = {
        "run_id": plan.run_id,
        "sample": plan.sample,
        "replicate": plan.replicate,
        "seed": plan.seed,
        **{f"param.{k}": v for k, v in plan.values.items()},
    }
    t0 = time.perf_counter()
    rt = _runtime(job)
    name, fn = _executor(plan.scenario, job.executor)
    row["executor"] = name
    row["bundle_hash"] = getattr(rt, "hash", None)
    row["worker"] = f"{socket.gethostname()}:{os.getpid()}"
    log = None
    try:
        result = fn(plan.scenario, rt)
        log = result.log
        row.update(flatten_metrics(result.metrics))
        row["scenario_passed"] = bool(result.metrics.passed)
        row["sim_s"] = float(log["t"][-1])
        names = tuple(dict.fromkeys(v for r in job.requirements for v in r.variables))
        sig = signals(log.data, log.meta, names)
        for r in job.requirements:
            rob = robustness(r, sig, np.asarray(log["t"]), rate_hz=job.stl_rate_hz)
            row[f"rob.{r.name}"] = rob
            row[f"pass.{r.name}"] = bool(rob > 0.0)
        row["passed"] = row["scenario_passed"] and all(
            row[f"pass.{r.name}"] for r in job.requirements
        )
        row["error"] = None
    except GncError as exc:
        row["scenario_passed"] = False
        row["passed"] = False
        for r in job.requirements:
            row[f"rob.{r.name}"] = math.nan
            row[f"pass.{r.name}"] = False
        row["error"] = str(exc).splitlines()[0]
        log = None
    row["wall_s"] = time.perf_counter() - t0
    return row, (log if keep_log else None)


def _portable(log: Any) -> tuple[dict, dict, dict] | None:
    if log is None:
        return None
    return {k: np.asarray(v) for k, v in log.data.items()}, dict(log.units), dict(log.meta)


def _task(plan: RunPlan, job: Job, keep_log: bool) -> tuple[dict, Any]:
    """A pool or Dask task: `execute` with the log as plain arrays (picklable)."""
    row, log = execute(plan, job, keep_log=keep_log)
    return row, _portable(log)


Submit = Callable[[list[RunPlan], bool], Iterator[tuple]]


@contextlib.contextmanager
def _backend(job: Job, jobs: int, scheduler: str | None) -> Iterator[Submit]:
    """``submit(plans, keep_log)``: an iterator of `_task` results as they finish, on the
    local process pool (``jobs`` workers; 1: in this process) or the Dask scheduler."""
    if scheduler:
        from distributed import Client, as_completed

        with Client(scheduler) as client:
            job_f = client.scatter(job, broadcast=True)

            def submit_dask(plans: list[RunPlan], keep_log: bool) -> Iterator[tuple]:
                futures = client.map(_task, plans, job=job_f, keep_log=keep_log, pure=False)
                for fut in as_completed(futures):
                    yield fut.result()
                    fut.release()

            yield submit_dask
        return
    if jobs <= 1:
        yield lambda plans, keep_log: (_task(p, job, keep_log) for p in plans)
        return
    from concurrent.futures import ProcessPoolExecutor
    from concurrent.futures import as_completed as completed

    with ProcessPoolExecutor(max_workers=jobs) as pool:

        def submit_pool(plans: list[RunPlan], keep_log: bool) -> Iterator[tuple]:
            futures = [pool.submit(_task, p, job, keep_log) for p in plans]
            for fut in completed(futures):
                yield fut.result()

        yield submit_pool


def score(row: dict[str, Any]) -> float:
    """How well a run did, lower is worse: the least requirement robustness, else minus the
    position RMSE against the goals (or 0); ``-inf`` for a run that failed."""
    if row.get("error"):
        return -math.inf
    robs = [v for k, v in row.items() if k.startswith("rob.") and v is not None]
    if robs:
        return float(min(robs))
    v = row.get("metric.vs_goal.position_rmse_m")
    return -float(v) if v is not None else 0.0


def worst_runs(rows: list[dict[str, Any]], k: int) -> list[dict[str, Any]]:
    """The ``k`` rows of lowest `score` (ties by run id)."""
    return sorted(rows, key=lambda r: (score(r), r["run_id"]))[: max(0, k)]


@dataclass(frozen=True)
class CampaignSummary:
    """The outcome of `run_campaign`: runs in the folder, of them passed, newly run, the
    table's path and the folder."""

    n_runs: int
    n_passed: int
    n_new: int
    results: Path
    out: Path


def _save_log(store: CampaignStore, run_id: int, parts: tuple[dict, dict, dict]) -> None:
    from gnc.rt.runlog import RunLog

    arrays, units, meta = parts
    RunLog.from_arrays(arrays, units, meta=meta).save(store.log_path(run_id), overwrite=True)


def _keep_worst(store: CampaignStore, plans: dict[int, RunPlan], submit: Submit, k: int) -> None:
    """Logs of the worst ``k`` runs: re-run (deterministically, from their seeds) if not kept
    yet; a re-run whose metrics or robustness differ from the journal's is logged."""
    rows = {int(r["run_id"]): r for r in worst_runs(store.rows(), k)}
    again = [plans[i] for i, r in rows.items() if not (store.log_path(i).exists() or r["error"])]
    for new, parts in submit(again, True):
        rid = int(new["run_id"])
        row = rows[rid]
        for key in (c for c in row if c.startswith(("metric.", "rob."))):
            a, b = row[key], new.get(key)
            if not (a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))):
                _log.warning("run %d is not reproducible: %s %r != %r", rid, key, a, b)
                break
        if parts is not None:
            _save_log(store, rid, parts)


def run_campaign(
    spec: CampaignSpec,
    out: str | os.PathLike[str],
    *,
    jobs: int | None = None,
    scheduler: str | None = None,
    logs: LogPolicy = "worst",
    progress: bool = False,
    library: str | os.PathLike[str] | None = None,
) -> CampaignSummary:
    """Run (or resume) a campaign into the folder ``out``.

    Parameters
    ----------
    spec : CampaignSpec
    out : path
        Results folder (`gnc.campaign.store`); runs it already holds are not run again.
    jobs : int, optional
        Local worker processes (default: one per core); ignored with ``scheduler``.
    scheduler : str, optional
        Address of a Dask distributed scheduler (``tcp://host:port``); the runs go there.
    logs : {'worst', 'all', 'none'}
        Keep the logs of the ``spec.keep_worst`` worst runs, of every run, or of none.
    progress : bool
        A progress bar with the estimated time left.
    library : path, optional
        The compiled vessel bundle (`gnc.sim.verify.build_vessel_library` of the scenario's
        vessel and rates); default: built or found in the cache here.

    Returns
    -------
    CampaignSummary
    """
    if logs not in ("worst", "all", "none"):
        raise ArgumentError(f"logs must be one of worst, all, none, got {logs!r}")
    store = CampaignStore(out)
    store.open(spec.to_dict(), spec.fingerprint)
    plans = spec.plan()
    done = store.done()
    todo = [p for p in plans if p.run_id not in done]
    s0 = spec.scenario
    from gnc.sim.verify import build_vessel_library, hydro_database

    if library is None:
        library = build_vessel_library(
            s0.vessel, plant_dt=s0.plant_dt, control_dt=s0.control_dt, hydro=hydro_database(s0)
        )
    job = Job(
        s0.vessel, s0.plant_dt, s0.control_dt, hydro_database(s0), str(library),
        spec.requirements, spec.stl_rate_hz, spec.executor,
    )  # fmt: skip
    _log.info(
        "campaign %s: %d runs, %d done, %d to run", spec.name, len(plans), len(done), len(todo)
    )
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(plans), initial=len(done), unit="run", desc=spec.name)
    n_new = 0
    with _backend(job, jobs or os.cpu_count() or 1, scheduler) as submit:
        for row, parts in submit(todo, logs == "all"):
            if parts is not None:
                _save_log(store, int(row["run_id"]), parts)
            store.append(row)
            n_new += 1
            if bar is not None:
                bar.update(1)
        if bar is not None:
            bar.close()
        if logs == "worst" and spec.keep_worst:
            _keep_worst(store, {p.run_id: p for p in plans}, submit, spec.keep_worst)
    path = store.compact()
    rows = store.rows()
    return CampaignSummary(
        n_runs=len(rows),
        n_passed=sum(bool(r.get("passed")) for r in rows),
        n_new=n_new,
        results=path,
        out=Path(out),
    )
