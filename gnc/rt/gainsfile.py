"""The gains file on the run-time side: its schema, and whether a compiled library holds it.

A gains file (written by ``gnc design``, read by `gnc.design.load_gains`; format in
`gnc.design.gains`) goes into a vessel library at build time (``gnc codegen --gains FILE``):
the gains are folded into the generated C as constants, the bundle's manifest keeps the
complete gains as TOML text (``meta["gains_toml"]``) and the SHA-256 of the file they came
from (``meta["gains_file_sha256"]``, ``None`` for gains designed on the fly). A vessel
cannot rebuild, so ``gnc hardware run --bundle LIB --gains FILE`` only checks that the library
holds the file's gains (`check_library_gains`) and refuses otherwise.

Standard library, `gnc.rt.configfile` and `gnc.rt.runtime` only (no CasADi, no SciPy): it runs
on the vessel's NumPy-only install.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping

from gnc.errors import SafetyError
from gnc.rt import configfile as cf
from gnc.rt.runtime import file_sha256

__all__ = ["SCHEMA", "SECTIONS", "check_library_gains", "gains_difference", "read_gains_file"]

_M33 = cf.FloatArray((3, 3))
_V3_OR_1 = cf.FloatArray((3,), scalar_ok=True)
_V3_OR_1_INF = cf.FloatArray((3,), scalar_ok=True, finite=False)
#: Schema of a gains file (`gnc.design.gains`); sections optional, keys strict.
SCHEMA = cf.Table(
    {
        "vessel": cf.Str(),
        "controller_rate_hz": cf.Float(min=0.0, exclusive_min=True),
        "source": cf.Str(),
        "velocity": cf.Table(
            {"method": cf.Str(), "K_p": _M33, "K_i": _M33}, required=("K_p", "K_i")
        ),
        "dp": cf.Table(
            {"method": cf.Str(), "K_p": _M33, "K_d": _M33, "K_i": _M33},
            required=("K_p", "K_d", "K_i"),
        ),
        "ref_filter": cf.Table(
            {"omega": _V3_OR_1, "delta": _V3_OR_1, "v_max": _V3_OR_1_INF, "a_max": _V3_OR_1_INF},
            required=("omega",),
        ),
        "los": cf.Table(
            {k: cf.Float(min=0.0) for k in ("lookahead", "sigma", "k_psi", "r_max")},
            required=("lookahead",),
        ),
    },
    required=("vessel",),
)
#: The gain sections of a file, in file order.
SECTIONS = ("velocity", "dp", "ref_filter", "los")
#: Values a present section takes for a key it leaves out (`gnc.design.gains` dataclasses).
_KEY_DEFAULTS = {
    "ref_filter": {"delta": 1.0, "v_max": math.inf, "a_max": math.inf},
    "los": {"sigma": 0.1, "k_psi": 0.5, "r_max": 0.3},
}
_NUMERIC = {
    "velocity": ("K_p", "K_i"),
    "dp": ("K_p", "K_d", "K_i"),
    "ref_filter": ("omega", "delta", "v_max", "a_max"),
    "los": ("lookahead", "sigma", "k_psi", "r_max"),
}


def read_gains_file(path: str | os.PathLike[str]) -> dict:
    """Read a gains file strictly (`gnc.rt.configfile`); return the checked document.

    Raises
    ------
    gnc.errors.ConfigError
        Unreadable file, unknown key (with the nearest valid one), wrong type or shape; one
        line naming the file and the key.
    """
    return cf.load(path, SCHEMA, what="gains file")


def _flat(value: object, n: int) -> list[float]:
    """A scalar broadcast to ``n`` entries, or a (nested) list flattened."""
    if isinstance(value, (int, float)):
        return [float(value)] * n
    out: list[float] = []
    for v in value:  # type: ignore[union-attr]
        out.extend(_flat(v, 1) if isinstance(v, (int, float)) else _flat(v, 0))
    return out


def _close(a: list[float], b: list[float]) -> bool:
    if len(a) != len(b):
        return False
    return all(x == y or math.isclose(x, y, rel_tol=1e-12) for x, y in zip(a, b, strict=True))


def gains_difference(file_doc: Mapping, library_doc: Mapping) -> str | None:
    """The first gain a file sets that the library holds differently (``None``: all equal).

    Parameters
    ----------
    file_doc : Mapping
        A gains file as read by `read_gains_file`.
    library_doc : Mapping
        The library's complete gains (``meta["gains_toml"]``, parsed and checked the same way).

    Returns
    -------
    str or None
        ``"[dp] K_p differs"`` (the first differing key, or ``controller_rate_hz``), or a
        note naming the sections the file leaves out (their values are the design defaults of
        the build machine and cannot be compared here); ``None`` if every value is equal.
    """
    rate_f = float(file_doc.get("controller_rate_hz", library_doc.get("controller_rate_hz", 0)))
    if not _close([rate_f], [float(library_doc.get("controller_rate_hz", math.nan))]):
        return "controller_rate_hz differs"
    for section in SECTIONS:
        if section not in file_doc:
            continue
        mine = {**_KEY_DEFAULTS.get(section, {}), **file_doc[section]}
        theirs = library_doc.get(section, {})
        for key in _NUMERIC[section]:
            n = 9 if section in ("velocity", "dp") else (3 if section == "ref_filter" else 1)
            if key not in theirs or not _close(_flat(mine[key], n), _flat(theirs[key], n)):
                return f"[{section}] {key} differs"
    missing = [s for s in SECTIONS if s not in file_doc]
    if missing:
        return f"the file lacks [{'], ['.join(missing)}] (design defaults, not comparable here)"
    return None


def check_library_gains(
    path: str | os.PathLike[str],
    *,
    vessel: str,
    gains_toml: str | None,
    gains_sha256: str | None,
    library: str,
) -> str:
    """Refuse a library that does not hold the gains of a gains file; return the file's SHA-256.

    The library holds the file when its manifest records the file's SHA-256, or when every
    gain of the file equals the library's (the same gains in a reformatted file).

    Parameters
    ----------
    path : path-like
        The gains file given with ``--gains``.
    vessel : str
        The library's vessel (``meta["vessel"]``).
    gains_toml, gains_sha256 : str or None
        The library's ``meta["gains_toml"]`` and ``meta["gains_file_sha256"]``.
    library : str
        The library, for the message.

    Raises
    ------
    gnc.errors.ConfigError
        The file is unreadable or breaks the schema.
    gnc.errors.SafetyError
        The file is for another vessel, or the library's gains differ (one line: the key that
        differs, both hashes, and how to rebuild).
    """
    doc = read_gains_file(path)
    if doc["vessel"] != vessel:
        raise SafetyError(f"gains file {path} is for {doc['vessel']!r}, the library for {vessel!r}")
    sha = file_sha256(path)
    if gains_sha256 == sha:
        return sha
    if not gains_toml:
        raise SafetyError(f"library {library} records no gains; cannot check gains file {path}")
    source = f"library {library} gains"
    held = cf.validate(cf.parse_toml(gains_toml, source=source), SCHEMA, source=source)
    diff = gains_difference(doc, held)  # type: ignore[arg-type]
    if diff is None:
        return sha
    built = f"gains file sha256 {gains_sha256[:12]}" if gains_sha256 else "the default gains"
    raise SafetyError(
        f"library {library} holds {built}, not those of {path} (sha256 {sha[:12]}): {diff}; "
        f"rebuild it with gnc codegen --gains {path} and copy it to the vessel"
    )
