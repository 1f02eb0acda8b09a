"""Wall clock of a 1,000-run verification campaign, and the Dask path against the process pool.

The campaign is examples/campaigns/four_corner_mismatch.toml: the lab's 4-corner DP test on
C/S Voyager's basin plant over plant mismatch, current, sensor faults and a tunnel failure,
four STL requirements per run, the worst 5 logs kept, the Parquet table written. Timed end to
end through `gnc.campaign.runner.run_campaign` (plan, pool start, every run, the re-runs of the
worst, compaction) on a warm bundle cache (the one-off C build is not a campaign's cost).

1. ``--runs`` (default 1000) runs in the local process pool, one worker per core: target
   under 5 minutes wall clock on this machine.
2. ``--ratio-runs`` (default 200) runs in the pool and the same runs on a Dask LocalCluster
   (one worker process per core, one thread each, started here), back to back: the Dask
   path's wall clock within 20 % of the pool's (pool, Dask, pool again: the Dask time against
   the mean of the two pool times, so a drift of the machine's load cancels). The cluster
   stands as a lab's would: its workers have imported gnc before the campaign (the pool's
   workers are forked from a parent that has; the warm-up is timed and printed apart); each
   loads the bundle within the campaign, as the pool's workers do.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_campaign.py [--runs N]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from targets import target

from gnc.campaign.runner import run_campaign
from gnc.campaign.spec import CampaignSpec
from gnc.sim.verify import build_vessel_library

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = ROOT / "examples" / "campaigns" / "four_corner_mismatch.toml"


def timed(spec: CampaignSpec, library: Path, **kw) -> tuple[float, object]:
    with tempfile.TemporaryDirectory(prefix="bench_campaign_") as out:
        t0 = time.perf_counter()
        summary = run_campaign(spec, out, library=library, **kw)
        return time.perf_counter() - t0, summary


def _warm() -> None:
    """What a standing worker has imported (the campaign runner and its design packages)."""
    import rtamt  # noqa: F401
    import scipy.stats  # noqa: F401

    import gnc.campaign.runner
    import gnc.sim.loop  # noqa: F401


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--ratio-runs", type=int, default=200)
    args = ap.parse_args()
    cores = os.cpu_count() or 1
    base = CampaignSpec.from_toml(CAMPAIGN)
    s = base.scenario
    library = build_vessel_library(s.vessel, plant_dt=s.plant_dt, control_dt=s.control_dt)
    print(f"campaign {base.name}: {s.name} on the {s.plant.kind} plant, {cores} cores")

    spec = dataclasses.replace(base, samples=args.runs)
    wall, summary = timed(spec, library, jobs=cores)
    print(
        f"  process pool, {args.runs} runs: {wall:7.1f} s wall ({args.runs / wall:.2f} runs/s, "
        f"{summary.n_passed} passed)"
    )
    target(f"{args.runs}-run 4-corner campaign wall clock", wall, "<", 300.0, "s")

    from distributed import Client, LocalCluster

    small = dataclasses.replace(base, samples=args.ratio_runs)
    pool_first, _ = timed(small, library, jobs=cores)
    with LocalCluster(
        n_workers=cores, threads_per_worker=1, processes=True, dashboard_address=None
    ) as cluster:
        t0 = time.perf_counter()
        with Client(cluster) as client:
            client.run(_warm)
        warm = time.perf_counter() - t0
        dask_wall, _ = timed(small, library, scheduler=cluster.scheduler_address)
    pool_again, _ = timed(small, library, jobs=cores)
    pool_wall = 0.5 * (pool_first + pool_again)
    print(
        f"  {args.ratio_runs} runs: process pool {pool_first:6.1f} s, Dask {dask_wall:6.1f} s "
        f"(+ {warm:.1f} s warm-up: the workers' imports, before the campaign), process pool "
        f"again {pool_again:6.1f} s"
    )
    target("Dask wall clock / process pool", dask_wall / pool_wall, "<=", 1.2)


if __name__ == "__main__":
    main()
