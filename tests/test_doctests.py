"""Every docstring example of the package runs (STYLE: examples that run as doctests)."""

from __future__ import annotations

import doctest
import importlib
import pkgutil

import pytest

import gnc


def _modules() -> list[str]:
    names = []
    for pkg in (gnc,):
        names.append(pkg.__name__)
        for info in pkgutil.walk_packages(pkg.__path__, prefix=pkg.__name__ + "."):
            if not info.name.rsplit(".", 1)[-1].startswith("__"):
                names.append(info.name)
    return sorted(names)


@pytest.mark.parametrize("name", _modules())
def test_docstring_examples(name: str) -> None:
    module = importlib.import_module(name)
    result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    assert result.failed == 0, f"{result.failed} doctest(s) failed in {name}"
