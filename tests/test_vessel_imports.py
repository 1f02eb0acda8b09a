"""The vessel side imports without the design extra (CasADi, SciPy, python-control, cvxpy,
clarabel, matplotlib, tqdm), as on a Raspberry Pi with ``pip install 'basin-gnc[vessel]'``.

Every module of the package is found by walking the source tree (a new module is covered the
day it is written) and imported in a subprocess whose ``sys.meta_path`` refuses the design
packages as if they were not installed. The modules that belong to the build side are listed
in `DESIGN_SIDE`, each with the reason; an entry that imports cleanly is an error too, so the
list cannot grow stale. The ``gnc`` command is run the same way: the vessel commands work, a
design command says in one line which extra it needs.
"""

from __future__ import annotations

import importlib.util
import json
import math
import os
import pkgutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import gnc
from gnc.cli import DESIGN_MODULES

ROOT = Path(gnc.__file__).resolve().parent

#: Modules and packages of the build side (CasADi builders and design tools); a package entry
#: covers its submodules. Everything else under ``gnc`` must import without the design extra.
DESIGN_SIDE = {
    # the symbolic model, its integrators, Jacobians and the parametric plant (CasADi);
    # the wave spectra fit (SciPy)
    "gnc.models.integrators": "CasADi RK4 and Jacobians",
    "gnc.models.vessel": "the symbolic vessel model",
    "gnc.models.parametric": "the symbolic parametric hull",
    "gnc.models.waves": "SciPy least squares",
    # the allocators' CasADi builders (the NumPy layout, outputs and config are vessel-side)
    "gnc.allocation._core": "CasADi allocation core",
    "gnc.allocation._cone": "CasADi cone constraints",
    "gnc.allocation._halfplanes": "CasADi half-planes",
    "gnc.allocation.pinv": "CasADi pseudo-inverse builder",
    "gnc.allocation.qp": "CasADi QP builder",
    "gnc.allocation.dynamic": "CasADi CLF/CBF builder",
    # the observers' CasADi builders (the NumPy noise files and filters are vessel-side)
    "gnc.observers.ekf": "the EKF with generated Jacobians (CasADi)",
    "gnc.observers.passive": "the nonlinear passive observer (CasADi)",
    "gnc.observers.factory": "observer builders (CasADi)",
    "gnc.observers.consistency": "EKF consistency checks on CasADi functions",
    # whole build-side packages: generated functions, design, code generation
    "gnc.control": "CasADi controllers (reference filter, PID, PI-RFF, LOS, mux)",
    "gnc.design": "python-control / SciPy gain design",
    "gnc.codegen": "CasADi code generation and the gcc build",
    "gnc.bundles": "the vessel bundle (CasADi functions)",
    "gnc.tick": "the symbolic fused control tick",
    "gnc.tick_mpc": "the symbolic MPC tick (CasADi)",
    "gnc.mpc.ocp": "the symbolic MPC problem (CasADi, SciPy DARE)",
    "gnc.mpc.ipm": "the symbolic Riccati interior-point QP (CasADi)",
    "gnc.mpc.solver": "the MPC solver chain (CasADi)",
    "gnc.mpc.limits": "the attainable tau box (SciPy LP)",
    "gnc.mpc.dompc": "the OCP in do-mpc (CasADi; the tests' peer)",
    "gnc.mpc.disturbance": "the MPC tick's symbolic disturbance estimate (CasADi)",
    "gnc.plant": "the symbolic basin plant",
    "gnc.plant_hifi": "the symbolic hifi plant (wave loads, fluid memory)",
    "gnc.hifi_period": "the symbolic hifi simulation period (CasADi)",
    "gnc.whole_run": "the symbolic whole-run fold and goal sequencer (CasADi)",
    "gnc.whole_run_mission": "the symbolic mission sequencer of whole runs (CasADi)",
    "gnc.hydro.fluid_memory": "SciPy fit of the fluid-memory state-space model",
    "gnc.hydro.kernel_fit": "SciPy least-squares fit of one retardation kernel",
    "gnc.symbolic": "CasADi helpers (ssa, Rz)",
    # design commands: listed by the CLI with a placeholder that names the extra
    "gnc.cli.codegen": "gnc codegen builds libraries (CasADi)",
    "gnc.cli.design": "gnc design (python-control)",
}

#: Modules that run a program when imported (tested as commands below, not imported).
ENTRY_POINTS = {"gnc.__main__", "gnc.cli.__main__"}

#: ``sitecustomize`` of every blocked interpreter: the design packages look uninstalled.
BLOCKER = f"""
import sys

_BLOCKED = frozenset({sorted(DESIGN_MODULES)!r})


class _DesignExtraAbsent:
    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] in _BLOCKED:
            raise ModuleNotFoundError(f"No module named {{name!r}}", name=name)
        return None


sys.meta_path.insert(0, _DesignExtraAbsent())
"""

#: Run in the blocked interpreter: import each module, report the failures as JSON.
_IMPORT_ALL = """
import importlib, json, sys, traceback

out = {}
for name in json.loads(sys.argv[1]):
    try:
        importlib.import_module(name)
        out[name] = None
    except Exception as exc:
        frames = traceback.extract_tb(exc.__traceback__)
        where = [f"{f.filename.rsplit('/gnc/', 1)[-1]}:{f.lineno}" for f in frames[-3:]]
        out[name] = f"{type(exc).__name__}: {exc} (at {' <- '.join(where)})"
print(json.dumps(out))
"""


def _walk(directory: Path, prefix: str) -> list[str]:
    """Every module and package below ``directory``, from the files (nothing is imported);
    a folder of modules without ``__init__.py`` is a namespace package and walked too."""
    names = []
    for info in pkgutil.iter_modules([str(directory)]):
        names.append(f"{prefix}.{info.name}")
        if info.ispkg:
            names += _walk(directory / info.name, f"{prefix}.{info.name}")
    for sub in sorted(directory.iterdir()):
        if sub.is_dir() and sub.name.isidentifier() and not (sub / "__init__.py").exists():
            if any(sub.glob("*.py")):
                names += [f"{prefix}.{sub.name}", *_walk(sub, f"{prefix}.{sub.name}")]
    return names


def _design_side(name: str) -> bool:
    return any(name == d or name.startswith(d + ".") for d in DESIGN_SIDE)


@pytest.fixture(scope="module")
def blocked_env(tmp_path_factory) -> dict[str, str]:
    """Environment of a subprocess without the design extra (``sitecustomize`` blocker)."""
    site = tmp_path_factory.mktemp("no_design_extra")
    (site / "sitecustomize.py").write_text(BLOCKER, encoding="utf-8")
    path = os.pathsep.join(p for p in (str(site), os.environ.get("PYTHONPATH", "")) if p)
    return dict(os.environ, PYTHONPATH=path, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")


def _import_in(env: dict[str, str], names: list[str]) -> dict[str, str | None]:
    proc = subprocess.run(
        [sys.executable, "-c", _IMPORT_ALL, json.dumps(names)],
        env=env, capture_output=True, text=True, timeout=300, check=False,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.splitlines()[-1])


def test_the_blocker_blocks(blocked_env):
    """The check can fail: under the blocker the design packages do not import (and the
    sitecustomize is the one that is loaded)."""
    got = _import_in(blocked_env, ["casadi", "scipy.signal", "matplotlib.pyplot", "gnc.tick"])
    assert all(got[n] and "ModuleNotFoundError" in got[n] for n in got), got


def test_every_vessel_side_module_imports_without_the_design_extra(blocked_env):
    modules = ["gnc", *_walk(ROOT, "gnc")]
    vessel = [m for m in modules if not _design_side(m) and m not in ENTRY_POINTS]
    # (an entry naming no module is harmless; a misspelt one leaves its module walked above)
    design = [m for m in DESIGN_SIDE if m in modules]
    assert len(vessel) > 50 and "gnc.rt.runtime" in vessel and "gnc.sim.loop" in vessel
    dds = "gnc.hardware.dds"
    with_dds = importlib.util.find_spec("cyclonedds") is not None
    if not with_dds:  # the optional DDS bridge: a one-line DependencyError, checked below
        vessel.remove(dds)
    # the vessel side first, so that a failing design module cannot leave a half import behind
    got = _import_in(blocked_env, [*vessel, *design])
    failed = {m: got[m] for m in vessel if got[m] is not None}
    assert not failed, "vessel-side modules that need the design extra:\n" + "\n".join(
        f"  {m}: {e}" for m, e in failed.items()
    )
    clean = [m for m in design if got[m] is None]
    assert not clean, f"these import without the design extra; drop them from DESIGN_SIDE: {clean}"
    if not with_dds:
        err = _import_in(blocked_env, [dds])[dds]
        assert err.startswith("DependencyError") and "cyclonedds" in err, err


def _gnc(env: dict[str, str], *args: str, module: str = "gnc") -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        env=env, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip


@pytest.mark.parametrize(
    "args",
    [
        ["--help"],
        ["vessels"],
        ["vessels", "saucer"],
        ["hardware", "run", "--help"],
        ["hardware", "virtual-vessel", "--help"],
        ["hardware", "command", "--help"],
    ],
    ids=" ".join,
)
def test_vessel_commands_run_without_the_design_extra(blocked_env, args):
    proc = _gnc(blocked_env, *args)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "Traceback" not in proc.stderr
    if args == ["vessels", "saucer"]:  # the NumPy matrices; C_RB(nu) needs the symbolic model
        assert "M_RB =" in proc.stdout and "pip install 'basin-gnc[design]'" in proc.stdout


@pytest.mark.parametrize(
    "args",
    [
        ["codegen", "--vessel", "voyager", "--target", "aarch64", "--out", "out/pi"],
        ["codegen", "--help"],
        ["design", "dp", "--vessel", "voyager"],
        ["verify", "four-corner", "--vessel", "voyager"],
        "simulate --vessel voyager --tau 1,0,0 --duration 1 --dt 0.1 --out run.csv".split(),
    ],
    ids=lambda a: " ".join(a[:2]),
)
def test_design_commands_name_the_extra_in_one_line(blocked_env, args, tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "gnc", *args],
        env=blocked_env, cwd=tmp_path, capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith(f"gnc: error: 'gnc {args[0]}' needs ")
    assert lines[0].endswith("pip install 'basin-gnc[design]'")
    assert not list(tmp_path.iterdir())  # nothing was written


def test_the_help_lists_the_design_commands_with_their_extra(blocked_env):
    proc = _gnc(blocked_env, "--help")
    assert proc.returncode == 0
    for command in ("codegen", "design", "hardware", "vessels"):
        assert command in proc.stdout
    assert "needs the design extra" in proc.stdout


def test_python_dash_m_gnc_is_the_gnc_command(blocked_env):
    """``python -m gnc`` and ``python -m gnc.cli`` run the same command line."""
    a, b = _gnc(blocked_env, "vessels"), _gnc(blocked_env, "vessels", module="gnc.cli")
    assert a.returncode == b.returncode == 0 and a.stdout == b.stdout
    assert "voyager" in a.stdout


def test_an_unknown_argument_is_still_refused(blocked_env):
    proc = _gnc(blocked_env, "vessels", "--bogus")
    assert proc.returncode == 2 and "unrecognized arguments: --bogus" in proc.stderr


def test_the_numpy_gauss_markov_recursion_is_scipys_lfilter():
    """`gnc.sim.loop.first_order_recursion` replaced ``scipy.signal.lfilter`` on the vessel
    side: the same numbers, bit for bit (SciPy is the independent reference here)."""
    from scipy.signal import lfilter

    from gnc.sim.loop import first_order_recursion

    rng = np.random.default_rng(7)
    u = rng.standard_normal((5000, 3))
    for phi in (0.0, 0.5, math.exp(-0.01 / 5.0), -0.9):
        expected = lfilter([1.0], [1.0, -phi], u, axis=0)
        assert np.array_equal(first_order_recursion(u, phi), expected), phi


#: The public names of the lazy packages that are submodules; every other name is an object.
_SUBMODULE_NAMES = {
    "gnc.models": {"fleet", "waves"},
    "gnc.allocation": set(),
    "gnc.observers": set(),
}


@pytest.mark.parametrize("package", sorted(_SUBMODULE_NAMES))
def test_the_lazy_packages_keep_their_public_names(package):
    """Every name of ``__all__`` resolves (loaded on first use) to what it named before the
    packages became lazy, also after every submodule was imported on its own (importing
    ``gnc.models.shoebox`` sets the package attribute ``shoebox`` to the module: the
    function must win)."""
    import importlib
    import types

    pkg = importlib.import_module(package)
    for info in pkgutil.iter_modules(pkg.__path__):
        importlib.import_module(f"{package}.{info.name}")
    for name in pkg.__all__:
        value = getattr(pkg, name)
        is_module = isinstance(value, types.ModuleType)
        assert is_module == (name in _SUBMODULE_NAMES[package]), name
        if not is_module:
            assert getattr(value, "__module__", package).startswith(package), name
    with pytest.raises(AttributeError, match="no attribute 'nonexistent'"):
        _ = pkg.nonexistent


def test_the_blocked_modules_are_the_design_extra_of_pyproject():
    """`gnc.cli.DESIGN_MODULES` (what the CLI names and this test blocks) is the ``design``
    extra of pyproject.toml (each of its distributions imports under its own name)."""
    import re

    import tomllib

    project = tomllib.loads((ROOT.parent / "pyproject.toml").read_text(encoding="utf-8"))
    extra = project["project"]["optional-dependencies"]["design"]
    names = {re.match(r"[A-Za-z0-9_.-]+", req).group(0).lower() for req in extra}
    assert names == set(DESIGN_MODULES)
    base = {
        re.match(r"[A-Za-z0-9_.-]+", req).group(0).lower()
        for req in project["project"]["dependencies"]
    }
    assert not base & set(DESIGN_MODULES)
