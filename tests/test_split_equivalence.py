"""The run-time split (issue 17) changed no number: the sim harness and the hardware loop
give the same logs as the last commit before it.

Oracle: the code of commit ``PRE_SPLIT`` (checked out into a temporary git worktree and
imported through ``PYTHONPATH``), run on the same seeded scenarios by
``scripts/split_equivalence.py``. Timing channels (wall clock) are left out.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PRE_SPLIT = "0672846"  # last commit with top-level sim/ and hardware/ packages
SCRIPT = ROOT / "scripts" / "split_equivalence.py"


@pytest.mark.slow
def test_logs_equal_the_pre_split_code(tmp_path):
    old = tmp_path / "old"
    git = ["git", "-C", str(ROOT)]
    subprocess.run([*git, "worktree", "add", "--detach", str(old), PRE_SPLIT], check=True)
    try:
        env = {**os.environ, "PYTHONPATH": str(old), "OPENBLAS_NUM_THREADS": "1"}
        subprocess.run(
            [sys.executable, str(SCRIPT), "run", str(tmp_path / "a")], cwd=old, env=env, check=True
        )
        env.pop("PYTHONPATH")
        subprocess.run(
            [sys.executable, str(SCRIPT), "run", str(tmp_path / "b")], cwd=ROOT, env=env, check=True
        )
        out = subprocess.run(
            [sys.executable, str(SCRIPT), "compare", str(tmp_path / "a"), str(tmp_path / "b")],
            capture_output=True,
            text=True,
        )
    finally:
        subprocess.run([*git, "worktree", "remove", "--force", str(old)], check=False)
    print(out.stdout)
    assert out.returncode == 0, out.stdout + out.stderr
    assert out.stdout.count("largest difference 0\n") == 5, out.stdout
