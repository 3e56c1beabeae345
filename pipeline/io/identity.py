"""The identity of an input recording, for the provenance of every result.

Examples
--------
>>> import os, tempfile
>>> f = os.path.join(tempfile.mkdtemp(), "a.tif")
>>> _ = open(f, "wb").write(b"0123")
>>> ident = input_identity(f, "tiff-stack", [f], 1, (1, 2, 2), "uint8")
>>> ident["size_bytes"], ident["sha256_bytes"], len(ident["sha256"])
(4, 4, 64)
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import RecordingError

__all__ = ["input_identity"]


def input_identity(path, fmt: str, files: Sequence, n_frames: int, shape, dtype) -> dict:
    """``path, format, n_frames, shape, dtype, n_files, size_bytes`` (sum over ``files``),
    ``mtime`` (latest), ``sha256`` (of the first MiB of the first file) and ``sha256_bytes``."""
    size = 0
    mtime = 0.0
    for f in files:
        try:
            st = os.stat(f)
        except OSError as exc:
            raise RecordingError(f, f"cannot be read: {exc.strerror or exc}") from None
        size += st.st_size
        mtime = max(mtime, st.st_mtime)
    h = hashlib.sha256()
    try:
        with open(files[0], "rb") as fh:
            h.update(fh.read(1 << 20))
    except OSError as exc:
        raise RecordingError(files[0], f"cannot be read: {exc.strerror or exc}") from None
    return {
        "path": str(Path(path).absolute()),
        "format": fmt,
        "n_frames": int(n_frames),
        "shape": [int(v) for v in shape],
        "dtype": np.dtype(dtype).name,
        "n_files": len(files),
        "size_bytes": size,
        "mtime": mtime,
        "sha256": h.hexdigest(),
        "sha256_bytes": min(1 << 20, os.path.getsize(files[0])),
    }
