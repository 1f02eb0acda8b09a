"""The run-time split (issue 17) changed no number: the sim harness and the hardware loop
give the same logs as the last commit before it.

Oracle: the code of commit ``PRE_SPLIT`` (checked out into a temporary git worktree and
imported through ``PYTHONPATH``), run on the same seeded scenarios by
``scripts/split_equivalence.py``. Timing channels (wall clock) are left out.

The passive-observer run is held against ``PASSIVE_MODEL`` instead, the commit where the
passive observer took the model's full dynamics (a deliberate change of its numbers,
`gnc.observers.passive`). The commit before it, 99a41e4 (the split complete), was checked
equal to ``PRE_SPLIT`` on all five runs (0 difference); so every run is covered from the
split to today. Since ``PASSIVE_CALM`` (the wave model follows the scenario's sea, none in
calm water: another deliberate change of the passive numbers) that run is held against it,
and the path lap against ``LOS_RATE_LIMIT`` (the LOS yaw-rate reference rate limited).
Since ``DYNAMIC_SSN`` (the dynamic allocator solves its per-step QP by a semismooth Newton
method on the primal residual instead of the dual Newton: answers nearer the QP's optimum,
so new numbers in every run, each of which allocates with it) every run is held against it,
and since ``ALLOC_WEIGHTS_START`` (its yaw-moment error weighed by the thrusters' moment arm,
its Newton started at the projected unconstrained optimum: new numbers again) against that.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PRE_SPLIT = "0672846"  # last commit with top-level sim/ and hardware/ packages
PASSIVE_MODEL = "f61ec72"  # the passive observer on the model's dynamics (new numbers)
PASSIVE_CALM = "1e03333"  # its wave model off in calm water (omega_wave = 0; new numbers)
LOS_RATE_LIMIT = "540d64d"  # the LOS r_d rate limited (new numbers of the path lap)
DYNAMIC_SSN = "a927fc3"  # the dynamic allocator's primal semismooth Newton (new numbers)
#: the dynamic allocator's moment-arm load-error weights (092a5de), its cheaper Newton solve,
#: angle wrapping without libm and its start at the projected unconstrained optimum (the last
#: of these commits; new numbers, as were 092a5de's)
ALLOC_WEIGHTS_START = "9f44b46"
#: reference commit per run of the script (the others: PRE_SPLIT)
#: (before DYNAMIC_SSN: four_corner_passive at PASSIVE_CALM, path_lap at LOS_RATE_LIMIT;
#: from DYNAMIC_SSN to ALLOC_WEIGHTS_START all five at DYNAMIC_SSN)
REFERENCE = dict.fromkeys(
    ("four_corner_ekf", "four_corner_basin", "four_corner_passive", "path_lap", "hardware_loop"),
    ALLOC_WEIGHTS_START,
)
SCRIPT = ROOT / "scripts" / "split_equivalence.py"


def _run_at(commit: str, out: Path, tmp: Path, *only: str) -> None:
    """Run the script with the code of ``commit`` (a temporary worktree) into ``out``."""
    tree = tmp / f"tree_{commit}"
    git = ["git", "-C", str(ROOT)]
    subprocess.run([*git, "worktree", "add", "--detach", str(tree), commit], check=True)
    try:
        env = {**os.environ, "PYTHONPATH": str(tree), "OPENBLAS_NUM_THREADS": "1"}
        cmd = [sys.executable, str(SCRIPT), "run", str(out), *only]
        subprocess.run(cmd, cwd=tree, env=env, check=True)
    finally:
        subprocess.run([*git, "worktree", "remove", "--force", str(tree)], check=False)


@pytest.mark.slow
def test_logs_equal_the_pre_split_code(tmp_path):
    old, new = tmp_path / "old", tmp_path / "new"
    _run_at(PRE_SPLIT, old, tmp_path)
    for name, commit in REFERENCE.items():  # these runs against their own reference
        _run_at(commit, tmp_path / commit, tmp_path, name)
        (tmp_path / commit / f"{name}.npz").replace(old / f"{name}.npz")
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    subprocess.run([sys.executable, str(SCRIPT), "run", str(new)], cwd=ROOT, env=env, check=True)
    out = subprocess.run(
        [sys.executable, str(SCRIPT), "compare", str(old), str(new)],
        capture_output=True,
        text=True,
    )
    print(out.stdout)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.count("largest difference 0\n") == 5, out.stdout
