"""Every shell command of the README runs as written (in a scratch folder, on this install).

The commands are read from the README's ``sh`` blocks, so a new example is tested the day it
is written. ``make test`` (this suite itself) and ``make bench`` (timings: `make bench`
is its own command, not a test) are the two left out; ``make run`` runs with its output
folder in the scratch folder.
"""

from __future__ import annotations

import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
NOT_RUN = {"make test", "make bench"}


def _commands(readme: Path) -> list[str]:
    text = readme.read_text(encoding="utf-8")
    cmds = []
    for block in re.findall(r"```sh\n(.*?)```", text, re.S):
        joined = block.replace("\\\n", " ")
        for line in joined.splitlines():
            line = line.split("#", 1)[0].strip()
            if line and line not in NOT_RUN:
                cmds.append(" ".join(line.split()))
    return cmds


README_COMMANDS = _commands(ROOT / "README.md")


def test_the_readme_has_its_two_set_up_commands_and_examples():
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    assert "make run" in text and "make test" in text
    assert len(README_COMMANDS) >= 10, README_COMMANDS


@pytest.fixture(scope="module")
def scratch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One fresh folder for all the commands, run in README order (a command may use a file an
    earlier one wrote, e.g. the gains file of ``gnc design``)."""
    path = tmp_path_factory.mktemp("readme")
    (path / "examples").symlink_to(ROOT / "examples")
    return path


@pytest.mark.parametrize("command", README_COMMANDS)
def test_readme_command_runs_as_written(command: str, scratch: Path):
    tmp_path = scratch
    argv = shlex.split(command)
    if argv[0] == "make":
        argv = ["make", "-C", str(ROOT), *argv[1:], f"OUT={tmp_path / 'out'}"]
    elif argv[0].startswith(".venv/bin/"):
        argv[0] = str(BIN / Path(argv[0]).name)
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    proc = subprocess.run(
        argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900, check=False
    )
    assert proc.returncode == 0, f"{command}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    assert "Traceback" not in proc.stderr, proc.stderr[-3000:]
