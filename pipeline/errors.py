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
