"""JSON-ready values for summary.json and the report.

``to_jsonable`` turns numpy/pandas scalars, arrays, paths and non-finite floats
into plain JSON types (NaN and inf become null); ``dumps_json`` writes the
project's JSON text (indented, UTF-8, file-name bytes kept as escapes).

Examples
--------
>>> import numpy as np
>>> to_jsonable({"c": np.float64(0.05), "dx": float("nan"), "ids": np.arange(2)})
{'c': 0.05, 'dx': None, 'ids': [0, 1]}
"""
from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

__all__ = ["to_jsonable", "dumps_json"]


def to_jsonable(obj: Any) -> Any:
    """Plain JSON types; NaN/inf become None; numpy and pandas scalars unwrapped."""
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return [to_jsonable(v) for v in obj.tolist()]
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if obj is None or isinstance(obj, str):
        return obj
    if obj is pd.NA or obj is pd.NaT:
        return None
    if isinstance(obj, (Path, os.PathLike)):
        return os.fspath(obj)
    if hasattr(obj, "isoformat"):
        return obj.isoformat()
    return str(obj)


def dumps_json(obj: Any) -> str:
    from .provenance import json_paths_lossless  # non-UTF-8 bytes of file names as \udcXX escapes

    return json_paths_lossless(json.dumps(to_jsonable(obj), indent=2, ensure_ascii=False, allow_nan=False)) + "\n"
