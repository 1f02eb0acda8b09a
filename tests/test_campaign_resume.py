"""A campaign killed with kill -9 and started again loses no finished run and runs none twice
(gnc.campaign.store journal, gnc.campaign.runner.run_campaign)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gnc.campaign.runner import run_campaign
from gnc.campaign.spec import CampaignSpec
from gnc.campaign.store import CampaignStore

ROOT = Path(__file__).resolve().parents[1]
BASE = ROOT / "examples" / "campaigns" / "one_side_basin.toml"
N = 12

CAMPAIGN = f"""
name = "resume"
scenario = "{BASE}"
method = "random"
samples = {N}
seed = 5

[fixed]
max_duration_s = 20.0

[parameters]
"plant.hull.mass_scale" = {{ distribution = "uniform", low = 0.8, high = 1.2 }}

[[requirements]]
name = "tracking"
formula = "always(pos_err_ref < 0.25)"
"""

CHILD = """
import sys
from gnc.campaign.runner import run_campaign
from gnc.campaign.spec import CampaignSpec
run_campaign(CampaignSpec.from_toml(sys.argv[1]), sys.argv[2], jobs=1, logs="none",
             library=sys.argv[3])
"""


def _complete_lines(path: Path) -> list[dict]:
    if not path.exists():
        return []
    out = []
    for raw in path.read_bytes().split(b"\n")[:-1]:
        try:
            out.append(json.loads(raw))
        except ValueError:
            pass
    return out


def test_kill_9_then_resume(tmp_path: Path, voyager_library: Path) -> None:
    spec_file = tmp_path / "resume.toml"
    spec_file.write_text(CAMPAIGN)
    out = tmp_path / "out"
    journal = out / "journal.jsonl"
    err = tmp_path / "stderr.txt"
    with open(err, "wb") as fh:
        child = subprocess.Popen(
            [sys.executable, "-c", CHILD, str(spec_file), str(out), str(voyager_library)],
            env={**os.environ, "OPENBLAS_NUM_THREADS": "1"},
            start_new_session=True,
            stderr=fh,
        )
    try:
        deadline = time.monotonic() + 240.0
        while len(_complete_lines(journal)) < 3:
            if child.poll() is not None:
                pytest.fail(f"the campaign ended before the kill: {err.read_text()[-800:]}")
            if time.monotonic() > deadline:
                pytest.fail("no three runs finished within 240 s")
            time.sleep(0.005)
        os.kill(child.pid, signal.SIGKILL)
        child.wait(timeout=30)
    finally:
        if child.poll() is None:
            os.killpg(child.pid, signal.SIGKILL)
            child.wait(timeout=30)
    assert child.returncode == -signal.SIGKILL
    before = _complete_lines(journal)
    assert 3 <= len(before) < N, "the kill must land mid-campaign"
    assert not (out / "results.parquet").exists()  # the session never reached its end

    summary = run_campaign(
        CampaignSpec.from_toml(spec_file), out, jobs=1, logs="none", library=voyager_library
    )
    after = _complete_lines(journal)
    ids = [r["run_id"] for r in after]
    assert sorted(ids) == list(range(N))  # none lost, none twice
    assert summary.n_new == N - len(before) and summary.n_runs == N
    assert after[: len(before)] == before  # finished rows untouched
    import pyarrow.parquet as pq

    assert sorted(pq.read_table(out / "results.parquet").column("run_id").to_pylist()) == list(
        range(N)
    )


def test_a_line_cut_short_is_a_run_not_finished(tmp_path: Path) -> None:
    store = CampaignStore(tmp_path)
    store.open({"name": "x"}, "f" * 64)
    store.append({"run_id": 0, "passed": True})
    with open(store.journal, "ab") as fh:
        fh.write(b'{"run_id": 1, "pas')  # a kill during the write of run 1
    assert store.done() == {0}
    store.append({"run_id": 1, "passed": False})
    assert [r["run_id"] for r in store.rows()] == [0, 1]
    assert store.rows()[1]["passed"] is False
