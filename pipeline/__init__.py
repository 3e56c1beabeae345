"""detwave's measurement pipeline: recordings -> masks -> space-time -> waves -> slip -> theory -> report.

Public names are imported lazily so that ``import pipeline`` stays cheap and a
reader can see here where each one lives.
"""
from __future__ import annotations

import importlib

from ._version import __version__

_LAZY = {
    "open_recording": "pipeline.io",
    "Recording": "pipeline.io",
    "analyze": "pipeline.analysis",
    "Result": "pipeline.result",
    "synth": "pipeline.synth",
    "errors": "pipeline.errors",
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name: str):
    if name in _LAZY:
        module = importlib.import_module(_LAZY[name])
        # 'synth' and 'errors' are modules; the rest are attributes of their module
        return module if module.__name__ == f"pipeline.{name}" else getattr(module, name)
    raise AttributeError(f"module 'pipeline' has no attribute {name!r}")
