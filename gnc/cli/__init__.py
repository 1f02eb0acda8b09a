"""The ``gnc`` console command.

Each sub-command lives in its own module of this package and exposes
``register(subparsers) -> None``, which adds its parser and sets ``func`` (a callable taking
the parsed namespace and returning an exit code). Modules are discovered, so adding a
sub-command means adding a module.

A vessel install (``pip install 'basin-gnc[vessel]'``: NumPy, no build side) has the
commands that run a compiled library (``vessels``, ``hardware``); a command that needs the
``design`` extra (CasADi, SciPy, ...) says so in one line and exits with 2, whether its module
cannot be imported (it is then listed with a placeholder parser) or it reaches a design
package while running.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys
from collections.abc import Sequence

from gnc.errors import DependencyError, GncError

__all__ = ["DESIGN_MODULES", "build_parser", "design_module_missing", "main"]

#: Import names of the ``design`` extra's packages (pyproject.toml ``[project.optional-
#: dependencies] design``): absent on a vessel install.
DESIGN_MODULES = frozenset(
    {"casadi", "scipy", "control", "cvxpy", "clarabel", "matplotlib", "tqdm"}
)
_INSTALL_DESIGN = "pip install 'basin-gnc[design]'"


def design_module_missing(exc: ImportError) -> str | None:
    """The design-extra package whose absence raised ``exc``, or None for any other import
    error (a missing module of gnc itself is a bug and keeps its traceback)."""
    if isinstance(exc, DependencyError) or not isinstance(exc, ModuleNotFoundError):
        return None
    top = (exc.name or "").partition(".")[0]
    return top if top in DESIGN_MODULES else None


def _needs_design(command: str, module: str) -> DependencyError:
    return DependencyError(
        f"'gnc {command}' needs {module} (the design extra, not part of a vessel install): "
        f"{_INSTALL_DESIGN}"
    )


def _register_unavailable(sub: argparse._SubParsersAction, command: str, module: str) -> None:
    """A parser for a command whose module needs a missing design package: it takes any
    arguments (``--help`` included) and fails with the one-line `_needs_design` error."""
    p = sub.add_parser(command, add_help=False, help=f"(needs the design extra: {_INSTALL_DESIGN})")

    def fail(args: argparse.Namespace) -> int:
        raise _needs_design(command, module)

    p.set_defaults(func=fail, _accepts_any=True)


def build_parser() -> argparse.ArgumentParser:
    """The top-level parser with every discovered sub-command."""
    parser = argparse.ArgumentParser(
        prog="gnc", description="Guidance, navigation and control for marine surface vessels."
    )
    parser.add_argument("-v", "--verbose", action="store_true", help="log at INFO level")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda i: i.name):
        if info.name.startswith("_"):
            continue
        try:
            module = importlib.import_module(f"{__name__}.{info.name}")
        except ImportError as exc:
            missing = design_module_missing(exc)
            if missing is None:
                raise
            _register_unavailable(sub, info.name, missing)
            continue
        module.register(sub)
    return parser


def _one_line(exc: BaseException) -> str:
    lines = str(exc).strip().splitlines() or [type(exc).__name__]
    more = " (details with -v)" if len(lines) > 1 else ""
    return lines[0] + more


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``gnc`` command; returns the process exit code.

    User errors never end in a traceback: a `gnc.errors.GncError` (bad value, bad file,
    refused library, budget exceeded), an operating-system error on a path the user gave
    (missing, a directory, not writable), or running out of memory prints one line
    ``gnc: error: ...`` and returns 2, and so does a command that needs a package of the
    ``design`` extra absent from a vessel install (the line names the extra); Ctrl-C returns
    130. Anything else is a bug and keeps its traceback.
    """
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra and not getattr(args, "_accepts_any", False):
        parser.error(f"unrecognized arguments: {' '.join(extra)}")  # as parse_args does
    logging.basicConfig(
        level=logging.INFO if args.verbose else logging.WARNING,
        format="%(levelname)s %(name)s: %(message)s",
    )
    try:
        return int(args.func(args) or 0)
    except GncError as exc:
        text = str(exc) if args.verbose else _one_line(exc)
        print(f"gnc: error: {text}", file=sys.stderr)
        return 2
    except ImportError as exc:
        missing = design_module_missing(exc)
        if missing is None:
            raise
        print(f"gnc: error: {_needs_design(args.command, missing)}", file=sys.stderr)
        return 2
    except OSError as exc:
        where = f" {exc.filename}" if getattr(exc, "filename", None) else ""
        print(f"gnc: error: cannot access{where}: {exc.strerror or exc}", file=sys.stderr)
        return 2
    except MemoryError:
        print("gnc: error: out of memory (shorten the run or raise the step)", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("gnc: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
