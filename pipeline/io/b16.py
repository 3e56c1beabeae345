"""PCO ``.b16`` files: one frame per file behind a small binary header.

Header layout (little-endian int32):

====== =============================================
offset content
====== =============================================
0      magic ``b"PCO-"``
4      file size in bytes
8      header length = offset of the first pixel
12     width (pixels per row)
16     height (rows)
====== =============================================

The pixels follow as little-endian ``uint16`` rows. :func:`scan_b16` checks
every field against the file itself before anything is read.
"""
from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import RecordingError
from .recording import Recording

__all__ = ["B16_MAGIC", "B16Info", "scan_b16", "is_b16", "B16Recording"]

B16_MAGIC = b"PCO-"
_MIN_HEADER = 20
_MAX_SIDE = 1 << 16  # no camera has a side longer than 65536 pixels
B16_DTYPE = np.dtype("<u2")


@dataclass(frozen=True)
class B16Info:
    """The checked header of one ``.b16`` file."""

    path: Path
    width: int
    height: int
    header_length: int
    file_size: int


def is_b16(path: "str | os.PathLike[str]") -> bool:
    """Whether the file starts with the ``PCO-`` magic."""
    try:
        with open(path, "rb") as fh:
            return fh.read(4) == B16_MAGIC
    except OSError:
        return False


def scan_b16(path: "str | os.PathLike[str]") -> B16Info:
    """Read and check the header of one ``.b16`` file.

    Raises
    ------
    RecordingError
        Bad magic, a file-size field that disagrees with the file (truncated or
        padded), a header length before the end of the header fields or past the
        end of the file, a zero or huge width/height, or pixels that do not fit.
    """
    p = Path(path)
    try:
        size = os.path.getsize(p)
        with open(p, "rb") as fh:
            head = fh.read(_MIN_HEADER)
    except OSError as exc:
        raise RecordingError(p, f"cannot be read: {exc.strerror or exc}") from None
    if size == 0:
        raise RecordingError(p, "is an empty file (0 bytes)")
    if head[:4] != B16_MAGIC:
        raise RecordingError(p, f"is not a PCO .b16 file (starts with {head[:4]!r}, not b'PCO-')")
    if len(head) < _MIN_HEADER:
        raise RecordingError(p, f"is truncated: {size} bytes, shorter than the {_MIN_HEADER}-byte .b16 header")
    file_size, header_len, width, height = struct.unpack("<4i", head[4:20])
    if file_size != size:
        what = "truncated" if file_size > size else "inconsistent"
        raise RecordingError(p, f"is {what}: its header says {file_size} bytes, the file has {size}")
    if header_len < _MIN_HEADER or header_len > size:
        raise RecordingError(p, f"has an inconsistent header: header length {header_len} is not within "
                             f"[{_MIN_HEADER}, file size {size}]")
    for name, v in (("width", width), ("height", height)):
        if not 1 <= v <= _MAX_SIDE:
            raise RecordingError(p, f"has an inconsistent header: {name} {v} is not within [1, {_MAX_SIDE}]")
    need = header_len + width * height * B16_DTYPE.itemsize
    if need > size:
        raise RecordingError(p, f"is truncated: {width}x{height} pixels after a {header_len}-byte header need "
                             f"{need} bytes, the file has {size}")
    return B16Info(p, width, height, header_len, size)


class B16Recording(Recording):
    """One or several ``.b16`` files (one frame each), memory-mapped."""

    format = "b16"
