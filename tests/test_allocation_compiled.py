"""Compiled allocators equal their CasADi Functions; outputs from the manifest; the CLI."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from gnc.allocation import bundle_functions, commands_from_forces, layout_meta
from gnc.cli import main
from gnc.codegen import Bundle, build
from gnc.models import fleet
from gnc.rt import runtime


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    p = fleet.load("voyager")
    funcs = bundle_functions(p, dt=0.02)
    meta = {"layout": layout_meta(p)}
    lib = build(
        Bundle("voyager_alloc", funcs, params=p, meta=meta),
        cache_dir=tmp_path_factory.mktemp("cache"),
    )
    return p, funcs, runtime.load(lib.path)


def _inputs(f, rng, state):
    args = {}
    for i, name in enumerate(f.name_in()):
        n = f.size1_in(i)
        if name == "mask":
            args[name] = (rng.uniform(size=n) > 0.2).astype(float)
        elif name == "use_tau_dot":
            args[name] = np.array([float(rng.uniform() > 0.5)])
        elif name == "state":
            args[name] = state
        else:
            args[name] = rng.uniform(-1.5, 1.5, n)
    return args


def test_compiled_equals_casadi(compiled) -> None:
    _, funcs, rt = compiled
    rng = np.random.default_rng(5)
    names = [f.name() for f in funcs]
    assert names == [
        "voyager_3dof_alloc_pinv",
        "voyager_3dof_alloc_qp",
        "voyager_3dof_alloc_dynamic",
    ]
    for f in funcs:
        state = np.zeros(f.size1_in(0))
        for _ in range(40):  # a trajectory of valid states, random demands and masks
            args = _inputs(f, rng, state)
            ref = f.call(args)
            out = rt[f.name()](**args)
            for k in f.name_out():
                np.testing.assert_allclose(
                    np.asarray(out[k]).ravel(), np.asarray(ref[k]).ravel(), atol=1e-9, rtol=1e-9
                )
            state = np.asarray(ref["state_next"]).ravel()


def test_outputs_from_manifest(compiled) -> None:
    _, _, rt = compiled
    meta = rt.manifest.layout
    out = rt["voyager_3dof_alloc_pinv"](
        state=np.zeros(5), tau_cmd=np.array([0.0, 0.4, 0.0]), f_pref=np.zeros(5), mask=np.ones(3)
    )
    cmds = commands_from_forces(np.array(out["f"]), meta)
    assert set(cmds) == {"tunnel", "port", "starboard"}
    assert cmds["port"]["angle"] == pytest.approx(np.pi / 2, abs=0.2)


def test_cli_allocate(tmp_path, capsys) -> None:
    assert main(["allocate", "--vessel", "voyager", "--tau", "1,0,0.1", "--method", "qp"]) == 0
    text = capsys.readouterr().out
    assert "tunnel" in text and "angle" in text and "tau error" in text
    out = tmp_path / "run.csv"
    rc = main(
        [
            "allocate",
            "--vessel",
            "drillship",
            "--tau",
            "2,0.5,0.3",
            "--method",
            "dynamic",
            "--steps",
            "50",
            "--failed",
            "bow_centre",
            "--out",
            str(out),
        ]
    )
    assert rc == 0
    with open(out, newline="") as fh:
        rows = list(csv.reader(fh))
    assert len(rows) == 51 and rows[0][:4] == ["t", "tau_ach_X", "tau_ach_Y", "tau_ach_N"]
    assert "(failed)" in capsys.readouterr().out
    assert main(["allocate", "--vessel", "voyager", "--tau", "1,0"]) == 2
