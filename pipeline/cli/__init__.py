"""The ``detwave`` command line.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable
taking the parsed arguments and returning an exit status. This module only
dispatches and turns user errors into one line on stderr and exit status 2.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import Sequence

from .._version import __version__
from ..errors import DetwaveError

SUBCOMMAND_MODULES = ("analyze", "synth", "theory", "batch")

EXIT_USAGE = 2


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="detwave",
        description="Measure detachment waves in high-speed recordings of a soft sliding contact "
        "and check them against elastodynamic theory.",
    )
    parser.add_argument("--version", action="version", version=f"detwave {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an error")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    subparsers.required = True
    for name in SUBCOMMAND_MODULES:
        importlib.import_module(f"{__name__}.{name}").register(subparsers)
    return parser


EXIT_FAILURE = 1


def _raised_by_theory_checks(exc: BaseException) -> bool:
    """Whether a ValueError comes from the theory package's parameter validation."""
    tb = exc.__traceback__
    last = None
    while tb is not None:
        last = tb
        tb = tb.tb_next
    if last is None:
        return False
    theory_dir = os.path.dirname(importlib.import_module("theory").__file__)
    return os.path.dirname(os.path.abspath(last.tb_frame.f_code.co_filename)) == theory_dir


def _internal_error(exc: BaseException) -> int:
    message = " ".join(str(exc).split()) or type(exc).__name__
    print(f"detwave: internal error: {type(exc).__name__}: {message} "
          "(this is a bug in detwave; rerun with --debug for the traceback and please report it)",
          file=sys.stderr)
    return EXIT_FAILURE


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``detwave``; returns the exit status (0 success, 1 failure or internal error, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    debug = getattr(args, "debug", False)
    try:
        status = args.func(args)
    except DetwaveError as exc:
        if debug:
            raise
        print(f"detwave: error: {exc.one_line()}", file=sys.stderr)
        return EXIT_USAGE
    except ValueError as exc:
        if debug:
            raise
        if _raised_by_theory_checks(exc):  # theory rejects out-of-range parameters with ValueError
            print(f"detwave: error: {' '.join(str(exc).split())}", file=sys.stderr)
            return EXIT_USAGE
        return _internal_error(exc)
    except Exception as exc:  # a bug, not the user's input: say so in one line
        if debug:
            raise
        return _internal_error(exc)
    except KeyboardInterrupt:
        print("detwave: interrupted", file=sys.stderr)
        return 130
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
