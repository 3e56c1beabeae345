"""The exceptions detwave raises for bad input.

Every error a user can cause is a subclass of :class:`DetwaveError`. Each
carries the file (or parameter) it is about, so the command line can print one
line ``detwave: error: <file>: <problem>`` and exit with status 2.
"""
from __future__ import annotations

import contextlib
import os
import warnings
from typing import Iterator

__all__ = [
    "DetwaveError",
    "RecordingError",
    "MetadataError",
    "ConfigError",
    "AnalysisError",
    "OutputError",
    "ParameterError",
    "DetwaveWarning",
    "ResourceError",
    "escape_for_message",
    "EXCERPT_CHARS",
    "collect_warnings",
]


class DetwaveError(Exception):
    """Base class of every error caused by the user's input.

    Parameters
    ----------
    where : str or os.PathLike or None
        The file, folder or parameter the problem is about.
    problem : str
        One sentence saying what is wrong (and, where it helps, what to do).
    """

    def __init__(self, where: "str | os.PathLike[str] | None", problem: str):
        self.where = None if where is None else os.fspath(where)
        self.problem = problem
        super().__init__(self.one_line())

    def __reduce__(self):
        # (where, problem), not the one-line message: the error survives pickling
        # (a worker process or a dask worker sends it back)
        return (type(self), (self.where, self.problem))

    def one_line(self) -> str:
        text = " ".join(str(self.problem).split())
        return f"{self.where}: {text}" if self.where else text


class RecordingError(DetwaveError):
    """A recording cannot be opened or read (missing, truncated, wrong format...)."""


class MetadataError(DetwaveError):
    """A physical quantity (pixel size, frame interval, ...) is missing or invalid."""


class ConfigError(DetwaveError):
    """A configuration file (``recording.toml``) or an input table is malformed."""


class AnalysisError(DetwaveError):
    """The analysis cannot proceed: e.g. no contact strip was found."""


class OutputError(DetwaveError):
    """The output location cannot be used (exists without --force, not writable)."""


class ParameterError(DetwaveError, ValueError):
    """A numeric parameter is out of its valid range (zero, negative, NaN, absurd)."""


class DetwaveWarning(UserWarning):
    """Something the analysis could work around but the user should check.

    Raised with :func:`warnings.warn` by any stage (readers, force trace,
    measurement, link). :func:`pipeline.analyze` records every one of them in
    ``summary.json["warnings"]`` (one line each, naming the flag or key to
    check), prints them and shows them in the report; the result is still
    written.
    """


#: the longest excerpt of a user's value (a TOML value, a CSV token, a path) an error quotes
EXCERPT_CHARS = 80


def escape_for_message(value: object, *, limit: int = EXCERPT_CHARS) -> str:
    """``value`` as text safe for a one-line message: bounded and with control characters escaped.

    Newlines, tabs, ANSI/OSC escape sequences and every other C0/C1 control or
    unpaired surrogate (an undecodable byte of a file name) become ``\\n``,
    ``\\x1b``, ``\\udcxx``... so nothing reaches the terminal raw; text longer
    than ``limit`` characters is cut in its middle with ``…`` and its length.

    Examples
    --------
    >>> escape_for_message("a\\nb\\x1b[31m")
    'a\\\\nb\\\\x1b[31m'
    >>> escape_for_message("x" * 100, limit=10)
    'xxxx…(100 characters)…xx'
    """
    text = value if isinstance(value, str) else str(value)
    if len(text) > limit:
        head = max(1, (limit * 2) // 5)
        tail = max(1, limit // 5)
        text = f"{text[:head]}…({len(text)} characters)…{text[-tail:]}"
    out = []
    for ch in text:
        code = ord(ch)
        if ch == "\\":
            out.append(ch)
        elif code < 0x20 or 0x7F <= code < 0xA0 or 0xD800 <= code < 0xE000 or ch in "\u2028\u2029":
            out.append(ch.encode("unicode_escape", "backslashreplace").decode("ascii")
                       if not 0xD800 <= code < 0xE000 else f"\\u{code:04x}")
        else:
            out.append(ch)
    return "".join(out)


class ResourceError(DetwaveError):
    """The machine, not the input, stopped the analysis: disk full, memory, a killed worker, a limit.

    The message names the resource, what was being done and what to try
    (``--workers 1``, another disk, a higher ``ulimit -v``).
    """


@contextlib.contextmanager
def collect_warnings() -> Iterator[list[str]]:
    """Record every :class:`DetwaveWarning` raised inside the block, once each, in order.

    Other warnings are shown as usual. Yields the list the messages are appended to.

    Examples
    --------
    >>> with collect_warnings() as seen:
    ...     warnings.warn("check --v0-mm-s", DetwaveWarning)
    ...     warnings.warn("check --v0-mm-s", DetwaveWarning)
    >>> seen
    ['check --v0-mm-s']
    """
    seen: list[str] = []
    with warnings.catch_warnings():
        warnings.simplefilter("always", DetwaveWarning)
        shown = warnings.showwarning

        def hook(message, category, filename, lineno, file=None, line=None):
            if isinstance(category, type) and issubclass(category, DetwaveWarning):
                text = " ".join(str(message).split())
                if text not in seen:
                    seen.append(text)
            else:
                shown(message, category, filename, lineno, file, line)

        warnings.showwarning = hook
        yield seen
