"""The ``detwave`` command line.

Each subcommand lives in its own module of this package and exposes
``register(subparsers)``, which adds its parser and sets ``func`` to a callable
taking the parsed arguments and returning an exit status. This module only
dispatches and turns user errors into one line on stderr and exit status 2:
a bad flag or value (argparse's usage errors too), a bad input file, and the
failures of the machine (disk full, a name too long, out of memory, a worker
killed, a parameter the theory cannot evaluate), each named as such. Every
line is escaped (no newline or terminal escape of a file name reaches the
terminal raw).
"""
from __future__ import annotations

import argparse
import errno
import importlib
import os
import shutil
import sys
from typing import Sequence

from .._version import __version__
from ..errors import DetwaveError, ResourceError, escape_for_message

SUBCOMMAND_MODULES = ("analyze", "synth", "theory", "batch", "view")

EXIT_USAGE = 2


#: the longest error line printed (a path may be long; nothing is unbounded)
_MAX_LINE = 2000


class _Parser(argparse.ArgumentParser):
    """argparse with one-line usage errors; it records the options that take a value."""

    value_options: set[str] = set()

    def add_argument(self, *args, **kwargs):
        action = super().add_argument(*args, **kwargs)
        if action.option_strings and action.nargs != 0:
            _Parser.value_options.update(action.option_strings)
        return action

    def error(self, message: str):  # noqa: D401 - argparse's API
        message += _did_you_mean(message, _all_options(self))
        line = escape_for_message(f"{self.prog}: {message} (see '{self.prog} --help')", limit=_MAX_LINE)
        self.exit(EXIT_USAGE, f"detwave: error: {line.removeprefix('detwave: ')}\n")


def _all_options(parser: argparse.ArgumentParser) -> set[str]:
    """Every option string of a parser and of its subcommands' parsers."""
    out: set[str] = set()
    for action in parser._actions:   # argparse keeps them there (groups included)
        out.update(action.option_strings)
        for sub in (getattr(action, "choices", None) or {}).values() if isinstance(
                getattr(action, "choices", None), dict) else ():
            out |= _all_options(sub)
    return out


def _did_you_mean(message: str, options: set[str]) -> str:
    """", did you mean --x?" for each unrecognised option close to a known one ('' if none)."""
    import difflib

    if not message.startswith("unrecognized arguments:"):
        return ""
    known = sorted(o for o in options if o.startswith("--"))
    hints = []
    for token in message.split(":", 1)[1].split():
        flag = token.split("=", 1)[0]
        close = difflib.get_close_matches(flag, known, n=1, cutoff=0.7) if flag.startswith("--") else []
        if close:
            hints.append(f"{flag}: did you mean {close[0]}?")
    return ("; " + "; ".join(hints)) if hints else ""


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _join_negative_values(argv: Sequence[str]) -> list[str]:
    """``--v0-mm-s -1e3`` -> ``--v0-mm-s=-1e3``: argparse takes ``-1e3`` and ``-inf`` for options."""
    out: list[str] = []
    args = list(argv)
    i = 0
    while i < len(args):
        tok = args[i]
        if (tok in _Parser.value_options and i + 1 < len(args) and args[i + 1].startswith("-")
                and _is_number(args[i + 1])):
            out.append(f"{tok}={args[i + 1]}")
            i += 2
            continue
        if tok == "--":
            out.extend(args[i:])
            break
        out.append(tok)
        i += 1
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="detwave",
        description="Measure detachment waves in high-speed recordings of a soft sliding contact "
        "and check them against elastodynamic theory.",
    )
    parser.add_argument("--version", action="version", version=f"detwave {__version__}")
    parser.add_argument("--debug", action="store_true", help="show the full traceback of an error")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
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
    message = escape_for_message(" ".join(str(exc).split()) or type(exc).__name__, limit=_MAX_LINE)
    print(f"detwave: internal error: {type(exc).__name__}: {message} "
          "(this is a bug in detwave; rerun with --debug for the traceback and please report it)",
          file=sys.stderr)
    return EXIT_FAILURE


def _free_space(path: str | None) -> str:
    folder = os.path.dirname(os.path.abspath(path)) if path else os.getcwd()
    while folder and not os.path.isdir(folder):
        folder = os.path.dirname(folder)
    try:
        free = shutil.disk_usage(folder).free
    except OSError:
        return ""
    return f"; {free / 2**20:.1f} MiB free there"


#: how a C library (the dynamic loader, OpenCV, OpenBLAS) says it ran out of memory
_OUT_OF_MEMORY_WORDS = ("failed to map segment", "Cannot allocate memory", "Failed to allocate",
                        "OutOfMemoryError", "Memory allocation still failed")


def environment_error(exc: BaseException) -> ResourceError | None:
    """The failure of the machine behind ``exc``, as a one-line ResourceError (None: not one)."""
    from concurrent.futures.process import BrokenProcessPool

    if isinstance(exc, BrokenProcessPool):
        return ResourceError("--workers", "a worker process died (killed by the system, most often for "
                             "lack of memory); rerun with --workers 1")
    text = str(exc)
    if isinstance(exc, MemoryError) or any(w in text for w in _OUT_OF_MEMORY_WORDS):
        return ResourceError("memory", "not enough memory for this recording (see 'ulimit -v' and the "
                             "free memory); rerun with --workers 1, or on a machine with more memory")
    if isinstance(exc, RecursionError):
        return ResourceError("input", "an input nests too deeply to be read (a TOML array or table "
                             "nested thousands of levels)")
    if isinstance(exc, ArithmeticError) and _raised_by_theory_checks(exc):
        return ResourceError("parameters", f"the theory cannot be evaluated at these parameters "
                             f"({type(exc).__name__}: {' '.join(str(exc).split())}); check --v0-mm-s, --nu "
                             "and --sigma-r-over-g")
    if isinstance(exc, OSError) and exc.errno is not None:
        where = exc.filename if exc.filename is not None else "output"
        if exc.errno in (errno.ENOSPC, getattr(errno, "EDQUOT", -1)):
            what = "no space left on the device" if exc.errno == errno.ENOSPC else "disk quota exceeded"
            return ResourceError(where, f"{what} while writing it{_free_space(exc.filename)}; nothing "
                                 "was replaced: free some space or choose another --out")
        if exc.errno == errno.ENAMETOOLONG:
            return ResourceError(where, "the name is too long for the file system: choose a shorter --out")
        if exc.errno == errno.EROFS:
            return ResourceError(where, "is on a read-only file system: choose another --out")
        if exc.errno in (errno.EACCES, errno.EPERM):
            return ResourceError(where, "permission denied")
        if exc.errno == errno.EMFILE:
            return ResourceError(where, "too many open files (see 'ulimit -n')")
    return None


def _print_error(exc: DetwaveError) -> int:
    line = escape_for_message(exc.one_line(), limit=_MAX_LINE)
    print(f"detwave: error: {line}", file=sys.stderr)
    return EXIT_USAGE


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``detwave``; returns the exit status (0 success, 1 failure or internal error, 2 bad input
    or a failure of the machine named as such)."""
    from ..parallel import limit_threads_for_address_space

    try:
        limit_threads_for_address_space()      # before numpy/scipy are imported
    except DetwaveError as exc:
        return _print_error(exc)
    parser = build_parser()
    args = parser.parse_args(_join_negative_values(sys.argv[1:] if argv is None else argv))
    debug = getattr(args, "debug", False)
    try:
        status = args.func(args)
    except DetwaveError as exc:
        if debug:
            raise
        return _print_error(exc)
    except BrokenPipeError:
        # the reader of the output went away (`detwave theory existence | head`): not an error;
        # the rest of the output goes nowhere, so the interpreter's final flush does not fail again
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except ValueError as exc:
        if debug:
            raise
        if _raised_by_theory_checks(exc):  # theory rejects out-of-range parameters with ValueError
            print(f"detwave: error: {escape_for_message(' '.join(str(exc).split()), limit=_MAX_LINE)}",
                  file=sys.stderr)
            return EXIT_USAGE
        return _internal_error(exc)
    except Exception as exc:  # a bug, or the machine: say which in one line
        if debug:
            raise
        env = environment_error(exc)
        return _print_error(env) if env is not None else _internal_error(exc)
    except KeyboardInterrupt:
        print("detwave: interrupted", file=sys.stderr)
        return 130
    return int(status or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
