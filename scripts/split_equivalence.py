"""Run fixed, seeded closed loops and save every logged channel, for a before/after comparison.

Used to check that a restructuring of the run-time side changes no number: run it with the
code of two commits (``PYTHONPATH`` pointing at a worktree of the old commit) into two
folders, then ``--compare A B``. The runs: the sim harness on four scenarios (ideal EKF,
basin plant, passive observer, an LOS path mission) and the hardware loop (stepped clock,
scripted poses, the real control stack on the compiled library). It imports either layout
(``sim``/``hardware`` top-level before the split, ``gnc.sim``/``gnc.hardware`` after).

    python scripts/split_equivalence.py run OUT_DIR [RUN ...]   (default: every run)
    python scripts/split_equivalence.py compare OLD_DIR NEW_DIR
"""

from __future__ import annotations

import importlib
import subprocess
import sys
from pathlib import Path

import numpy as np

SIM_RUNS = {
    "four_corner_ekf": ["four-corner", "--vessel", "voyager", "--observer", "ekf"],
    "four_corner_basin": ["four-corner", "--vessel", "voyager", "--plant", "basin"],
    "four_corner_passive": ["four-corner", "--vessel", "drillship", "--observer", "passive"],
    "path_lap": ["scenario", "examples/scenarios/path_lap.toml"],
}

TIMING = {"compute_s"}  # wall-clock measurements: differ from run to run by nature


def _old_layout() -> bool:
    """True for the code before the split (``gnc/runtime.py`` beside ``gnc/__init__.py``).

    Decided from the imported ``gnc``'s own folder, never by trying an import: an editable
    install's finder would serve a missing ``gnc.rt`` of an old tree from the new one.
    """
    import gnc

    return (Path(gnc.__file__).parent / "runtime.py").exists()


def _module(new: str, old: str):
    return importlib.import_module(old if _old_layout() else new)


def _hardware_loop_log(out: Path) -> None:
    runtime = _module("gnc.rt.runtime", "gnc.runtime")
    stack_mod = _module("gnc.rt.stack", "gnc.stack")
    verify = _module("gnc.sim.verify", "sim.verify")
    hw_loop = _module("gnc.hardware.loop", "hardware.loop")
    hw_cfg = _module("gnc.hardware.config", "hardware.config")
    hw_fake = _module("gnc.hardware.fake", "hardware.fake")
    hw_act = _module("gnc.hardware.actuators", "hardware.actuators")
    hw_clock = _module("gnc.hardware.clock", "hardware.clock")
    hw_if = _module("gnc.hardware.interfaces", "hardware.interfaces")
    adapter = _module("gnc.hardware.gnc_stack", "hardware.gnc_stack")
    fleet = importlib.import_module("gnc.models.fleet")

    lib = verify.build_vessel_library("voyager", plant_dt=0.01, control_dt=0.02)
    rt = runtime.load(lib)
    cfg = hw_cfg.load_config(hw_cfg.default_config_path("voyager"))
    cal = hw_cfg.build_calibration(cfg, cfg.thruster_specs(fleet.load("voyager").thrusters))
    t = np.arange(500) * 0.02
    script = [np.array([0.3 * np.sin(0.2 * s), 0.1 * s / 10, 0.2 * np.cos(0.1 * s)]) for s in t]
    loop = hw_loop.HardwareLoop(
        stack=adapter.GncStackAdapter(stack_mod.ControlStack(rt, observer="ekf")),
        calibration=cal,
        pose_source=hw_fake.ScriptedPoseSource(script),
        actuator_sink=hw_act.RecordingSink(cal.n_channels),
        config=hw_loop.LoopConfig(rate_hz=50.0, stale_pose_s=0.03, arm_on_start=True),
        command_source=hw_fake.ScriptedCommandSource({}),
        clock=hw_clock.SteppedClock(),
        log_path=out / "hardware_loop",
        initial_command=hw_if.Command(mode="dp", eta_ref=np.array([1.0, 0.5, 0.3])),
    )
    loop.run(n_ticks=len(script))
    runlog = _module("gnc.rt.runlog", "gnc.runlog")
    lg = runlog.RunLog.load(out / "hardware_loop")
    np.savez(out / "hardware_loop.npz", **{k: np.asarray(v) for k, v in lg.data.items()})


def run(out: Path, only: tuple[str, ...] = ()) -> None:
    """Write one ``.npz`` per run into ``out`` (the runs named in ``only``, default all)."""
    out.mkdir(parents=True, exist_ok=True)
    for name, args in SIM_RUNS.items():
        if only and name not in only:
            continue
        cmd = [sys.executable, "-m", "gnc.cli", "verify", *args, "--out", str(out / f"{name}.npz")]
        subprocess.run(cmd, check=True, capture_output=True)
    if not only or "hardware_loop" in only:
        _hardware_loop_log(out)


def compare(old: Path, new: Path) -> int:
    """Print the largest difference per run and channel; return the number of differing runs."""
    bad = 0
    for f in sorted(old.glob("*.npz")):
        a, b = np.load(f, allow_pickle=False), np.load(new / f.name, allow_pickle=False)
        worst = 0.0
        for k in (k for k in a.files if not k.startswith("__")):  # the header holds hashes
            if k not in b.files:
                print(f"{f.stem}: channel {k} missing after")
                bad += 1
                continue
            x, y = a[k], b[k]
            if k in TIMING:
                continue
            if x.dtype.kind in "fc":
                same_nan = x.shape == y.shape and np.array_equal(np.isnan(x), np.isnan(y))
                d = float(np.nanmax(np.abs(x - y), initial=0.0)) if same_nan else np.inf
                worst = max(worst, d)
            elif not np.array_equal(x, y):
                worst = np.inf
        print(f"{f.stem}: {len(a.files)} channels, largest difference {worst:.3g}")
        bad += worst != 0.0
    return bad


if __name__ == "__main__":
    if sys.argv[1] == "run":
        run(Path(sys.argv[2]), tuple(sys.argv[3:]))
    else:
        sys.exit(compare(Path(sys.argv[2]), Path(sys.argv[3])))
