"""tifffile's log warnings kept out of the terminal while detwave scans a file.

tifffile logs what it finds odd in a file; detwave's own error or warning says it
in one line naming the file, so the log records are collected instead of printed.

Examples
--------
>>> import logging
>>> with quiet_tifffile() as seen:
...     logging.getLogger("tifffile").warning("odd tag")
>>> seen.messages
['odd tag']
"""
from __future__ import annotations

import contextlib
import logging

__all__ = ["TiffLogCollector", "quiet_tifffile"]


class TiffLogCollector(logging.Filter):
    """Swallow tifffile's log warnings while scanning: our error says it in one line."""

    def __init__(self) -> None:
        super().__init__()
        self.messages: list[str] = []

    def filter(self, record: logging.LogRecord) -> bool:
        self.messages.append(record.getMessage())
        return False


@contextlib.contextmanager
def quiet_tifffile():
    """Collect (do not print) tifffile's log records while the block runs; yields the collector."""
    log = logging.getLogger("tifffile")
    flt = TiffLogCollector()
    log.addFilter(flt)
    try:
        yield flt
    finally:
        log.removeFilter(flt)
