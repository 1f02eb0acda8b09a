"""The ``gnc`` console command.

Each sub-command lives in its own module of this package and exposes
``register(subparsers) -> None``, which adds its parser and sets ``func`` (a callable taking
the parsed namespace and returning an exit code). Modules are discovered, so adding a
sub-command means adding a module.
"""

from __future__ import annotations

import argparse
import importlib
import logging
import pkgutil
import sys
from collections.abc import Sequence

from gnc.errors import GncError

__all__ = ["build_parser", "main"]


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
        module = importlib.import_module(f"{__name__}.{info.name}")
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
    ``gnc: error: ...`` and returns 2; Ctrl-C returns 130. Anything else is a bug and keeps
    its traceback.
    """
    args = build_parser().parse_args(argv)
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
