"""Verification jobs: build (or reuse) the vessel bundle, run scenarios, report.

Used by ``gnc verify`` and ``make run``. Seeded variants run in a process pool; each worker
loads the same cached compiled library.
"""

from __future__ import annotations

import logging
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Literal

import numpy as np

from gnc.rt import runtime
from gnc.rt.runlog import RunLog
from gnc.sim.loop import RunResult, run
from gnc.sim.metrics import scenario_metrics
from gnc.sim.scenario import Scenario

__all__ = [
    "Backend",
    "build_vessel_library",
    "fleet_vessel_bundle",
    "hydro_database",
    "load_backend",
    "run_many",
    "run_one",
]

Backend = Literal["compiled", "casadi"]
_log = logging.getLogger(__name__)


def fleet_vessel_bundle(
    vessel: str,
    plant_dt: float,
    control_dt: float,
    gains: Path | None,
    hydro: str | None = None,
    mpc: object | None = None,
) -> object:
    """The vessel bundle (`gnc.codegen.Bundle`) of a fleet vessel, with the gains of a gains
    file if given, and the hifi plant tier on a hydrodynamic database if ``hydro`` is not
    ``None`` (``""``: the vessel's default, `gnc.sim.hifi_inputs.load_hydro`); an MPC bundle
    on the configuration ``mpc`` (`gnc.mpc.MpcConfig`) if given."""
    from gnc.bundles import vessel_bundle
    from gnc.design.gains import load_gains
    from gnc.models import fleet

    params = fleet.load(vessel)
    g = None
    if gains is not None:
        g = load_gains(gains, params=params, controller_rate_hz=1.0 / control_dt)
    extra = {}
    if hydro is not None:
        from gnc.plant_hifi import hifi_bundle_inputs

        extra = hifi_bundle_inputs(vessel, hydro)
    if mpc is not None:
        extra["mpc"] = mpc
    return vessel_bundle(params, plant_dt=plant_dt, control_dt=control_dt, gains=g, **extra)


def build_vessel_library(
    vessel: str,
    *,
    plant_dt: float,
    control_dt: float,
    gains: Path | None = None,
    hydro: str | None = None,
    mpc: object | None = None,
) -> Path:
    """Build (or find in the cache) the compiled bundle of a fleet vessel; return its path.

    ``gains``: a gains file (`gnc.design.load_gains`) replacing the designed default gains;
    ``hydro``: with the hifi plant tier on that database; ``mpc``: an MPC bundle on that
    `gnc.mpc.MpcConfig` (`fleet_vessel_bundle`).
    """
    from gnc.codegen import build

    return Path(build(fleet_vessel_bundle(vessel, plant_dt, control_dt, gains, hydro, mpc)).path)


def hydro_database(scenario: Scenario) -> str | None:
    """The database of a hifi scenario's bundle (``None``: no hifi tier needed)."""
    return scenario.plant.hydro if scenario.plant.kind == "hifi" else None


def load_backend(
    scenario: Scenario,
    backend: Backend = "compiled",
    library: Path | None = None,
    *,
    gains: Path | None = None,
    mpc: object | None = None,
):
    """A runtime of the scenario's vessel bundle (an MPC bundle on ``mpc`` if given):
    compiled library or CasADi Functions."""
    if backend == "casadi":
        from gnc.codegen import casadi_runtime

        bundle = fleet_vessel_bundle(
            scenario.vessel, scenario.plant_dt, scenario.control_dt, gains,
            hydro_database(scenario), mpc,
        )  # fmt: skip
        return casadi_runtime(bundle)
    if library is None:
        library = build_vessel_library(
            scenario.vessel, plant_dt=scenario.plant_dt, control_dt=scenario.control_dt,
            gains=gains, hydro=hydro_database(scenario), mpc=mpc,
        )  # fmt: skip
    return runtime.load(library)


def run_one(
    scenario: Scenario,
    *,
    backend: Backend = "compiled",
    library: Path | None = None,
    gains: Path | None = None,
    progress: bool = False,
    mpc: object | None = None,
) -> RunResult:
    """Run one scenario (``gains``: a gains file for the bundle; ``mpc``: on the MPC bundle
    of that `gnc.mpc.MpcConfig`, DP in mode ``mpc``; see `build_vessel_library`)."""
    rt = load_backend(scenario, backend, library, gains=gains, mpc=mpc)
    return run(scenario, rt, progress=progress)


def _worker(args: tuple[Scenario, str]) -> tuple[dict, dict, dict]:
    """Run in a pool process; return the log as plain (picklable) arrays, units and meta."""
    scenario, library = args
    log = run(scenario, runtime.load(Path(library))).log
    return {k: np.asarray(v) for k, v in log.data.items()}, dict(log.units), dict(log.meta)


def _result(parts: tuple[dict, dict, dict]) -> RunResult:
    arrays, units, meta = parts
    log = RunLog.from_arrays(arrays, units, meta=meta)
    return RunResult(log=log, metrics=scenario_metrics(log, meta["scenario"]))


def run_many(
    scenarios: list[Scenario],
    *,
    jobs: int = 2,
    gains: Path | None = None,
    progress: bool = False,
    mpc: object | None = None,
) -> list[RunResult]:
    """Run scenarios of one vessel in a process pool on the compiled bundle (built once;
    ``gains``: a gains file for it, ``mpc``: the MPC bundle, see `build_vessel_library`)."""
    s0 = scenarios[0]
    library = build_vessel_library(
        s0.vessel, plant_dt=s0.plant_dt, control_dt=s0.control_dt, gains=gains,
        hydro=hydro_database(s0), mpc=mpc,
    )  # fmt: skip
    work = [(s, str(library)) for s in scenarios]
    if jobs <= 1:
        return [_result(_worker(w)) for w in work]
    results: list[RunResult] = []
    with ProcessPoolExecutor(max_workers=jobs) as pool:
        it = pool.map(_worker, work)
        if progress:
            from tqdm import tqdm

            it = tqdm(it, total=len(work), unit="run")
        results.extend(_result(parts) for parts in it)
    return results
