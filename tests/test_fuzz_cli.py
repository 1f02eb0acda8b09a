"""A hostile corpus over every ``gnc`` command (issue 18 item 8): no traceback, no hang.

Each case is a command line a careless or hostile user could type: paths that are folders,
FIFOs or unwritable, non-UTF-8 / deeply nested / wrongly typed TOML, NaN and absurd numbers,
runs whose arrays would not fit in memory. The oracle: the command ends (within a timeout)
with exit code 2 and a one-line ``gnc: error:`` / argparse ``error:`` message, never a
Python traceback.

The default run calls `gnc.cli.main` in-process (fast) for the whole corpus and a few
hang-prone cases in a subprocess with a timeout. ``python tests/test_fuzz_cli.py`` runs the
whole corpus in subprocesses and prints the counts (``--pythonpath DIR`` runs another tree,
e.g. an older commit, for a before/after comparison).
"""

from __future__ import annotations

import contextlib
import io
import os
import stat
import subprocess
import sys
import threading
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
FLEET = HERE.parent / "gnc" / "models" / "fleet"

# command families whose code lives in other engineers' files: run in the report, not asserted
FOREIGN = ("hardware",)


def _write(path: Path, data: bytes | str) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data.encode("utf-8") if isinstance(data, str) else data)
    return path


def hostile_files(root: Path) -> dict[str, Path]:
    """Hostile TOML files and paths, by name."""
    voy = (FLEET / "voyager.toml").read_text(encoding="utf-8")
    f = {
        "dir": root,
        "missing": root / "missing.toml",
        "non_utf8": _write(root / "non_utf8.toml", b'name = "\xff\xfe"\n'),
        "deep": _write(root / "deep.toml", "a = " + "[" * 3000 + "]" * 3000 + "\n"),
        "deep_tables": _write(root / "deep_tables.toml", "[" + ".".join(["a"] * 500) + "]\n"),
        "syntax": _write(root / "syntax.toml", "[hull\nL = 1\n"),
        "empty": _write(root / "empty.toml", ""),
        "binary": _write(root / "binary.toml", bytes(range(256)) * 4),
        "typo": _write(root / "typo.toml", voy.replace("mass = 13.7", "masss = 13.7")),
        "mass_nan": _write(root / "mass_nan.toml", voy.replace("mass = 13.7", "mass = nan")),
        "mass_str": _write(root / "mass_str.toml", voy.replace("mass = 13.7", 'mass = "13.7"')),
        "mass_list": _write(root / "mass_list.toml", voy.replace("mass = 13.7", "mass = [1]")),
        "L_inf": _write(root / "L_inf.toml", voy.replace("L = 0.99", "L = inf")),
        "thr_str": _write(
            root / "thr_str.toml", 'name = "x"\nthrusters = "a"\n[hull]\nL=1\nB=1\nT=1\n'
        ),
        "thr_int": _write(
            root / "thr_int.toml", 'name = "x"\nthrusters = [1]\n[hull]\nL=1\nB=1\nT=1\n'
        ),
        "pos_str": _write(
            root / "pos_str.toml", voy.replace("position = [0.3875, 0.0, 0.0]", 'position = "a"')
        ),
        "name_int": _write(root / "name_int.toml", voy.replace('name = "voyager"', "name = 3")),
        "hull_str": _write(root / "hull_str.toml", 'name = "x"\nhull = "big"\n'),
    }
    fifo = root / "fifo.toml"
    if not fifo.exists():
        os.mkfifo(fifo)
    f["fifo"] = fifo
    # scenario files
    sc = root / "scenario"
    head = 'name = "h"\nvessel = "voyager"\n'
    goal = "[[goals]]\neta = [0.0, 0.0, 0.0]\n"
    f.update(
        {
            "sc_empty": _write(sc / "empty.toml", ""),
            "sc_no_goals": _write(sc / "no_goals.toml", head),
            "sc_goals_str": _write(sc / "goals_str.toml", head + 'goals = "x"\n'),
            "sc_goals_int": _write(sc / "goals_int.toml", head + "goals = [1, 2]\n"),
            "sc_vessel_int": _write(sc / "vessel_int.toml", 'name = "h"\nvessel = 1\n' + goal),
            "sc_name_list": _write(
                sc / "name_list.toml", 'name = [1]\nvessel = "voyager"\n' + goal
            ),
            "sc_unknown": _write(sc / "unknown.toml", head + "vesel = 1\n" + goal),
            "sc_latency_nan": _write(
                sc / "latency_nan.toml", head + goal + "[mocap]\nlatency_s = nan\n"
            ),
            "sc_rate_str": _write(sc / "rate_str.toml", head + 'control_rate_hz = "a"\n' + goal),
            "sc_dt_nan": _write(sc / "dt_nan.toml", head + "plant_dt = nan\n" + goal),
            "sc_dof": _write(sc / "dof.toml", head + "plant_dof = 4\n" + goal),
            "sc_x0_str": _write(sc / "x0_str.toml", head + 'x0 = ["a"]\n' + goal),
            "sc_seed_float": _write(sc / "seed_float.toml", head + "seed = 1.5\n" + goal),
            "sc_seed_huge": _write(sc / "seed_huge.toml", head + "seed = -9\n" + goal),
            "sc_eta_str": _write(sc / "eta_str.toml", head + '[[goals]]\neta = "abc"\n'),
            "sc_eta_short": _write(sc / "eta_short.toml", head + "[[goals]]\neta = [1.0]\n"),
            "sc_hold_str": _write(sc / "hold_str.toml", head + goal + 'hold_s = "a"\n'),
            "sc_fail_str": _write(sc / "fail_str.toml", head + 'thruster_failures = "x"\n' + goal),
            "sc_fail_bad": _write(
                sc / "fail_bad.toml", head + "thruster_failures = [[1]]\n" + goal
            ),
            "sc_dist_str": _write(
                sc / "dist_str.toml", head + goal + '[disturbance]\ncurrent_ned = "a"\n'
            ),
            "sc_plant_str": _write(sc / "plant_str.toml", head + 'plant = "x"\n' + goal),
            "sc_huge": _write(
                sc / "huge.toml",
                head + "plant_dt = 0.001\n[[goals]]\neta = [0.0, 0.0, 0.0]\nhold_s = 1e9\n"
                "timeout_s = 2e9\n",
            ),
            "sc_max_dur_nan": _write(
                sc / "max_dur_nan.toml", head + "max_duration_s = nan\n" + goal
            ),
            "sc_mocap_str": _write(sc / "mocap_str.toml", head + 'mocap = "x"\n' + goal),
        }
    )
    # gains files
    f["gains_garbage"] = _write(root / "gains" / "garbage.toml", b"\xff\xfe garbage")
    f["gains_typo"] = _write(root / "gains" / "typo.toml", 'vessel = "voyager"\n[dp]\nK_p = 1\n')
    return f


def corpus(root: Path) -> list[tuple[str, list[str]]]:
    """``(case id, argv)`` pairs of the hostile corpus (files created under ``root``)."""
    f = hostile_files(root)
    out_dir = root / "outdir"
    out_dir.mkdir(exist_ok=True)
    unwritable = "/proc/gnc_no_such/x.csv"
    cases: list[tuple[str, list[str]]] = []
    vessel_files = [k for k in f if not k.startswith(("sc_", "gains_"))]
    for k in vessel_files:
        cases.append((f"vessels-{k}", ["vessels", str(f[k])]))
        cases.append((f"allocate-{k}", ["allocate", "--vessel", str(f[k]), "--tau", "1,0,0"]))
    for k in ("typo", "non_utf8", "mass_nan", "dir", "fifo", "deep"):
        cases.append((f"design-vessel-{k}", ["design", "dp", "--vessel", str(f[k])]))
        cases.append(
            (
                f"simulate-vessel-{k}",
                [
                    "simulate",
                    "--vessel",
                    str(f[k]),
                    "--tau",
                    "1,0,0,0,0,0",
                    "--duration",
                    "1",
                    "--out",
                    str(root / "s.csv"),
                ],
            )
        )
    sim = ["simulate", "--tau", "1,0,0,0,0,0", "--out", str(root / "sim.csv")]
    for name, extra in {
        "duration-nan": ["--duration", "nan"],
        "duration-inf": ["--duration", "inf"],
        "duration-neg": ["--duration", "-1"],
        "duration-str": ["--duration", "abc"],
        "huge": ["--duration", "1e7", "--dt", "1e-3"],
        "dt-zero": ["--duration", "1", "--dt", "0"],
        "dt-nan": ["--duration", "1", "--dt", "nan"],
        "dt-tiny": ["--duration", "1", "--dt", "1e-300"],
        "tau-nan": ["--duration", "1", "--tau", "nan,0,0,0,0,0"],
        "tau-count": ["--duration", "1", "--tau", "1,2"],
        "current-nan": ["--duration", "1", "--current", "nan,0"],
        "x0-inf": ["--duration", "1", "--x0", ",".join(["inf"] * 12)],
        "out-dir": ["--duration", "1", "--out", str(out_dir)],
        "out-unwritable": ["--duration", "1", "--out", unwritable],
        "plot-dir": ["--duration", "1", "--plot", str(out_dir)],
        "budget-nan": ["--duration", "1", "--max-memory-mb", "nan"],
    }.items():
        cases.append((f"simulate-{name}", [*sim, *extra]))
    alloc = ["allocate", "--vessel", "voyager"]
    for name, extra in {
        "tau-nan": ["--tau", "nan,0,0"],
        "tau-inf": ["--tau", "inf,0,0"],
        "tau-count": ["--tau", "1,0"],
        "tau-str": ["--tau", "a,b,c"],
        "dt-nan": ["--tau", "1,0,0", "--dt", "nan"],
        "dt-neg": ["--tau", "1,0,0", "--dt", "-1"],
        "steps-zero": ["--tau", "1,0,0", "--method", "dynamic", "--steps", "0"],
        "steps-huge": ["--tau", "1,0,0", "--method", "dynamic", "--steps", "10000000000"],
        "failed-unknown": ["--tau", "1,0,0", "--failed", "nope"],
        "out-dir": ["--tau", "1,0,0", "--method", "dynamic", "--steps", "3", "--out", str(out_dir)],
        "out-unwritable": [
            "--tau",
            "1,0,0",
            "--method",
            "dynamic",
            "--steps",
            "3",
            "--out",
            unwritable,
        ],
        "vessel-unknown": ["--tau", "1,0,0", "--vessel", "nope"],
    }.items():
        cases.append((f"allocate-{name}", [*alloc, *extra]))
    design = ["design", "dp", "--vessel", "voyager"]
    for name, extra in {
        "rate-nan": ["--rate", "nan"],
        "rate-zero": ["--rate", "0"],
        "omega-nan": ["--omega-n", "nan", "1", "1"],
        "omega-neg": ["--omega-n", "-1", "1", "1"],
        "damping-inf": ["--damping", "inf"],
        "out-dir": ["--out", str(out_dir)],
        "out-unwritable": ["--out", "/proc/gnc_no_such/g.toml"],
        "out-garbage": ["--out", str(f["gains_garbage"])],
        "out-typo": ["--out", str(f["gains_typo"])],
        "out-fifo": ["--out", str(f["fifo"])],
    }.items():
        cases.append((f"design-{name}", [*design, *extra]))
    cg = ["codegen", "--vessel", "voyager", "--contents", "model"]
    for name, extra in {
        "dt-nan": ["--dt", "nan", "--out", str(root / "cg")],
        "dt-zero": ["--dt", "0", "--out", str(root / "cg")],
        "control-dt-inf": ["--control-dt", "inf", "--out", str(root / "cg")],
        "out-file": ["--out", str(f["typo"])],
        "out-unwritable": ["--out", "/proc/gnc_no_such/cg"],
        "vessel-typo": ["--out", str(root / "cg"), "--vessel", str(f["typo"])],
        "cache-unwritable": ["--out", str(root / "cg"), "--cache-dir", "/proc/gnc_no_such"],
        "cache-file": ["--out", str(root / "cg"), "--cache-dir", str(f["typo"])],
    }.items():
        cases.append((f"codegen-{name}", [*cg, *extra]))
    for k in [k for k in f if k.startswith("sc_")] + [
        "dir", "missing", "non_utf8", "deep", "deep_tables", "syntax", "binary", "fifo"
    ]:  # fmt: skip
        cases.append((f"verify-scenario-{k}", ["verify", "scenario", str(f[k])]))
    fc = ["verify", "four-corner"]
    for name, extra in {
        "runs-zero": ["--runs", "0"],
        "jobs-zero": ["--runs", "2", "--jobs", "0"],
        "seed-neg": ["--seed", "-1"],
        "seed-str": ["--seed", "x"],
        "current-nan": ["--current", "nan,0"],
        "fail-nan": ["--fail", "tunnel@nan"],
        "fail-unknown": ["--fail", "nope@1"],
        "fail-syntax": ["--fail", "tunnel"],
        "vessel-unknown": ["--vessel", "nope"],
        "vessel-typo": ["--vessel", str(f["typo"])],
        "out-dir": ["--out", str(out_dir / "x.npz"), "--runs", "0"],
        "plots-file": ["--plots", str(f["typo"])],
        "budget-tiny": ["--max-memory-mb", "0.001"],
    }.items():
        cases.append((f"verify-four-corner-{name}", [*fc, *extra]))
    cases.append(("verify-velocity-ramp-nan", ["verify", "velocity", "--ramp", "nan"]))
    hw = ["hardware", "run", "--vessel", "voyager", "--stack", "fake", "--clock", "stepped"]
    for name, extra in {
        "duration-nan": ["--duration", "nan"],
        "config-non-utf8": ["--config", str(f["non_utf8"])],
        "config-deep": ["--config", str(f["deep"])],
        "config-dir": ["--config", str(f["dir"])],
        "set-nan": ["--set", "mocap.latency_s=nan", "--duration", "0.1"],
        "bundle-dir": ["--bundle", str(out_dir), "--duration", "0.1"],
    }.items():
        cases.append((f"hardware-run-{name}", [*hw, *extra]))
    return cases


def _in_process(argv: list[str], timeout: float) -> tuple[int | None, str, BaseException | None]:
    """Run `gnc.cli.main` in a daemon thread; (exit code or None if hung, stderr, escaped)."""
    from gnc.cli import main

    result: dict = {}
    err = io.StringIO()

    def target() -> None:
        try:
            result["rc"] = main(argv)
        except SystemExit as exc:  # argparse errors
            result["rc"] = exc.code if isinstance(exc.code, int) else 2
        except BaseException as exc:  # an escaped exception is what the test looks for
            result["exc"] = exc

    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        t = threading.Thread(target=target, daemon=True)
        t.start()
        t.join(timeout)
    return result.get("rc"), err.getvalue(), result.get("exc")


def _subprocess(argv: list[str], timeout: float, pythonpath: str | None = None):
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1")
    if pythonpath:
        env["PYTHONPATH"] = pythonpath
    try:
        res = subprocess.run(
            [sys.executable, "-m", "gnc.cli", *argv],
            capture_output=True,
            text=True,
            timeout=timeout,
            env=env,
            stdin=subprocess.DEVNULL,
        )
    except subprocess.TimeoutExpired:
        return None, ""
    return res.returncode, res.stderr


def _message_ok(stderr: str) -> bool:
    lines = [ln for ln in stderr.strip().splitlines() if not ln.startswith("usage:")]
    errors = [ln for ln in lines if "error:" in ln]
    return len(errors) == 1 and "Traceback" not in stderr


# these block or run long when not refused up front: run them in a subprocess
HANG_PRONE = (
    "verify-scenario-fifo",
    "vessels-fifo",
    "design-out-fifo",
    "simulate-huge",
    "simulate-duration-nan",
    "verify-scenario-sc_huge",
)


@pytest.fixture(scope="module")
def cases(tmp_path_factory) -> list[tuple[str, list[str]]]:
    return corpus(tmp_path_factory.mktemp("hostile"))


def test_corpus_is_large_and_unique(cases) -> None:
    ids = [c for c, _ in cases]
    assert len(ids) == len(set(ids)) and len(ids) >= 120


def test_hostile_corpus_in_process_no_traceback(cases) -> None:
    bad = []
    for cid, argv in cases:
        if cid.startswith(FOREIGN) or any(h in cid for h in HANG_PRONE) or "fifo" in cid:
            continue
        rc, err, exc = _in_process(argv, timeout=90.0)
        if exc is not None:
            bad.append(f"{cid}: escaped {type(exc).__name__}: {exc}")
        elif rc is None:
            bad.append(f"{cid}: no end within 90 s")
        elif rc != 2 or not _message_ok(err):
            bad.append(f"{cid}: exit {rc}, stderr {err.strip()[-300:]!r}")
    assert not bad, f"{len(bad)} cases:\n" + "\n".join(bad)


@pytest.mark.parametrize("cid", HANG_PRONE)
def test_hang_prone_cases_end_quickly(cases, cid: str) -> None:
    argv = dict(cases)[cid]
    rc, err = _subprocess(argv, timeout=120.0)
    assert rc is not None, f"{cid} hung"
    assert rc == 2 and _message_ok(err), err[-500:]


def test_budget_refusal_names_the_budget(tmp_path) -> None:
    argv = ["simulate", "--tau", "1,0,0,0,0,0", "--duration", "1e7", "--dt", "1e-3",
            "--out", str(tmp_path / "x.csv")]  # fmt: skip
    rc, err, exc = _in_process(argv, timeout=30.0)
    assert exc is None and rc == 2
    assert "budget of 1024 MB" in err and not (tmp_path / "x.csv").exists()


def test_design_creates_the_gains_folder(tmp_path) -> None:
    out = tmp_path / "gains" / "deeper" / "voyager.toml"
    rc, err, exc = _in_process(["design", "dp", "--vessel", "voyager", "--out", str(out)], 60.0)
    assert exc is None and rc == 0, err
    assert out.is_file() and stat.S_ISREG(out.stat().st_mode)


def test_parallel_exports_into_one_folder(tmp_path) -> None:
    """Four exports of one bundle into one folder at once: no error, a loadable result."""
    from gnc.cli.codegen import _bundle_for, export
    from gnc.codegen import build
    from gnc.models import fleet
    from gnc.rt import runtime

    lib = build(_bundle_for(fleet.load("voyager"), 3, 0.01))
    out = tmp_path / "export"
    errors: list[BaseException] = []

    def go() -> None:
        try:
            for _ in range(5):
                export(lib, out)
        except BaseException as exc:  # collected for the assertion
            errors.append(exc)

    threads = [threading.Thread(target=go) for _ in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors, errors[0]
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
    assert runtime.load(out).hash == lib.hash


def main() -> int:  # pragma: no cover - the report mode
    import argparse
    import tempfile

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--pythonpath", help="PYTHONPATH of the tree to test (default: installed)")
    ap.add_argument("--timeout", type=float, default=60.0)
    ap.add_argument("--only", default="", help="substring of the case ids to run")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as d:
        cs = [c for c in corpus(Path(d)) if args.only in c[0]]
        tb = hang = other = 0
        for cid, argv in cs:
            rc, err = _subprocess(argv, args.timeout, args.pythonpath)
            if rc is None:
                hang += 1
                print(f"HANG      {cid}")
            elif "Traceback" in err:
                tb += 1
                last = err.strip().splitlines()[-1][:120]
                print(f"TRACEBACK {cid}: {last}")
            elif rc != 2 or not _message_ok(err):
                other += 1
                print(f"EXIT {rc}    {cid}: {err.strip()[-120:]!r}")
        print(f"{len(cs)} cases: {tb} tracebacks, {hang} hangs, {other} other (exit != 2)")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
