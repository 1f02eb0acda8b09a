"""The conventions document (gnc/codegen/conventions.md) says what the code does.

Oracles: the document's own statements, parsed from its text, held against the compiled
stack (initial tick state), the mode enum and the multiplexer, the 3 DOF embedding used by
the harness, and the README of an exported library (which must carry the document and this
library's tick ports). A change to the code that the document does not follow fails here.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

DOC = Path(__file__).resolve().parents[1] / "gnc" / "codegen" / "conventions.md"


def _text() -> str:
    return DOC.read_text(encoding="utf-8")


def test_mode_codes_in_the_document_are_the_enum():
    from gnc.rt.modes import Mode

    labels = "|".join(Mode.labels())
    found = dict(re.findall(rf"`({labels})` (\d)", _text()))
    assert found == {m.label: str(int(m)) for m in Mode}


def test_embedding_indices_in_the_document_are_the_harness_ones():
    m = re.search(r"indices `\(([\d, ]+)\)`", _text())
    idx = tuple(int(v) for v in m.group(1).split(","))
    # 6 DOF order [x y z phi theta psi u v w p q r]: the 3 DOF [x y psi u v r] entries
    names6 = ["x", "y", "z", "phi", "theta", "psi", "u", "v", "w", "p", "q", "r"]
    assert tuple(names6.index(n) for n in ["x", "y", "psi", "u", "v", "r"]) == idx


@pytest.mark.parametrize("observer", ["ekf", "passive"])
def test_initial_tick_state_is_the_documented_one(voyager_library, observer):
    from gnc.rt import runtime
    from gnc.rt.stack import ControlStack

    rt = runtime.load(voyager_library)
    stack = ControlStack(rt, observer=observer)
    eta0, nu0 = np.array([1.2, -0.7, 2.5]), np.array([0.1, -0.05, 0.02])
    stack.reset(eta0, nu0)
    obs = stack.state_part("obs")
    if observer == "ekf":  # [eta0; nu0; vec(P0) column-major; 0]
        P0 = np.asarray(rt.manifest.ekf.P0)
        want = np.concatenate([eta0, nu0, P0.ravel(order="F"), [0.0]])
    else:  # [xi = 0 (6); eta0; nu0; b = 0 (3)]
        want = np.concatenate([np.zeros(6), eta0, nu0, np.zeros(3)])
    np.testing.assert_array_equal(obs, want)
    c, s = math.cos(eta0[2]), math.sin(eta0[2])
    ned = [c * nu0[0] - s * nu0[1], s * nu0[0] + c * nu0[1], nu0[2]]
    np.testing.assert_allclose(stack.state_part("x_d"), [*eta0, *ned, 0, 0, 0], atol=1e-15)
    assert stack.state_part("m_mux")[0] == 0.0  # dp, the starting mode
    for port in ("z_pid", "z_pi", "y_int", "z_alloc", "tau_prev"):
        assert not np.any(stack.state_part(port)), port
    # every state port of the tick is in the document's table
    table = _text().split("Initialising the tick's state")[1].split("References start")[0]
    for port in stack.tick_layout.state:
        assert f"`{port.name}`" in table, port.name


def test_export_readme_carries_the_conventions_and_the_tick_ports(voyager_library):
    from gnc.codegen.notes import linking_note

    manifest = json.loads((Path(voyager_library).parent / "manifest.json").read_text())
    note = linking_note(manifest)
    assert _text() in note
    ticks = manifest["meta"]["ticks"]
    assert ticks
    for name, t in ticks.items():
        assert f"`{name}`" in note and f"`{t['observe']}`" in note
        for port, size, _src in t["state"]:
            assert f"`{port}` ({size})" in note
