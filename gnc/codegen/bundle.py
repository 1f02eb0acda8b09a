"""A bundle: the named set of `casadi.Function` artefacts of one vessel configuration."""

from __future__ import annotations

import json
import keyword
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import casadi as ca

from gnc.errors import ArgumentError
from gnc.models.params import VesselParams
from gnc.rt.manifest import SCHEMA_VERSION, Manifest

__all__ = ["Bundle", "batched", "describe_function", "port_entry"]

_IDENT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _check_ident(what: str, name: object) -> str:
    if not isinstance(name, str) or not name.isascii() or not _IDENT.match(name):
        raise ArgumentError(
            f"{what} must be an ASCII identifier ([A-Za-z_][A-Za-z0-9_]*), got {name!r}"
        )
    return name


@dataclass(frozen=True, eq=False)
class Bundle:
    """A named set of functions compiled into one library.

    Parameters
    ----------
    name : str
        ASCII identifier; names the library (``libgnc_<name>.so``) and its C prefix.
    functions : sequence of casadi.Function
        Pure functions with named ports; names unique ASCII identifiers (they become C
        symbols), port names ASCII identifiers (they become keyword arguments).
    params : VesselParams, optional
        The vessel parameters folded into the functions; their fingerprint enters the hash.
    meta : Manifest or dict, optional
        The bundle contract for the users of the compiled library (`gnc.rt.manifest.Manifest`
        or its JSON form: thruster layout, tick layouts, gains, ``dt``, ...; free data only
        under ``extra``). Checked here (a bad record fails at build, not on the vessel),
        stored as its JSON form with the `SCHEMA_VERSION` (``schema_version`` may be left
        out), written to the manifest and read back as ``Runtime.manifest``.

    Examples
    --------
    >>> import casadi as ca
    >>> x = ca.SX.sym("x", 2)
    >>> b = Bundle("toy", [ca.Function("toy_twice", [x], [2 * x], ["x"], ["y"])], meta={"dt": 0.1})
    >>> b.function_names
    ('toy_twice',)
    >>> b.manifest.dt
    0.1
    """

    name: str
    functions: Sequence[ca.Function]
    params: VesselParams | None = None
    meta: Manifest | Mapping[str, object] | None = field(default=None)

    def __post_init__(self) -> None:
        _check_ident("Bundle name", self.name)
        if isinstance(self.functions, ca.Function) or not isinstance(self.functions, Sequence):
            raise ArgumentError(
                f"Bundle {self.name}: functions must be a sequence of casadi.Function"
            )
        funcs = tuple(self.functions)
        if not funcs:
            raise ArgumentError(f"Bundle {self.name}: needs at least one function")
        seen: dict[str, int] = {}
        for i, f in enumerate(funcs):
            if not isinstance(f, ca.Function):
                raise ArgumentError(
                    f"Bundle {self.name}: functions[{i}] is {type(f).__name__}, not casadi.Function"
                )
            fname = _check_ident(f"Bundle {self.name}: function name", f.name())
            if fname in seen:
                raise ArgumentError(
                    f"Bundle {self.name}: duplicate function name {fname!r} "
                    f"(functions[{seen[fname]}] and [{i}])"
                )
            seen[fname] = i
            for port in (*f.name_in(), *f.name_out()):
                _check_ident(f"{fname}: port name", port)
                if keyword.iskeyword(port):
                    raise ArgumentError(f"{fname}: port name {port!r} is a Python keyword")
        if self.params is not None and not isinstance(self.params, VesselParams):
            raise ArgumentError(
                f"Bundle {self.name}: params must be VesselParams or None, "
                f"got {type(self.params).__name__}"
            )
        meta = {} if self.meta is None else self.meta
        if isinstance(meta, Manifest):
            meta = meta.to_json()
        if not isinstance(meta, Mapping):
            raise ArgumentError(
                f"Bundle {self.name}: meta must be a Manifest or a mapping, "
                f"got {type(meta).__name__}"
            )
        try:
            meta = json.loads(json.dumps(dict(meta), sort_keys=True, allow_nan=False))
        except (TypeError, ValueError) as exc:
            raise ArgumentError(
                f"Bundle {self.name}: meta must be JSON-serialisable (finite numbers): {exc}"
            ) from exc
        meta.setdefault("schema_version", SCHEMA_VERSION)
        manifest = Manifest.from_json(meta, source=f"Bundle {self.name} meta")
        object.__setattr__(self, "functions", funcs)
        object.__setattr__(self, "meta", manifest.to_json())
        object.__setattr__(self, "_manifest", manifest)

    @property
    def manifest(self) -> Manifest:
        """The typed bundle contract (`gnc.rt.manifest.Manifest`) of ``meta``."""
        return self._manifest  # type: ignore[attr-defined]

    @property
    def function_names(self) -> tuple[str, ...]:
        """Names of the functions, in order."""
        return tuple(f.name() for f in self.functions)

    def __getitem__(self, name: str) -> ca.Function:
        for f in self.functions:
            if f.name() == name:
                return f
        raise ArgumentError(
            f"Bundle {self.name} has no function {name!r}; it has {', '.join(self.function_names)}"
        )

    def __repr__(self) -> str:
        return f"Bundle({self.name!r}, functions={list(self.function_names)})"


def batched(f: ca.Function, n: int, *, name: str | None = None) -> ca.Function:
    """The batched form of ``f`` for ``n`` instances (e.g. vessels) evaluated in one call.

    Every input and output of shape ``(r, 1)`` becomes ``(r, n)``: column ``k`` belongs to
    instance ``k`` (CasADi ``Function.map``, serial). Port names are kept.

    Parameters
    ----------
    f : casadi.Function
    n : int
        Number of instances, >= 1.
    name : str, optional
        Default ``<f>_map<n>``.

    Returns
    -------
    casadi.Function
    """
    if not isinstance(n, int) or n < 1:
        raise ArgumentError(f"n must be a positive integer, got {n!r}")
    mapped = f.map(n, "serial")
    name = name or f"{f.name()}_map{n}"
    _check_ident("batched function name", name)
    # re-wrap to fix the name (map names it map<n>_<f>) while keeping port names
    ins = [ca.MX.sym(p, mapped.sparsity_in(i)) for i, p in enumerate(mapped.name_in())]
    return ca.Function(name, ins, mapped.call(ins), mapped.name_in(), mapped.name_out())


def port_entry(name: str, sp: ca.Sparsity) -> dict:
    """Manifest entry of one port: size, NumPy shape, nnz and sparsity (if not dense)."""
    nrow, ncol = sp.size1(), sp.size2()
    entry: dict = {
        "name": name,
        "size": [nrow, ncol],
        "shape": [nrow] if ncol == 1 else [nrow, ncol],
        "nnz": sp.nnz(),
        "dense": bool(sp.is_dense()),
    }
    if not sp.is_dense():
        entry["colind"] = [int(c) for c in sp.colind()]
        entry["row"] = [int(r) for r in sp.row()]
    return entry


def describe_function(f: ca.Function) -> dict:
    """Manifest entry of a function without its work sizes: name and ports."""
    return {
        "name": f.name(),
        "inputs": [port_entry(n, f.sparsity_in(i)) for i, n in enumerate(f.name_in())],
        "outputs": [port_entry(n, f.sparsity_out(i)) for i, n in enumerate(f.name_out())],
    }
