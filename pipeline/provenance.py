"""Provenance of a result: software versions, input identity, command line.

Everything here is deterministic for a given installation and input, except
what :func:`run_info` returns (dates, host, command line, timings), which
:mod:`pipeline.analysis` keeps under the single ``"run"`` key of
``summary.json`` so that reproducibility checks can drop it.

Examples
--------
>>> info = software_versions()
>>> sorted(info)[:2]
['detwave', 'matplotlib']
"""
from __future__ import annotations

import datetime as _dt
import platform
import re
import sys
from importlib import metadata
from typing import Any, Sequence

from ._version import __version__

__all__ = ["software_versions", "run_info", "utc_now", "json_paths_lossless", "text_paths_visible"]

# distribution names of what detwave's results depend on
_DEPENDENCIES = (
    "numpy",
    "scipy",
    "scikit-image",
    "opencv-python-headless",
    "pandas",
    "tifffile",
    "matplotlib",
    "tqdm",
)


def _dist_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


def software_versions() -> dict[str, Any]:
    """Versions of detwave, Python and every dependency (None if not installed)."""
    out: dict[str, Any] = {
        "detwave": __version__,
        "python": platform.python_version(),
        "python_implementation": platform.python_implementation(),
        "platform": platform.system().lower(),
    }
    for name in _DEPENDENCIES:
        out[name] = _dist_version(name)
    return dict(sorted(out.items()))


def utc_now() -> str:
    """The current UTC time as ISO 8601 with seconds."""
    return _dt.datetime.now(_dt.timezone.utc).replace(microsecond=0).isoformat()


def run_info(argv: Sequence[str] | None = None) -> dict[str, Any]:
    """What is specific to this run: command line, host, start date."""
    return {
        "command_line": list(sys.argv if argv is None else argv),
        "host": platform.node(),
        "started_utc": utc_now(),
    }


# a byte of a file name that is not UTF-8 is, in Python, a lone surrogate U+DC80..U+DCFF
# (os.fsdecode's 'surrogateescape'); UTF-8 text cannot hold it
_LONE_SURROGATE = re.compile("[\udc80-\udcff]")


def json_paths_lossless(text: str) -> str:
    """JSON text whose file names keep their non-UTF-8 bytes, as valid UTF-8.

    Each undecodable byte ``XX`` of a path (a Latin-1 ``Jänner`` is ``J\\xe4nner``
    on disk) is written as the JSON escape ``\\udcXX``; ``json.loads`` gives the
    same string back and ``os.fsencode`` the exact bytes of the name.

    Examples
    --------
    >>> import json, os
    >>> name = os.fsdecode(b"J\\xe4nner")
    >>> text = json_paths_lossless(json.dumps({"path": name}, ensure_ascii=False))
    >>> text
    '{"path": "J\\\\udce4nner"}'
    >>> os.fsencode(json.loads(text)["path"])
    b'J\\xe4nner'
    """
    return _LONE_SURROGATE.sub(lambda m: f"\\u{ord(m.group()):04x}", text)


def text_paths_visible(text: str) -> str:
    """Text (HTML, CSV, a terminal line) with each non-UTF-8 byte of a path shown as ``\\xXX``.

    Examples
    --------
    >>> import os
    >>> text_paths_visible(os.fsdecode(b"J\\xe4nner/run.tif"))
    'J\\\\xe4nner/run.tif'
    """
    return _LONE_SURROGATE.sub(lambda m: f"\\x{ord(m.group()) - 0xDC00:02x}", text)
