"""Campaigns (gnc.campaign): the campaign file and its parameter names, sampling designs
checked by their defining properties, a small campaign in the process pool and on a Dask
LocalCluster (the same rows), the Parquet table and the HTML report (Wilson interval against
statsmodels, Spearman against ranks by hand)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from gnc.campaign.report import sensitivity, wilson_interval, write_report
from gnc.campaign.runner import run_campaign
from gnc.campaign.sampling import Parameter, design, run_seed
from gnc.campaign.spec import CampaignSpec, apply_parameters, parameter_names
from gnc.campaign.store import CampaignStore
from gnc.errors import ArgumentError
from gnc.sim.scenario import Scenario

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "examples" / "campaigns" / "one_side_basin.toml"

CAMPAIGN = f"""
name = "tiny"
scenario = "{BASE}"
method = "lhs"
samples = 4
seed = 3
keep_worst = 1

[fixed]
max_duration_s = 8.0

[parameters]
"plant.hull.mass_scale" = {{ distribution = "uniform", low = 0.8, high = 1.2 }}
"current.speed_m_s" = {{ distribution = "uniform", low = 0.0, high = 0.03 }}
"mocap.latency_s" = {{ distribution = "choice", values = [0.0, 0.04] }}

[[requirements]]
name = "tracking"
formula = "always(pos_err_ref < 0.25)"

[[requirements]]
name = "saturation_2s"
formula = "always(once[0:2](sat < 0.99))"
"""


@pytest.fixture(scope="module")
def campaign_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("campaign") / "tiny.toml"
    path.write_text(CAMPAIGN)
    return path


@pytest.fixture(scope="module")
def pool_run(campaign_file: Path, voyager_library: Path, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("pool")
    spec = CampaignSpec.from_toml(campaign_file)
    s = run_campaign(spec, out, jobs=2, library=voyager_library)
    assert (s.n_runs, s.n_new) == (4, 4)
    return out


def test_example_campaign_files_read() -> None:
    paths = sorted((ROOT / "examples" / "campaigns").glob("*.toml"))
    for path in (p for p in paths if p.name != "one_side_basin.toml"):  # that one: a scenario
        spec = CampaignSpec.from_toml(path)
        assert spec.parameters and spec.requirements, path
        if spec.method != "grid":
            spec = dataclasses.replace(spec, samples=4)
        plans = spec.plan()
        assert len({p.run_id for p in plans}) == len(plans) >= 4


def test_parameter_names_and_overrides() -> None:
    base = Scenario.from_toml(BASE)
    names = parameter_names(base)
    for n in ("plant.hull.mass_scale", "plant.hull.damping_scale[1]", "mocap.dropout_prob",
              "disturbance.current_ned[0]", "goals[1].pos_tol_m", "failure.tunnel",
              "current.direction_deg"):  # fmt: skip
        assert n in names
    assert "vessel" not in names and "plant.kind" not in names
    sc = apply_parameters(
        base,
        {
            "current.speed_m_s": 0.02,
            "current.direction_deg": 90.0,
            "failure.tunnel": 5.0,
            "plant.hull.damping_scale[1]": 0.3,
            "seed": 11,
        },
    )
    np.testing.assert_allclose(sc.disturbance.current_ned, (0.0, 0.02), atol=1e-15)
    assert sc.thruster_failures == ((5.0, "tunnel"),)
    assert sc.plant.hull.damping_scale[1] == 0.3 and sc.seed == 11
    assert apply_parameters(sc, {"failure.tunnel": -1.0}).thruster_failures == ()
    with pytest.raises(ArgumentError, match=r"did you mean plant\.hull\.mass_scale.*valid: "):
        apply_parameters(base, {"plant.hull.mass_scal": 1.0})
    with pytest.raises(ArgumentError, match="latency_s must be a whole number"):
        apply_parameters(base, {"mocap.latency_s": 0.015})


def test_latin_hypercube_fills_every_stratum() -> None:
    n = 20
    ps = (
        Parameter("a", "uniform", low=2.0, high=4.0),
        Parameter("b", "normal", mean=1.0, std=0.1, low=0.9, high=1.3),
    )
    pts = design(ps, method="lhs", samples=n, seed=5)
    a = np.array([p["a"] for p in pts])
    assert sorted(np.floor((a - 2.0) / 2.0 * n).astype(int)) == list(range(n))
    b = np.array([p["b"] for p in pts])
    assert b.min() >= 0.9 and b.max() <= 1.3
    # the normal's strata: its CDF (scipy's truncnorm, an independent transform) of each value
    from scipy.stats import truncnorm

    u = truncnorm.cdf(b, -1.0, 3.0, loc=1.0, scale=0.1)
    assert sorted(np.floor(u * n).astype(int)) == list(range(n))


def test_sobol_grid_choice_and_seeds() -> None:
    pts = design((Parameter("x", "uniform", low=0.0, high=1.0),), method="sobol", samples=8, seed=1)
    x = np.array([p["x"] for p in pts])
    assert sorted(np.floor(x * 8).astype(int)) == list(range(8))  # base-2 net: one per 1/8
    grid = design(
        (Parameter("a", "choice", values=(1, 2, 3)), Parameter("b", "uniform", low=0, high=1, n=2)),
        method="grid",
        samples=None,
        seed=0,
    )
    assert [(g["a"], g["b"]) for g in grid] == [(a, b) for a in (1, 2, 3) for b in (0.0, 1.0)]
    c = design((Parameter("c", "choice", values=("ekf", "passive")),), method="random",
               samples=50, seed=2)  # fmt: skip
    assert {p["c"] for p in c} == {"ekf", "passive"}
    seeds = {run_seed(0, i) for i in range(1000)}
    assert len(seeds) == 1000 and run_seed(0, 3) == run_seed(0, 3) != run_seed(1, 3)


def test_pool_campaign_rows(pool_run: Path, campaign_file: Path) -> None:
    import pyarrow.parquet as pq

    table = pq.read_table(pool_run / "results.parquet").to_pydict()
    spec = CampaignSpec.from_toml(campaign_file)
    plans = {p.run_id: p for p in spec.plan()}
    assert sorted(table["run_id"]) == [0, 1, 2, 3]
    for i, rid in enumerate(table["run_id"]):
        assert table["seed"][i] == plans[rid].seed
        assert table["param.plant.hull.mass_scale"][i] == plans[rid].values["plant.hull.mass_scale"]
        assert table["passed"][i] == (
            table["scenario_passed"][i] and table["pass.tracking"][i]
            and table["pass.saturation_2s"][i]
        )  # fmt: skip
        assert table["pass.tracking"][i] == (table["rob.tracking"][i] > 0)
        assert table["bundle_hash"][i] and table["error"][i] is None
        assert math.isfinite(table["metric.vs_goal.position_rmse_m"][i])
    logs = sorted(p.name for p in (pool_run / "logs").iterdir())
    assert len(logs) == 1  # keep_worst = 1


def test_saturation_signal_on_a_kept_log(pool_run: Path) -> None:
    from gnc.campaign.stl import signals
    from gnc.rt.runlog import RunLog

    log = RunLog.load(next((pool_run / "logs").iterdir()))
    sat = signals(log.data, log.meta, ("sat",))["sat"]
    f = np.asarray(log["f"])  # voyager: tunnel (fixed), port and starboard (azimuth), 1 N each
    labels = list(log.meta["force_labels"])
    by_hand = np.abs(f[:, labels.index("tunnel")])
    for az in ("port", "starboard"):
        fx, fy = f[:, labels.index(f"{az}_Fx")], f[:, labels.index(f"{az}_Fy")]
        by_hand = np.maximum(by_hand, np.hypot(fx, fy))
    np.testing.assert_allclose(sat, by_hand, atol=1e-12)


def test_dask_local_cluster_gives_the_same_rows(
    pool_run: Path, campaign_file: Path, voyager_library: Path, tmp_path: Path
) -> None:
    from distributed import LocalCluster

    spec = CampaignSpec.from_toml(campaign_file)
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        s = run_campaign(
            spec, tmp_path, scheduler=cluster.scheduler_address, library=voyager_library
        )
    assert (s.n_runs, s.n_new) == (4, 4)
    dask_rows = {r["run_id"]: r for r in CampaignStore(tmp_path).rows()}
    for r in CampaignStore(pool_run).rows():
        d = dask_rows[r["run_id"]]
        for key, v in r.items():
            if key.startswith(("metric.", "rob.", "pass.", "param.")) or key == "seed":
                assert d[key] == v, key


def test_a_different_campaign_in_the_folder_is_refused(pool_run: Path, tmp_path: Path) -> None:
    other = tmp_path / "other.toml"
    other.write_text(CAMPAIGN.replace("seed = 3", "seed = 4"))
    with pytest.raises(ArgumentError, match="another campaign"):
        run_campaign(CampaignSpec.from_toml(other), pool_run, jobs=1)


def test_report(pool_run: Path) -> None:
    path = write_report(pool_run)
    text = path.read_text()
    rows = CampaignStore(pool_run).rows()
    k = sum(r["passed"] for r in rows)
    lo, hi = wilson_interval(k, len(rows))
    assert f"{lo:.4g}" in text and f"{hi:.4g}" in text
    assert text.count("data:image/png;base64,") >= 4  # rates, histograms, heat map, trajectory
    assert "Spearman" in text and "Worst runs" in text


def test_wilson_against_statsmodels() -> None:
    from statsmodels.stats.proportion import proportion_confint

    for k, n in ((0, 10), (3, 10), (10, 10), (481, 1000), (1, 1)):
        lo, hi = proportion_confint(k, n, alpha=0.05, method="wilson")
        np.testing.assert_allclose(wilson_interval(k, n), (lo, hi), rtol=1e-12, atol=1e-15)


def test_spearman_against_ranks_by_hand() -> None:
    rng = np.random.default_rng(0)
    x = rng.random(30)
    y = x**3 + 0.1 * rng.random(30)  # monotone in x with noise
    z = rng.random(30)
    cols = {"param.x": x.tolist(), "metric.y": y.tolist(), "metric.z": z.tolist()}
    got = sensitivity(cols, ["param.x"], ["metric.y", "metric.z"])

    def ranks(a: np.ndarray) -> np.ndarray:
        r = np.empty(a.size)
        r[np.argsort(a)] = np.arange(a.size)
        return r

    for o, v in (("metric.y", y), ("metric.z", z)):
        want = np.corrcoef(ranks(x), ranks(v))[0, 1]
        assert got["param.x", o] == pytest.approx(want, abs=1e-12)


def test_all_logs_on_request(campaign_file: Path, voyager_library: Path, tmp_path: Path) -> None:
    from gnc.rt.runlog import RunLog

    spec = dataclasses.replace(CampaignSpec.from_toml(campaign_file), samples=2)
    run_campaign(spec, tmp_path, jobs=1, logs="all", library=voyager_library)
    for row in CampaignStore(tmp_path).rows():
        log = RunLog.load(CampaignStore(tmp_path).log_path(row["run_id"]))
        assert float(log["t"][-1]) == row["sim_s"]
        assert log.meta["scenario"]["seed"] == row["seed"]


@pytest.mark.slow
def test_whole_run_executor_gives_the_harness_rows(
    campaign_file: Path, pool_run: Path, voyager_library: Path, tmp_path: Path
) -> None:
    """The compiled whole run (gnc.sim.batch), selected by the campaign's executor, gives the
    rows of the Python harness (builds the whole-run library: slow)."""
    spec = dataclasses.replace(CampaignSpec.from_toml(campaign_file), executor="whole")
    run_campaign(spec, tmp_path, jobs=1, library=voyager_library)
    whole = {r["run_id"]: r for r in CampaignStore(tmp_path).rows()}
    for r in CampaignStore(pool_run).rows():
        w = whole[r["run_id"]]
        assert (w["executor"], r["executor"]) == ("whole", "harness")
        for key, v in r.items():
            if key.startswith(("metric.", "rob.", "pass.")):
                assert w[key] == pytest.approx(v, rel=1e-9, abs=1e-12), key
