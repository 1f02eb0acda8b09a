"""Real-time factor of the closed loop on the high-fidelity plant, 500 wave components, one core.

The 4-corner DP test on the fleet's drillship (C/S Inocean Cat I Drillship) with the hifi plant
(`gnc.plant_hifi`: basin actuators, the CSAD database's 127.5 kg hull in Cummins form with the
fluid-memory fit's own A_inf and its 60 memory states, first-order loads, mean and Newman slowly
varying drift of the lab's CSAD database) in a short-crested JONSWAP sea
(Hs 3 cm, Tp 1 s, cos-2s s = 4, 500 components): plant 100 Hz, control 50 Hz, one compiled call
per control period. The run includes its set-up (sea realisation and wave tables, noise and
disturbance draws), the log and the metrics; the library is built (or found in the cache) before.
Memory: the peak resident set of a fresh process that loads the library with the NumPy runtime
and runs the scenario once (no CasADi).

Side by side, in this run: MCSimPython 0.1.6's CSAD plant alone (``CSAD_DP_6DOF`` with RK4 and
``WaveLoad`` on the same 500 components, its O(N^2) slow drift), as in its own examples.

Run: ``OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_closed_loop_hifi.py``.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from targets import target

from gnc.hydro.seastate import SeaState, realise_sea
from gnc.sim.plant import PlantConfig
from gnc.sim.presets import apply_preset
from gnc.sim.scenario import four_corner
from gnc.sim.verify import build_vessel_library

SEA = SeaState(Hs=0.03, Tp=1.0, spreading=4.0, n_components=500, seed=0)

_CHILD = r"""
import json, os, resource, sys, time
def peak_mb():
    # VmHWM: this process image's peak RSS (ru_maxrss keeps the forking parent's across exec)
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
if hasattr(os, "sched_setaffinity"):
    os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
from gnc.rt import runtime
from gnc.sim.loop import run
from gnc.sim.scenario import Scenario
scenario = Scenario.from_dict(json.loads(sys.argv[2]))
rt = runtime.load(sys.argv[1])
best, sim = 0.0, 0.0
for _ in range(int(sys.argv[3])):
    t0 = time.perf_counter()
    res = run(scenario, rt)
    wall = time.perf_counter() - t0
    sim = float(res.log["t"][-1])
    best = max(best, sim / wall)
print(json.dumps({"rtf": best, "sim_s": sim, "passed": bool(res.passed),
                  "maxrss_mb": peak_mb(),
                  "casadi": "casadi" in sys.modules}))
"""


def hifi_scenario(duration_s: float | None = None):
    """The benchmark's scenario: 4-corner DP, drillship, basin preset on the hifi plant."""
    base = apply_preset(four_corner("drillship", max_duration_s=duration_s), "basin")
    return base.with_(plant=PlantConfig(kind="hifi", hull=base.plant.hull), sea=SEA)


def closed_loop(scenario, library: Path, repeat: int) -> dict:
    """Real-time factor and peak memory of the loop in a fresh process (JSON of `_CHILD`)."""
    args = [sys.executable, "-c", _CHILD, str(library), json.dumps(scenario.to_dict()), str(repeat)]
    out = subprocess.run(args, check=True, capture_output=True, text=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def mcsimpython_plant(sim_s: float) -> float | None:
    """Real-time factor of MCSimPython's CSAD plant with its wave loads (None: not installed)."""
    try:
        from MCSimPython.simulator.csad import CSAD_DP_6DOF
        from MCSimPython.waves.wave_loads import WaveLoad
    except ImportError:
        return None
    from gnc.hydro.csad import csad_files

    c = realise_sea(SEA)
    dt = 0.01
    vessel = CSAD_DP_6DOF(dt, method="RK4")
    # the same components (its direction convention does not change the cost)
    wl = WaveLoad(c.amplitude, c.omega, c.phase, c.direction, str(csad_files()[0]))
    n = round(sim_s / dt)
    t0 = time.perf_counter()
    for k in range(n):
        tau = wl(k * dt, vessel.get_eta())
        vessel.integrate(0.0, 0.0, tau)
    return sim_s / (time.perf_counter() - t0)


def main() -> None:
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    scenario = hifi_scenario()
    t0 = time.perf_counter()
    library = build_vessel_library(
        "drillship", plant_dt=scenario.plant_dt, control_dt=scenario.control_dt, hydro=""
    )
    build_s = time.perf_counter() - t0
    loop = closed_loop(scenario, library, repeat=2)
    loop["maxrss_mb"] = closed_loop(scenario, library, repeat=1)["maxrss_mb"]  # one run
    mcs = mcsimpython_plant(2.0)
    print("closed loop on the hifi plant: drillship 4-corner DP, CSAD database, 500 components,")
    print("short-crested JONSWAP Hs 0.03 m Tp 1 s, plant 100 Hz, control 50 Hz, one core")
    print(f"  library            : {library.name} ({build_s:.1f} s to build or find)")
    print(
        f"  compiled runtime   : {loop['rtf']:9.1f}x real time ({loop['sim_s']:.1f} s simulated, "
        f"best of 2, passed {loop['passed']})"
    )
    print(f"  peak memory        : {loop['maxrss_mb']:9.1f} MB (fresh process, one run, CasADi "
          f"{'loaded' if loop['casadi'] else 'not loaded'})")  # fmt: skip
    if mcs is None:
        print("  MCSimPython        : not installed (pip install MCSimPython==0.1.6)")
    else:
        print(f"  MCSimPython plant  : {mcs:9.2f}x real time (CSAD_DP_6DOF RK4 + WaveLoad, 2 s)")
        print(f"  ratio (loop/plant) : {loop['rtf'] / mcs:9.1f}x")
    name = "closed loop 4-corner, hifi plant 500 waves, real-time factor"
    target(name, loop["rtf"], ">=", 20.0, "x")
    target("closed loop 4-corner, hifi plant, peak memory", loop["maxrss_mb"], "<", 200.0, "MB")


if __name__ == "__main__":
    main()
