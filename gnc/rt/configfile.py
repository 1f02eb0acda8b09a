"""One strict loader for every TOML configuration file of gnc (fleet, observer noise, gains,
scenario, hardware): read safely, validate against a small typed schema, fail in one line.

Standard library and `gnc.errors` only (no CasADi), so the vessel side can use it on a bare Pi.
Chosen over pydantic / attrs+cattrs because it adds no dependency to the run-time install and
because its messages name the file, the table path and the nearest valid key in one line.

API
---
``read_toml(path, *, what="config file") -> dict``
    Read one TOML file. Refuses (with `ConfigError`, one line naming the file): a missing
    path, a directory or any non-regular file (FIFO, device), a file larger than
    ``MAX_BYTES``, non-UTF-8 bytes, invalid TOML, nesting deeper than ``MAX_DEPTH``.
``validate(data, schema, *, source) -> dict``
    Check a parsed document against a schema and return a new dict of checked values
    (floats as ``float``, arrays as nested lists of ``float``). ``source`` (usually the file
    path) starts every message.
``load(path, schema, *, what="config file") -> dict``
    ``validate(read_toml(path), schema, source=str(path))``.
``schema_from_dataclass(cls, *, required=None, overrides=None, exclude=())``
    A `Table` whose keys are the fields of a dataclass, typed from its annotations (so a new
    field is accepted automatically). ``overrides`` replaces the spec of chosen keys or adds
    keys that are not fields (e.g. a pass-through sub-table).

Schema specs (each is a small frozen object with ``check(value, where) -> value``):

=================================  ==========================================================
``Float(finite=True, min=, max=)``  a number (int or float, never bool); NaN/inf refused
                                    unless ``finite=False`` (then ``inf`` is allowed, NaN not)
``Int(min=, max=)``                 an integer (never bool)
``Bool()``                          ``true`` / ``false`` only (never the string ``"false"``)
``Str(choices=None)``               a string, optionally one of ``choices``
``FloatArray(shape, finite=True,    numbers, nested lists of a given shape; ``None`` in the
scalar_ok=False)``                  shape accepts any length; ``scalar_ok`` accepts one number
``Table(fields, required=(),        a TOML table; unknown keys are errors with the nearest
extra=False)``                      valid key (difflib); ``extra=True`` lets unknown keys pass
``ArrayOf(item, min_len=0)``        a TOML array (``[[tables]]`` or a plain array) of ``item``
``Optional(spec)``                  the spec, or absent / ``None`` (TOML has no null: absent)
``Passthrough()``                   anything (checked by its consumer), returned unchanged
=================================  ==========================================================

Example::

    from gnc.rt import configfile as cf
    HULL = cf.Table({"L": cf.Float(min=0), "B": cf.Float(min=0), "mass": cf.Float(min=0)},
                    required=("L", "B"))
    SCHEMA = cf.Table({"name": cf.Str(), "hull": HULL}, required=("name", "hull"))
    data = cf.load("voyager.toml", SCHEMA)   # ConfigError: "voyager.toml: unknown key
                                             #  [hull] masss (did you mean mass?); ..."

Every message has the shape ``"<file>: [<table.path>] <key> must be ..., got ..."``;
`ConfigError` is a `gnc.errors.ParameterError`, so existing handlers still catch it.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
import stat
import types
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10: the tomli backport (a dependency there)
    import tomli as tomllib

from gnc.errors import ConfigError

__all__ = [
    "MAX_BYTES",
    "MAX_DEPTH",
    "ArrayOf",
    "Bool",
    "ConfigError",
    "Float",
    "FloatArray",
    "Int",
    "Optional",
    "Passthrough",
    "Spec",
    "Str",
    "Table",
    "load",
    "parse_toml",
    "read_toml",
    "schema_from_dataclass",
    "validate",
]

#: Largest configuration file read [bytes].
MAX_BYTES = 4 * 1024 * 1024
#: Deepest nesting of tables and arrays accepted.
MAX_DEPTH = 32


def _short(value: object) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _tname(value: object) -> str:
    return {bool: "boolean", int: "integer", float: "float", str: "string", list: "array",
            dict: "table"}.get(type(value), type(value).__name__)  # fmt: skip


def _depth_ok(obj: object, limit: int) -> bool:
    stack = [(obj, 0)]
    while stack:
        cur, d = stack.pop()
        if d > limit:
            return False
        if isinstance(cur, dict):
            stack.extend((v, d + 1) for v in cur.values())
        elif isinstance(cur, (list, tuple)):
            stack.extend((v, d + 1) for v in cur)
    return True


def read_toml(path: str | os.PathLike[str], *, what: str = "config file") -> dict:
    """Read a TOML file safely; every failure is a one-line `ConfigError` naming the file.

    Parameters
    ----------
    path : str or path-like
        The file.
    what : str
        What the file is, for the messages (``"vessel file"``, ``"gains file"``).

    Returns
    -------
    dict
        The parsed document.
    """
    try:
        p = Path(path)
        st = p.stat()
    except (OSError, ValueError, TypeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc)
        raise ConfigError(f"cannot read {what} {path}: {reason}") from None
    if stat.S_ISDIR(st.st_mode):
        raise ConfigError(f"{what} {p} is a directory, not a file")
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(f"{what} {p} is not a regular file")
    if st.st_size > MAX_BYTES:
        raise ConfigError(f"{what} {p} is {st.st_size} bytes, more than the {MAX_BYTES} accepted")
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise ConfigError(f"cannot read {what} {p}: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{what} {p} is not UTF-8 text (byte {exc.start})") from None
    return parse_toml(text, source=f"{what} {p}")


def parse_toml(text: str, *, source: str) -> dict:
    """Parse TOML text (the one TOML parser of the package: `tomllib`, or `tomli` on 3.10).

    Parameters
    ----------
    text : str
        The document.
    source : str
        What the text is, for the messages (``"gains file gains/voyager.toml"``).

    Returns
    -------
    dict
        The parsed document.

    Raises
    ------
    ConfigError
        Not valid TOML, or nested deeper than `MAX_DEPTH` levels.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source} is not valid TOML: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{source} is nested too deeply") from None
    if not _depth_ok(data, MAX_DEPTH):
        raise ConfigError(f"{source} is nested deeper than {MAX_DEPTH} levels")
    return data


def _where(path: tuple[str, ...]) -> str:
    """``("hull", "mass")`` -> ``"[hull] mass"``; ``("name",)`` -> ``"name"``."""
    path = tuple(p if p.isprintable() else repr(p) for p in path)
    if not path:
        return "the document"
    if len(path) == 1:
        return path[0]
    return f"[{'.'.join(path[:-1])}] {path[-1]}"


class Spec:
    """Base of the schema specs: ``check(value, path)`` returns the checked value."""

    def check(self, value: object, path: tuple[str, ...]) -> object:  # pragma: no cover
        raise NotImplementedError

    def describe(self) -> str:
        """What the spec accepts, in words (for messages)."""
        return type(self).__name__.lower()


def _fail(path: tuple[str, ...], want: str, value: object) -> ConfigError:
    return ConfigError(f"{_where(path)} must be {want}, got {_short(value)} ({_tname(value)})")


def _number(value: object, path: tuple[str, ...], finite: bool, want: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _fail(path, want, value)
    v = float(value)
    if math.isnan(v) or (finite and math.isinf(v)):
        raise _fail(path, want, value)
    return v


@dataclass(frozen=True)
class Float(Spec):
    """A number (TOML integer or float; booleans refused); finite unless ``finite=False``."""

    finite: bool = True
    min: float | None = None
    max: float | None = None
    exclusive_min: bool = False

    def describe(self) -> str:
        text = "a finite number" if self.finite else "a number (inf allowed, not nan)"
        if self.min is not None and self.max is not None:
            return text + f" in {'(' if self.exclusive_min else '['}{self.min:g}, {self.max:g}]"
        if self.min is not None:
            text += f" {'>' if self.exclusive_min else '>='} {self.min:g}"
        if self.max is not None:
            text += f" <= {self.max:g}"
        return text

    def check(self, value: object, path: tuple[str, ...]) -> float:
        v = _number(value, path, self.finite, self.describe())
        if self.min is not None and (v <= self.min if self.exclusive_min else v < self.min):
            raise _fail(path, self.describe(), value)
        if self.max is not None and v > self.max:
            raise _fail(path, self.describe(), value)
        return v


@dataclass(frozen=True)
class Int(Spec):
    """An integer (booleans and floats refused)."""

    min: int | None = None
    max: int | None = None

    def describe(self) -> str:
        text = "an integer"
        if self.min is not None:
            text += f" >= {self.min}"
        if self.max is not None:
            text += f" <= {self.max}"
        return text

    def check(self, value: object, path: tuple[str, ...]) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _fail(path, self.describe(), value)
        if (self.min is not None and value < self.min) or (
            self.max is not None and value > self.max
        ):
            raise _fail(path, self.describe(), value)
        return value


@dataclass(frozen=True)
class Bool(Spec):
    """A TOML boolean (``true`` / ``false``); strings and numbers refused."""

    def describe(self) -> str:
        return "true or false"

    def check(self, value: object, path: tuple[str, ...]) -> bool:
        if not isinstance(value, bool):
            raise _fail(path, self.describe(), value)
        return value


@dataclass(frozen=True)
class Str(Spec):
    """A string, optionally one of ``choices``."""

    choices: tuple[str, ...] | None = None
    max_len: int = 10_000

    def describe(self) -> str:
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        return "a string"

    def check(self, value: object, path: tuple[str, ...]) -> str:
        if not isinstance(value, str) or len(value) > self.max_len:
            raise _fail(path, self.describe(), value)
        if self.choices is not None and value not in self.choices:
            close = difflib.get_close_matches(value, self.choices, 1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ConfigError(f"{_where(path)} must be {self.describe()}, got {value!r}{hint}")
        return value


def _shape_text(shape: tuple[int | None, ...]) -> str:
    return (
        "("
        + ", ".join("n" if s is None else str(s) for s in shape)
        + (",)" if len(shape) == 1 else ")")
    )


@dataclass(frozen=True)
class FloatArray(Spec):
    """Numbers as nested lists of a given ``shape`` (``None``: any length on that axis).

    ``shape=None`` accepts any rectangular nesting (``ndim`` any). ``scalar_ok`` accepts a
    single number too (returned as a float).
    """

    shape: tuple[int | None, ...] | None = None
    finite: bool = True
    scalar_ok: bool = False
    min: float | None = None

    def describe(self) -> str:
        what = "finite numbers" if self.finite else "numbers (inf allowed, not nan)"
        if self.min is not None:
            what += f" >= {self.min:g}"
        text = (
            f"an array {_shape_text(self.shape)} of {what}" if self.shape else f"an array of {what}"
        )
        return text + (" or one number" if self.scalar_ok else "")

    def check(self, value: object, path: tuple[str, ...]) -> object:
        want = self.describe()
        if not isinstance(value, (list, tuple)):
            if self.scalar_ok and not isinstance(value, (list, tuple, dict)):
                v = _number(value, path, self.finite, want)
                if self.min is not None and v < self.min:
                    raise _fail(path, want, value)
                return v
            raise _fail(path, want, value)
        out = self._nested(value, 0, path, want)
        if self.shape is not None and len(self.shape) == 0:
            raise _fail(path, want, value)
        return out

    def _nested(self, value: object, axis: int, path: tuple[str, ...], want: str) -> object:
        if self.shape is not None and axis == len(self.shape):
            v = _number(value, path, self.finite, want)
            if self.min is not None and v < self.min:
                raise _fail(path, want, value)
            return v
        if not isinstance(value, (list, tuple)):
            if self.shape is None:
                v = _number(value, path, self.finite, want)
                if self.min is not None and v < self.min:
                    raise _fail(path, want, value)
                return v
            raise _fail(path, want, value)
        if (
            self.shape is not None
            and self.shape[axis] is not None
            and len(value) != self.shape[axis]
        ):
            raise ConfigError(
                f"{_where(path)} must be {want}, got {len(value)} entries on axis {axis}"
            )
        items = [self._nested(v, axis + 1, path, want) for v in value]
        if items:  # rectangular: every entry alike
            kinds = {isinstance(i, list) and len(i) for i in items}
            if len(kinds) != 1:
                raise ConfigError(f"{_where(path)} must be a rectangular array of numbers")
        return items


@dataclass(frozen=True)
class Passthrough(Spec):
    """Anything; returned unchanged (for sub-tables checked by their consumer)."""

    def describe(self) -> str:
        return "anything"

    def check(self, value: object, path: tuple[str, ...]) -> object:
        return value


@dataclass(frozen=True)
class Optional(Spec):
    """``spec`` or ``None`` (a key absent from the file is simply not returned)."""

    spec: Spec

    def describe(self) -> str:
        return self.spec.describe()

    def check(self, value: object, path: tuple[str, ...]) -> object:
        return None if value is None else self.spec.check(value, path)


@dataclass(frozen=True)
class Table(Spec):
    """A TOML table with the keys of ``fields``; unknown keys are errors (unless ``extra``)."""

    fields: Mapping[str, Spec] = field(default_factory=dict)
    required: tuple[str, ...] = ()
    extra: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "fields", types.MappingProxyType(dict(self.fields)))
        object.__setattr__(self, "required", tuple(self.required))

    def describe(self) -> str:
        return "a table"

    def check(self, value: object, path: tuple[str, ...]) -> dict:
        if not isinstance(value, dict):
            raise _fail(path, "a table", value)
        out: dict = {}
        for key, v in value.items():
            spec = self.fields.get(key)
            if spec is None:
                if self.extra:
                    out[key] = v
                    continue
                raise self._unknown(key, path)
            out[key] = spec.check(v, (*path, key))
        missing = [k for k in self.required if k not in value]
        if missing:
            where = f"[{'.'.join(path)}]" if path else "the document"
            raise ConfigError(f"{where} lacks the required key(s) {', '.join(missing)}")
        return out

    def _unknown(self, key: str, path: tuple[str, ...]) -> ConfigError:
        names = sorted(self.fields)
        close = difflib.get_close_matches(str(key), names, 1, 0.6)
        hint = f" (did you mean {close[0]}?)" if close else ""
        table = f"[{'.'.join(path)}] " if path else ""
        key = key if str(key).isidentifier() else _short(key)  # no newlines in a message
        return ConfigError(f"unknown key {table}{key}{hint}; allowed: {', '.join(names) or 'none'}")


@dataclass(frozen=True)
class ArrayOf(Spec):
    """A TOML array (``[[tables]]`` or a plain array) whose items match ``item``."""

    item: Spec
    min_len: int = 0
    max_len: int = 10_000

    def describe(self) -> str:
        return f"an array of {self.item.describe()}"

    def check(self, value: object, path: tuple[str, ...]) -> list:
        if not isinstance(value, (list, tuple)):
            raise _fail(path, self.describe(), value)
        if not self.min_len <= len(value) <= self.max_len:
            raise ConfigError(
                f"{_where(path)} must have {self.min_len} to {self.max_len} entries, "
                f"got {len(value)}"
            )
        last = path[-1] if path else "item"
        return [self.item.check(v, (*path[:-1], f"{last}[{i}]")) for i, v in enumerate(value)]


def validate(data: object, schema: Spec, *, source: str) -> object:
    """Check ``data`` (a parsed document) against ``schema``; one-line `ConfigError` if not.

    Parameters
    ----------
    data : object
        Usually the dict of `read_toml`.
    schema : Spec
        Usually a `Table`.
    source : str
        Starts every message (the file path, or ``"<vessel> observer defaults"``).

    Returns
    -------
    object
        The checked values (a new dict for a `Table`).
    """
    try:
        return schema.check(data, ())
    except ConfigError as exc:
        raise ConfigError(f"{source}: {exc}") from None
    except RecursionError:
        raise ConfigError(f"{source}: nested too deeply") from None


def load(path: str | os.PathLike[str], schema: Spec, *, what: str = "config file") -> dict:
    """Read a TOML file and validate it: ``validate(read_toml(path), schema, source=path)``."""
    return validate(read_toml(path, what=what), schema, source=f"{what} {path}")  # type: ignore[return-value]


# ------------------------------------------------------------------ dataclass-derived schemas
def _spec_of(tp: object) -> tuple[Spec, bool]:
    """(spec, optional) of a type annotation; unknown annotations pass through."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        rest = [a for a in args if a is not type(None)]
        if len(rest) == 1 and len(rest) < len(args):
            spec, _ = _spec_of(rest[0])
            return Optional(spec), True
        return Passthrough(), False
    if origin is typing.Literal:
        if all(isinstance(a, str) for a in args):
            return Str(choices=tuple(args)), False
        return Passthrough(), False
    if isinstance(tp, type) and dataclasses.is_dataclass(tp):
        return schema_from_dataclass(tp, required=()), False
    if tp is float:
        return Float(), False
    if tp is int:
        return Int(), False
    if tp is bool:
        return Bool(), False
    if tp is str:
        return Str(), False
    if getattr(tp, "__name__", "") == "ndarray":
        return FloatArray(), False
    if origin is tuple:
        if len(args) == 2 and args[1] is Ellipsis:
            inner, _ = _spec_of(args[0])
            if isinstance(inner, Float):
                return FloatArray(shape=(None,)), False
            if isinstance(inner, FloatArray) and inner.shape is not None:
                return FloatArray(shape=(None, *inner.shape)), False
            return ArrayOf(inner), False
        if args and all(a is float for a in args):
            return FloatArray(shape=(len(args),)), False
    return Passthrough(), False


def schema_from_dataclass(
    cls: type,
    *,
    required: Sequence[str] | None = None,
    overrides: Mapping[str, Spec] | None = None,
    exclude: Sequence[str] = (),
) -> Table:
    """A `Table` of a dataclass's fields, typed from its annotations.

    Parameters
    ----------
    cls : type
        A dataclass. ``float`` -> `Float`, ``int`` -> `Int`, ``bool`` -> `Bool`, ``str`` ->
        `Str`, ``Literal[...]`` of strings -> `Str` with choices, ``X | None`` ->
        `Optional`, ``numpy.ndarray`` -> `FloatArray`, ``tuple[float, ...]`` -> a vector,
        ``tuple[tuple[float, float], ...]`` -> an ``(n, 2)`` array, a nested dataclass -> its
        own `Table` (keys optional), ``tuple[Dataclass, ...]`` -> an array of such tables;
        anything else passes through to the dataclass's own validation.
    required : sequence of str, optional
        Required keys; default the fields without a default.
    overrides : mapping, optional
        Specs replacing those derived, or extra keys that are not fields.
    exclude : sequence of str
        Fields not accepted from a file.

    Returns
    -------
    Table
    """
    if not dataclasses.is_dataclass(cls):
        raise TypeError(f"{cls!r} is not a dataclass")
    hints = typing.get_type_hints(cls)
    specs: dict[str, Spec] = {}
    req: list[str] = []
    for f in dataclasses.fields(cls):
        if f.name in exclude or not f.init:
            continue
        specs[f.name] = _spec_of(hints.get(f.name, object))[0]
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            req.append(f.name)
    specs.update(overrides or {})
    return Table(specs, required=tuple(req if required is None else required))
