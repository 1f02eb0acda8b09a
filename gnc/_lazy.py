"""Lazy public names of a package (PEP 562): each name is imported from its module on first use.

A package whose ``__init__`` would otherwise import heavy modules (CasADi, SciPy) keeps its
public names this way, so that importing one NumPy-only submodule does not pull in the rest.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_names"]


def lazy_names(
    package: str, homes: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The module-level ``__getattr__`` and ``__dir__`` of a package with lazy names.

    Parameters
    ----------
    package : str
        The package's ``__name__``.
    homes : mapping of str to str
        Public name -> the module that defines it (a submodule's own name maps to the
        submodule, whose value is then the module itself).

    Returns
    -------
    (__getattr__, __dir__)
        Assign both in the package: ``__getattr__, __dir__ = lazy_names(__name__, HOMES)``.
        A resolved name is stored in the package, so the import happens once.
    """

    def getattr_(name: str) -> Any:
        home = homes.get(name)
        if home is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        module = importlib.import_module(home)
        value = module if home == f"{package}.{name}" else getattr(module, name)
        setattr(sys.modules[package], name, value)
        return value

    def dir_() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(homes))

    return getattr_, dir_
