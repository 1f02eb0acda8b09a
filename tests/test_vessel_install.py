"""A vessel install runs the HIL 4-corner test against a library built by the full install.

The repository is built into a wheel (``pip wheel --no-deps``), installed with only its
``vessel`` extra into a fresh virtual environment (no system site packages: NumPy and smbus2
from the package index, no CasADi, SciPy, cvxpy or matplotlib), and both processes of the
hardware-in-the-loop run (``gnc hardware virtual-vessel`` and ``gnc hardware run``) are that
environment's ``gnc``, on a library written by ``gnc codegen`` of the full install, as a
workstation would build it for the Pi.
"""

from __future__ import annotations

import glob
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from test_hardware_hil import check_four_corner_hil

ROOT = Path(__file__).resolve().parents[1]
#: Packages a vessel install must not have (the ``design`` extra's heavy ones).
ABSENT = ("casadi", "cvxpy", "matplotlib", "scipy", "control", "clarabel", "tqdm")
#: Not part of the source distribution: environments, caches, build output.
_NOT_SOURCE = shutil.ignore_patterns(
    ".venv", ".git", "build", "out", "__pycache__", "*.egg-info", ".pytest_cache",
    ".ruff_cache", ".gnc_cache", "*.so", "*.o", "*.pyc",
)  # fmt: skip


def _run(argv: list[str], **kwargs) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    proc = subprocess.run(
        argv, capture_output=True, text=True, timeout=600, check=False,
        env={**env, "OPENBLAS_NUM_THREADS": "1"}, **kwargs,
    )  # fmt: skip
    assert proc.returncode == 0, f"{argv}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


def _python_310() -> str | None:
    """A Python 3.10 interpreter (the oldest the package supports), if the machine has one."""
    pyenv = sorted(glob.glob(str(Path.home() / ".pyenv/versions/3.10*/bin/python3.10")))
    check = "import sys; assert sys.version_info[:2] == (3, 10)"
    for candidate in (shutil.which("python3.10"), *pyenv):
        ok = candidate and subprocess.run([candidate, "-c", check], capture_output=True)
        if ok and ok.returncode == 0:
            return candidate
    return None


@pytest.fixture(scope="module")
def wheel(tmp_path_factory) -> Path:
    """A wheel of the repository's working tree (``pip wheel --no-deps``), built from a copy
    in ``source/`` beside it."""
    tmp = tmp_path_factory.mktemp("wheel")
    source = tmp / "source"
    shutil.copytree(ROOT, source, ignore=_NOT_SOURCE)
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w", str(tmp), str(source)])
    (built,) = tmp.glob("basin_gnc-*.whl")
    return built


@pytest.fixture(scope="module", params=["current", "3.10"], ids=lambda v: f"python-{v}")
def vessel_python(request, wheel, tmp_path_factory) -> Path:
    """The interpreter of a fresh venv holding ``basin-gnc[vessel]`` from the wheel: on this
    interpreter's Python, and on 3.10 (tomli instead of tomllib) where the machine has it."""
    base = sys.executable if request.param == "current" else _python_310()
    if base is None:
        pytest.skip("no Python 3.10 interpreter on this machine")
    venv = tmp_path_factory.mktemp("vessel_install") / "venv"
    _run([base, "-m", "venv", "--without-pip", str(venv)])
    python = venv / "bin" / "python"
    # this environment's pip installs into the fresh one (which has no pip of its own)
    pip = [sys.executable, "-m", "pip", "--python", str(python)]
    _run([*pip, "install", "-q", f"{wheel}[vessel]"])
    return python


def test_the_vessel_install_has_numpy_and_not_the_design_side(vessel_python, tmp_path):
    code = (
        "import importlib.util as u, json, sys, gnc, numpy, smbus2; "
        f"print(json.dumps([[m for m in {ABSENT!r} if u.find_spec(m)], gnc.__file__, "
        "sys.prefix != sys.base_prefix]))"
    )
    absent_found, gnc_file, in_venv = json.loads(
        _run([str(vessel_python), "-c", code], cwd=tmp_path).stdout
    )
    assert absent_found == []
    assert in_venv and Path(gnc_file).is_relative_to(vessel_python.parents[1])  # not the repo
    out = _run([str(vessel_python), "-m", "gnc", "vessels"], cwd=tmp_path).stdout
    assert "voyager" in out


def test_every_vessel_side_module_imports_in_the_install(wheel, vessel_python, tmp_path):
    """The blocker test of tests/test_vessel_imports.py on a real install: every module of
    the wheel's source tree outside `DESIGN_SIDE` is in the wheel and imports (on each
    Python)."""
    from test_vessel_imports import _IMPORT_ALL, ENTRY_POINTS, _design_side, _walk

    source = wheel.parent / "source" / "gnc"  # the tree the wheel was built from
    names = [m for m in ["gnc", *_walk(source, "gnc")] if not _design_side(m)]
    names = [m for m in names if m not in ENTRY_POINTS and m != "gnc.hardware.dds"]
    out = _run([str(vessel_python), "-c", _IMPORT_ALL, json.dumps(names)], cwd=tmp_path).stdout
    failed = {m: e for m, e in json.loads(out.splitlines()[-1]).items() if e}
    assert not failed, failed


def test_the_vessel_install_runs_the_loop_on_a_compiled_bundle(
    vessel_python, voyager_library, tmp_path
):
    """The faster variant of the HIL check below: ``gnc hardware run`` of the vessel install
    loads the full install's library and ticks the compiled stack (no poses arrive: the loop
    runs its ticks on the stepped clock, unarmed)."""
    args = ["hardware", "run", "--vessel", "voyager", "--bundle", str(voyager_library),
            "--clock", "stepped", "--duration", "0.2", "--set", "loop.pose_wait_s=0.01",
            "--set", 'actuators.sink="udp"', "--log", str(tmp_path / "log")]  # fmt: skip
    out = _run([str(vessel_python.with_name("gnc")), *args], cwd=tmp_path).stdout
    assert "ticks 10," in out, out
    assert (tmp_path / "log").is_dir()


@pytest.mark.slow
def test_four_corner_hil_on_the_vessel_install(vessel_python, tmp_path):
    """The issue's check: the 4-corner HIL run passes (the pass criterion of
    `test_hardware_hil.check_four_corner_hil`) with both loop processes on the vessel
    install and the library from ``gnc codegen`` of the full install (about 60 s with the
    library build; the default run keeps the install check above and
    tests/test_vessel_imports.py)."""
    library = tmp_path / "pi"
    _run([sys.executable, "-m", "gnc", "codegen", "--vessel", "voyager", "--out", str(library)])
    merged = check_four_corner_hil(tmp_path, str(library), python=str(vessel_python))
    assert merged.meta["vessel"] == "voyager"
