"""Fuzz suite over the build-side API entries and the CLI (issue 18 item 9).

Fixed-seed hypothesis (``derandomize=True``) with a bounded budget in the default run; the
same properties with a large budget under ``-m fuzz``. Properties:

- `gnc.rt.configfile.read_toml` / `validate` and `gnc.models.fleet.load` on arbitrary bytes and on
  mutated vessel documents raise `ConfigError` / `ParameterError` only (never another type),
  and a document that loads keeps the numbers it was given (no silent default);
- `gnc.rt.runtime.load` on a manifest mutated at random (also by an attacker who recomputes every
  digest and the hash, and drops the signature) is refused with `CodegenError` or loads a
  library whose calls return finite, correctly shaped outputs -- never a crash;
- `gnc.cli.main` on random argument lists of every cheap command returns an exit code
  (argparse errors included) and never lets an exception out.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import shutil
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gnc.codegen import Bundle, build
from gnc.errors import ConfigError, GncError, ParameterError
from gnc.models import fleet
from gnc.rt import cachetrust, runtime
from gnc.rt import configfile as cf

FLEET = Path(fleet.__file__).parent / "fleet"

BOUNDED = settings(
    max_examples=60,
    derandomize=True,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    database=None,
)
LONG = settings(BOUNDED, max_examples=3000)
#: The long runs: marked ``fuzz`` and run only when selected (``pytest -m fuzz``), so that the
#: default ``make test`` keeps the bounded budget.
_SELECTED = (
    "'fuzz' in config.getoption('markexpr') and 'not fuzz' not in config.getoption('markexpr')"
)


def long_run(test):
    """Mark ``test`` ``fuzz`` and skip it unless the run selects that marker."""
    return pytest.mark.fuzz(
        pytest.mark.skipif(f"not ({_SELECTED})", reason="long fuzz run: select it with -m fuzz")(
            test
        )
    )


# ------------------------------------------------------------------------- TOML documents
def _toml_value(v: object) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def dumps(doc: dict) -> str:
    """A minimal TOML writer (inline tables and arrays; enough for the fuzzer's documents)."""
    return "".join(f"{json.dumps(k)} = {_toml_value(v)}\n" for k, v in doc.items())


scalars = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-(2**63), max_value=2**63 - 1),
    st.booleans(),
    st.text(max_size=12),
)
values = st.recursive(
    scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=3)
    ),
    max_leaves=12,
)


def _voyager_doc() -> dict:
    return cf.read_toml(FLEET / "voyager.toml")


def _paths(doc: object, prefix: tuple = ()) -> list[tuple]:
    out = [prefix] if prefix else []
    if isinstance(doc, dict):
        for k, v in doc.items():
            out += _paths(v, (*prefix, k))
    elif isinstance(doc, list):
        for i, v in enumerate(doc):
            out += _paths(v, (*prefix, i))
    return out


def _set(doc: object, path: tuple, value: object) -> None:
    for k in path[:-1]:
        doc = doc[k]  # type: ignore[index]
    doc[path[-1]] = value  # type: ignore[index]


@st.composite
def mutated_vessel(draw) -> tuple[dict, list]:
    doc = _voyager_doc()
    edits = []
    for _ in range(draw(st.integers(1, 3))):
        paths = _paths(doc)
        path = draw(st.sampled_from(paths))
        kind = draw(st.sampled_from(["replace", "add_key"]))
        if kind == "add_key":
            parent = path[:-1]
            target = doc
            for k in parent:
                target = target[k]
            if isinstance(target, dict):
                key = draw(st.text(min_size=1, max_size=8))
                target[key] = draw(values)
                edits.append(("add", (*parent, key)))
                continue
        _set(doc, path, draw(values))
        edits.append(("replace", path))
    return doc, edits


def _check_bytes(data: bytes, tmp: Path) -> None:
    f = tmp / "fuzz.toml"
    f.write_bytes(data)
    try:
        fleet.load(str(f))
    except ParameterError as exc:  # ConfigError is a ParameterError
        assert "\n" not in str(exc)


def _check_mutated(case: tuple[dict, list], tmp: Path) -> None:
    doc, _ = case
    f = tmp / "mut.toml"
    f.write_text(dumps(doc), encoding="utf-8")
    try:
        p = fleet.load(str(f))
    except ParameterError as exc:
        assert str(f) in str(exc) and "\n" not in str(exc)
        return
    # accepted: every number of the hull is what the document says (no silent default)
    hull = doc["hull"]
    assert p.L == hull["L"] and p.B == hull["B"] and p.T == hull["T"]
    if "mass" in hull:
        assert p.m == hull["mass"]


def test_fleet_load_on_random_bytes(tmp_path: Path) -> None:
    @BOUNDED
    @given(st.binary(max_size=400) | st.text(max_size=400).map(str.encode))
    def run(data: bytes) -> None:
        _check_bytes(data, tmp_path)

    run()


@long_run
def test_fleet_load_on_random_bytes_long(tmp_path: Path) -> None:
    @LONG
    @given(st.binary(max_size=2000) | st.text(max_size=2000).map(str.encode))
    def run(data: bytes) -> None:
        _check_bytes(data, tmp_path)

    run()


def test_fleet_load_on_mutated_documents(tmp_path: Path) -> None:
    @BOUNDED
    @given(mutated_vessel())
    def run(case) -> None:
        _check_mutated(case, tmp_path)

    run()


@long_run
def test_fleet_load_on_mutated_documents_long(tmp_path: Path) -> None:
    @LONG
    @given(mutated_vessel())
    def run(case) -> None:
        _check_mutated(case, tmp_path)

    run()


def test_validate_never_raises_another_type() -> None:
    schemas = [fleet.SCHEMA]
    from gnc.design.gains import SCHEMA as GAINS
    from gnc.observers.noise import SCHEMA as NOISE

    schemas += [GAINS, NOISE]

    @BOUNDED
    @given(st.dictionaries(st.text(max_size=10), values, max_size=6), st.sampled_from(schemas))
    def run(doc: dict, schema) -> None:
        with contextlib.suppress(ConfigError):
            cf.validate(doc, schema, source="fuzz")

    run()


# ----------------------------------------------------------------------- runtime.load
def tiny_bundle() -> Bundle:
    x = ca.SX.sym("x", 3)
    A = ca.SX.sym("A", ca.Sparsity.lower(3))
    y = ca.mtimes(A, ca.sin(x))
    f = ca.Function("fz_f", [x, A], [y, ca.dot(x, x)], ["x", "A"], ["y", "s"])
    return Bundle("fz", [f], meta={"extra": {"limits": [1.0, 2.0]}})


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    return build(tiny_bundle(), cache_dir=tmp_path_factory.mktemp("fzcache")).directory


json_values = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(-(2**40), 2**40)
    | st.floats(allow_nan=False, allow_infinity=False)
    | st.text(max_size=6),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=6), inner, max_size=3)
    ),
    max_leaves=8,
)


@st.composite
def manifest_edit(draw, manifest: dict) -> tuple[tuple, object, bool]:
    path = draw(st.sampled_from(_paths(manifest)))
    return path, draw(json_values), draw(st.booleans())


_counter = [0]


def _check_manifest(built: Path, tmp: Path, edits, consistent: bool) -> str:
    _counter[0] += 1
    d = tmp / f"m{_counter[0]}"  # a fresh path: never reopen a mapped library by its name
    shutil.copytree(built, d)
    m = json.loads((d / runtime.MANIFEST_NAME).read_text(encoding="utf-8"))
    for path, value in edits:
        try:
            _set(m, path, value)
        except (KeyError, IndexError, TypeError):
            continue
    if consistent and isinstance(m.get("hash_inputs"), dict):
        try:
            m["hash_inputs"].update(cachetrust.manifest_digests(m))
            m["hash"] = runtime.composite_hash(m["hash_inputs"])
        except (TypeError, ValueError, AttributeError):
            pass
        m.pop("signature", None)
    (d / runtime.MANIFEST_NAME).write_text(json.dumps(m), encoding="utf-8")
    try:
        rt = runtime.load(d, trust="any" if consistent else "auto")
    except GncError:
        return "refused"
    f = rt["fz_f"]
    out = f(x=np.array([0.1, 0.2, 0.3]), A=np.tril(np.ones((3, 3))))
    assert out["y"].shape == (3,) and np.all(np.isfinite(out["y"]))
    return "loaded"


def test_runtime_load_on_mutated_manifests(built: Path, tmp_path: Path) -> None:
    m0 = json.loads((built / runtime.MANIFEST_NAME).read_text(encoding="utf-8"))
    seen = {"refused": 0, "loaded": 0}

    @settings(BOUNDED, max_examples=80)
    @given(st.lists(manifest_edit(m0), min_size=1, max_size=3))
    def run(edits) -> None:
        consistent = edits[0][2]
        seen[_check_manifest(built, tmp_path, [(p, v) for p, v, _ in edits], consistent)] += 1

    run()
    assert seen["refused"] > 0


@long_run
def test_runtime_load_on_mutated_manifests_long(built: Path, tmp_path: Path) -> None:
    m0 = json.loads((built / runtime.MANIFEST_NAME).read_text(encoding="utf-8"))

    @settings(LONG, max_examples=1500)
    @given(st.lists(manifest_edit(m0), min_size=1, max_size=3))
    def run(edits) -> None:
        _check_manifest(built, tmp_path, [(p, v) for p, v, _ in edits], edits[0][2])

    run()


# ----------------------------------------------------------------------------- the CLI
hostile_text = st.sampled_from(
    ["nan", "inf", "-inf", "-1", "0", "1e308", "1e-308", "", "x", "1,2", "nan,0,0", "1,0,0",
     "1,0,0,0,0,0", "/", "/proc/gnc_none/x", "voyager", "tunnel@1", "3", "1e7"]
) | st.text(max_size=10)  # fmt: skip

COMMANDS = {
    "vessels": [],
    "allocate": ["--vessel", "--tau", "--method", "--failed", "--steps", "--dt", "--out"],
    "simulate": ["--vessel", "--dof", "--tau", "--duration", "--dt", "--current", "--x0", "--out"],
    "design": ["--vessel", "--out", "--rate", "--damping"],
}


@st.composite
def argv(draw) -> list[str]:
    cmd = draw(st.sampled_from(sorted(COMMANDS)))
    args = [cmd]
    if cmd == "design":
        args.append(draw(st.sampled_from(["dp", "velocity", "nope"])))
    if cmd == "vessels" and draw(st.booleans()):
        args.append(draw(hostile_text))
    for opt in draw(st.lists(st.sampled_from(COMMANDS[cmd] or ["--help"]), max_size=5)):
        args += [opt, draw(hostile_text)]
    if cmd in ("simulate", "allocate"):
        args += ["--max-memory-mb", "2"]  # a valid random run stays small and quick
    return args


def _run_cli(args: list[str], tmp: Path) -> None:
    from gnc.cli import main

    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        try:
            rc = main(args)
        except SystemExit as exc:  # argparse
            rc = exc.code
    assert rc in (0, 1, 2, None), rc


def test_cli_on_random_arguments(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)  # relative --out paths land in the test folder

    @BOUNDED
    @given(argv())
    def run(args: list[str]) -> None:
        _run_cli(args, tmp_path)

    run()


@long_run
def test_cli_on_random_arguments_long(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)

    @LONG
    @given(argv())
    def run(args: list[str]) -> None:
        _run_cli(args, tmp_path)

    run()
